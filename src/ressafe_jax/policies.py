"""Exported policies: the one place that turns a policy folder into a policy, and
reads what a tracking policy was trained on (its env config, its motions).

A policy folder (`<run>/policies/<label>/`, written by `pipeline`) holds
`checkpoints/<step>/` with the inference parameters and a meta that rebuilds
the network (`ppo`, `obs_size`, `action_size`, `action_low/high`) and names
the task that trained it (`kind`). A spec "DIR@STEP" picks a step (default:
the newest). A single-motion tracking policy keeps its clip beside its
checkpoints (`motion.npz`).

The catalogue (`index`): every export under a folder, one row per checkpoint step (its
label, family, seed, env steps counted over the whole chain it was warm-started along,
and the evaluation kept beside it, `evaluation.json`), and the train/test split of the
general family for the generalisation experiment (the paper's Fig. 4): each seed's
general checkpoints in order of env steps alternate train, test, train, ... (seed 0
starting with train, seed 1 with test), so both halves span the same range of training
and both seeds (`split`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Sequence

import jax.numpy as jnp
import numpy as np

from ressafe_jax import paths, results
from ressafe_jax.config import ConfigError, from_dict
from ressafe_jax.envs.g1.config import G1EnvConfig
from ressafe_jax.filters.reference import ReferencePolicy
from ressafe_jax.motions import load, load_or_generate
from ressafe_jax.motions.dataset import MotionSet
from ressafe_jax.ppo import checkpoint
from ressafe_jax.ppo.config import PPOConfig
from ressafe_jax.ppo.networks import ActorCritic, make_inference_fn


def parse_spec(spec: str | Path) -> tuple[Path, int | None]:
    """"DIR" or "DIR@STEP" -> (DIR, STEP or None)."""
    text = str(spec)
    path, at, step = text.rpartition("@") if "@" in text else (text, "", "")
    if not at:
        return Path(text), None
    try:
        return Path(path), int(step)
    except ValueError:
        raise ConfigError(f"{text}: expected DIR or DIR@STEP (an integer step)") from None


def load_policy(spec: str | Path, kinds: Sequence[str] | None = None):
    """(params, meta, step, folder) of an exported policy; `kinds`: the tasks
    (meta "kind") it must come from. Errors name the folder."""
    folder, step = parse_spec(spec)
    if not folder.exists():
        raise FileNotFoundError(f"policy: {folder} does not exist")
    params, meta, step = checkpoint.restore_policy(folder, step)
    if kinds is not None and meta.get("kind") not in kinds:
        raise ConfigError(f"policy: {folder} was trained by task {meta.get('kind')!r}, "
                          f"expected one of {', '.join(kinds)}")
    return params, meta, step, folder


def policy_fn(meta: dict) -> Callable:
    """The deterministic policy `(params, obs) -> action` of an export's meta."""
    ppo = from_dict(PPOConfig, meta["ppo"])
    net = ActorCritic({k: tuple(v) for k, v in meta["obs_size"].items()}, meta["action_size"],
                      ppo.hidden_sizes, ppo.activation, ppo.init_std, ppo.max_std)
    low = jnp.asarray(meta["action_low"], jnp.float32)
    high = jnp.asarray(meta["action_high"], jnp.float32)
    inference = make_inference_fn(net, ppo.normalize_obs, low, high)
    return lambda params, obs: inference(params, obs, None)


def _architecture(meta: dict) -> dict:
    return {"obs_size": meta["obs_size"], "action_size": meta["action_size"],
            "action_low": meta["action_low"], "action_high": meta["action_high"],
            "hidden_sizes": list(meta["ppo"]["hidden_sizes"]),
            "activation": meta["ppo"]["activation"],
            "normalize_obs": meta["ppo"]["normalize_obs"]}


def load_reference(specs: Sequence[str | Path], kinds: Sequence[str] | None = None
                   ) -> ReferencePolicy:
    """A frozen `ReferencePolicy` over exported checkpoints "DIR[@STEP]", stacked (one
    network shape: a mix of observation sizes or actions is an error naming both)."""
    return load_references(specs, kinds)[0]


def load_references(specs: Sequence[str | Path], kinds: Sequence[str] | None = None
                    ) -> tuple[ReferencePolicy, list[dict]]:
    """(ReferencePolicy, one {"path", "step", "meta"} per checkpoint)."""
    if not specs:
        raise ConfigError("--reference: needs at least one policy folder")
    loaded = [load_policy(s, kinds) for s in specs]
    first = _architecture(loaded[0][1])
    for params, meta, step, folder in loaded[1:]:
        arch = _architecture(meta)
        for key in first:
            if arch[key] != first[key]:
                raise ConfigError(f"--reference: {folder} has {key} {arch[key]}, but "
                                  f"{loaded[0][3]} has {first[key]}: references of one "
                                  "filter must share observations and actions")
    names = [f"{folder}@{step}" for _, _, step, folder in loaded]
    reference = ReferencePolicy(policy_fn(loaded[0][1]), [p for p, *_ in loaded], names)
    infos = [{"path": str(folder), "step": step, "meta": meta}
             for _, meta, step, folder in loaded]
    return reference, infos


# --- what a tracking policy was trained on ---------------------------------------


def load_motions(policy_dir: Path, meta: dict) -> MotionSet:
    """The motions a tracking policy was trained on: its own clip (single-motion
    policies keep motion.npz), the shipped default set, or its dataset file,
    regenerated from its recipe (num, seed) when missing."""
    own = Path(policy_dir) / "motion.npz"
    if own.exists():
        return load(own)
    data = meta.get("task_meta", {}).get("dataset")
    if not data:
        raise ConfigError(f"{policy_dir}: meta has no 'dataset' entry")
    return load_or_generate(paths.locate(data["path"], policy_dir), data.get("generate"),
                            field="dataset.path")


def reference_env_config(meta: dict) -> G1EnvConfig:
    """The env config a tracking policy was trained in (its export's meta)."""
    cfg = meta.get("task_meta", {}).get("env_config")
    if cfg is None:
        raise ConfigError(f"policy {meta.get('label')}: meta has no env_config")
    return from_dict(G1EnvConfig, cfg)


def reference_motion_id(policy_dir: Path, meta: dict) -> int | None:
    """The motion a tracking policy plays in its own env: 0 of its own clip, or None
    (all motions) for a general policy."""
    if (Path(policy_dir) / "motion.npz").exists():
        return 0
    return None


def clip_digest(folder: Path) -> str | None:
    """A single-motion policy's own clip (motion.npz) by content, not by file bytes
    (each export writes its own copy); None for a policy that plays a dataset."""
    own = Path(folder) / "motion.npz"
    if not own.exists():
        return None
    with np.load(own) as data:
        return checkpoint.array_digest({name: data[name] for name in data.files})


# --- the catalogue of exports ------------------------------------------------------

GENERAL = "general"


def policy_folders(root: Path) -> list[Path]:
    """Export folders under root (those holding checkpoints/, learner exports excluded)."""
    root = Path(root)
    if not root.is_dir():
        raise ConfigError(f"root: {root} is not a folder")
    found = sorted(p.parent for p in root.rglob("checkpoints") if p.is_dir()
                   and p.parent.name != "learner")
    if not found:
        raise ConfigError(f"root: {root} holds no policy exports (no checkpoints/ folder)")
    return found


def index(root: Path) -> list[dict]:
    """One row per export and step (module docstring), with the split."""
    rows = []
    for folder in policy_folders(root):
        evaluation = folder / "evaluation.json"
        for step in checkpoint.all_steps(folder):
            meta = checkpoint.read_meta(folder, step)
            member = meta.get("member", {})
            rows.append({"policy": str(folder), "step": step, "label": meta.get("label"),
                         "family": member.get("family"), "variant": member.get("variant"),
                         "seed": meta.get("seed"), "env_steps": meta.get("env_steps"),
                         "total_env_steps": meta.get("total_env_steps"),
                         "evaluation": _evaluation(evaluation), "split": ""})
    for name, part in split(rows).items():
        for r in part:
            r["split"] = name
    return rows


def _evaluation(path: Path) -> dict | None:
    """The evaluation kept beside an export (a results file of one row): that row, with
    the file's device, episodes and source checkpoint; None where there is none."""
    if not path.exists():
        return None
    data = results.read(path)
    fields = {k: data[k] for k in ("device", "episodes", "source_checkpoint") if k in data}
    return {**data["rows"][0], **fields}


def split(rows: list[dict]) -> dict[str, list[dict]]:
    """The general checkpoints, alternating train/test per seed by env steps."""
    out = {"train": [], "test": []}
    seeds = sorted({r["seed"] for r in rows if r["family"] == GENERAL})
    for seed in seeds:
        chain = sorted((r for r in rows if r["family"] == GENERAL and r["seed"] == seed),
                       key=lambda r: r["total_env_steps"])
        for i, r in enumerate(chain):
            out[("train", "test")[(i + seed) % 2]].append(r)
    return out


def split_specs(root: Path) -> dict[str, list[str]]:
    """{"train": ["DIR@STEP", ...], "test": [...]}: the split as reference specs."""
    return {k: [f"{r['policy']}@{r['step']}" for r in v] for k, v in split(index(root)).items()}
