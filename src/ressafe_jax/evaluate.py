"""`python -m ressafe_jax.evaluate`: tracking error and fall rate of G1 policies,
tracking (reference) policies and safety filters alike.

    python -m ressafe_jax.evaluate experiments/reference/baseline-m0 --episodes 1000
    python -m ressafe_jax.evaluate experiments/ressafe/table1-residual --with-reference
    python -m ressafe_jax.evaluate FILTER --reference experiments/reference/general/*  # others

Each argument is a policy folder written by a trainer (`ressafe_jax.pipeline`;
"DIR@STEP" picks a checkpoint). A tracking policy (task g1-reference) runs
alone; a filter (g1-residual, g1-dh) runs around the reference checkpoints
its meta names, or around those of `--reference` (a filter with references it
was not trained with: the generalisation experiment), one result row per
(filter, reference). `--with-reference` adds each reference alone on the same
episodes (same keys: the comparison is paired). Per policy and condition
(--conditions picks some; all four by default):

  payload          payloads U(0, --payload-max) kg (default 3) on the six arm links
  no_payload       none
  push_payload     payloads, and pushes of U(0, --push-cap) m/s every 4 s (default
                   0.5, the training curriculum's cap)
  push_no_payload  no payload, the same pushes

with the policy's HuB-style dynamics randomisation (--dynamics trained, the
default) or the nominal robot (--dynamics nominal); the first two conditions
push with U(0, --push-vmax) m/s (default 0: none). Every episode plays a motion from
its first frame to its last (or to a fall): a single-motion policy its clip,
a general one motion i mod M in episode i. Reported:

  E_pos-l (mm)  per step, the mean over the 30 bodies (root included, whose term
                is 0) of |p_b - p_root|_R - |p_b^ref - p_root^ref|_R^ref: each
                body's position relative to the root, in that skeleton's own root
                frame (rotation and translation of the root removed), robot vs
                reference; per episode the mean over its steps up to the fall; then
                mean +- std over episodes (fallen ones included). HuB's and PHC's
                local MPJPE (`mpjpe_l`) instead subtracts only the root position
                (world orientation kept) and averages over the non-root bodies: ours
                is rotation-invariant and 29/30 of a non-root mean. Every row of
                every table uses this one definition (`envs.g1.rewards.tracking_errors`).
  fall rate (%) episodes that fell (or whose physics blew up)
  delta_norm    filters only: per episode the mean over its steps of
                ||a_applied - a_ref|| (the reference's action units), then the mean
  intervention  filters only: the share of steps with ||a_applied - a_ref|| >
                --delta-threshold
  steps_mean    mean episode length in control steps (50 Hz, JSON only)

per motion and overall, as JSON (`results.json`), a markdown table (`results.md`)
and, for policies evaluated on several motions, `per_motion.png`. Policies that
share env configuration, motions and network run as one vmapped program, and all
conditions with them; the program's batch shape reassociates float sums on a CPU, so
a condition's numbers agree to the digit only with evaluations of the same policies
and conditions (a falling robot turns the last digit into a few tenths of a mm).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ressafe_jax.config import ConfigError, from_dict, override
from ressafe_jax.envs.g1 import G1EnvConfig, G1TrackingEnv
from ressafe_jax.envs.g1.config import PushConfig
from ressafe_jax.evaluation import masked_mean, rollout_batch
from ressafe_jax.experiment import load_policy, load_references, policy_fn
from ressafe_jax.motions.dataset import MotionSet
from ressafe_jax.ppo import checkpoint

# Each condition: (payloads on, pushes at the cap); the order of results and tables.
CONDITION_SPECS = {"payload": (True, False), "no_payload": (False, False),
                   "push_payload": (True, True), "push_no_payload": (False, True)}
CONDITIONS = tuple(CONDITION_SPECS)
PUSH_CAP = PushConfig().vmax_limit  # m/s: the push curriculum's cap, the push conditions' speed
REFERENCE_KINDS = ("g1-reference",)
FILTER_KINDS = ("g1-residual", "g1-dh")
DYNAMICS = ("trained", "nominal")
DELTA_THRESHOLD = 0.5  # ||a_applied - a_ref|| above which a step counts as an intervention


# --- core ------------------------------------------------------------------------------

def check_conditions(conditions) -> tuple[str, ...]:
    """The conditions as a tuple of known names, refusing others by name."""
    conditions = tuple(conditions)
    unknown = [c for c in conditions if c not in CONDITION_SPECS]
    if unknown or not conditions:
        raise ConfigError(f"--conditions: {unknown[0] if unknown else 'none given'}: expected "
                          f"some of {', '.join(CONDITIONS)}")
    return conditions


def condition_params(env_params: dict, payload_max: float, push_cap: float = PUSH_CAP,
                     conditions=CONDITIONS) -> dict:
    """The env's traced params of each condition, stacked [K] in the order of
    `conditions`: payload_max_mass per condition, push_vmax the cap where the condition
    pushes (else env_params' own, 0 unless given)."""
    base = {k: jnp.asarray(v, jnp.float32) for k, v in
            {"push_vmax": 0.0, **env_params, "safety_weight": 0.0, "motion_id": -1.0}.items()}
    out = {k: jnp.stack([v] * len(conditions)) for k, v in base.items()}
    specs = [CONDITION_SPECS[c] for c in conditions]
    out["payload_max_mass"] = jnp.asarray([payload_max if load else 0.0 for load, _ in specs],
                                          jnp.float32)
    out["push_vmax"] = jnp.asarray([push_cap if push else float(base["push_vmax"])
                                    for _, push in specs], jnp.float32)
    return out


def evaluation_config(env_config: G1EnvConfig) -> G1EnvConfig:
    """Full clips from frame 0, played once; the payload links randomised in every
    episode (the conditions set their mass range), whatever share of the training
    episodes carried them (randomization.payload_prob); pushes on, their speed set by
    each condition (0 in the conditions without pushes: no kick)."""
    return override(env_config, {"random_start": False, "loop": False,
                                 "randomization.payload": True,
                                 "randomization.payload_prob": 1.0, "push.enabled": True})


def _record(state) -> dict:
    zero = jnp.zeros_like(state.metrics["e_pos_l_mm"])
    return {"e_pos_l_mm": state.metrics["e_pos_l_mm"],
            "fell": jnp.maximum(state.metrics["fall"], state.metrics["nan"]),
            "payload_mass": state.metrics["payload_mass"],
            "delta_norm": state.metrics.get("filter/delta_norm", zero)}


def _statistics(traj: dict, threshold: float) -> dict:
    """Per-episode statistics [*B] of a `rollout_batch` trajectory [T, *B]."""
    alive = traj["alive"]
    return {"e_pos_l_mm": masked_mean(traj["e_pos_l_mm"], alive),
            "fell": (traj["fell"] * alive).max(0), "steps": alive.sum(0),
            "payload_mass": traj["initial"]["payload_mass"],
            "delta_norm": masked_mean(traj["delta_norm"], alive),
            "intervened": masked_mean((traj["delta_norm"] > threshold).astype(jnp.float32),
                                      alive)}


def _vmap_levels(fn, *in_axes):
    """`fn` vmapped once per batch level, the innermost (episodes) first."""
    for axes in in_axes:
        fn = jax.vmap(fn, in_axes=axes)
    return fn


def _run_episodes(reset, step, policy, num_episodes: int, horizon: int, threshold: float,
                  params, p_env: dict, key: jax.Array, *reset_args) -> dict:
    """One jitted program: `reset(p_env, *reset_args, keys)`, the rollout with
    `step(p_env, s, a)` and `policy(params, obs)` (all batched, see `_vmap_levels`),
    then per-episode statistics [*B] on the host."""
    def run(params, p_env, key, *reset_args):
        state0 = reset(p_env, *reset_args, jax.random.split(key, num_episodes))
        traj = rollout_batch(lambda s, a: step(p_env, s, a), lambda obs: policy(params, obs),
                             state0, horizon, _record)
        return _statistics(traj, threshold)

    return jax.device_get(jax.jit(run)(params, p_env, key, *reset_args))


def _horizon(motions: MotionSet, ids: np.ndarray) -> int:
    return int(np.max(np.asarray(motions.length)[np.unique(ids)])) - 1


def episode_motions(motion_ids: list[int | None], num_episodes: int, num_motions: int):
    """[P, E] the motion of every episode: a pinned one, or i mod M."""
    return np.stack([np.full(num_episodes, m) if m is not None
                     else np.arange(num_episodes) % num_motions
                     for m in motion_ids]).astype(np.int32)


def evaluate_policies(motions: MotionSet, env_config: G1EnvConfig, apply_fn, params,
                      motion_ids: list[int | None], num_episodes: int, key: jax.Array,
                      env_params: dict[str, float], payload_max: float = 3.0,
                      push_cap: float = PUSH_CAP, conditions=CONDITIONS) -> list[dict]:
    """Tracking policies: P policies (params stacked on a leading axis, one `apply_fn`)
    under each condition; one result dict per policy (see `summarize`).

    motion_ids[p]: the motion policy p plays (None: episode i plays motion i mod M).
    env_params: the env's traced params (push_vmax, ...); payload_max_mass and the
    push conditions' push_vmax are set per condition (`condition_params`). Every
    policy sees the same keys."""
    cfg = evaluation_config(env_config)
    ids = episode_motions(motion_ids, num_episodes, motions.num_motions)
    horizon = _horizon(motions, ids)
    env = lambda p_env: G1TrackingEnv(motions, cfg, p_env)
    # Batch levels, innermost first: episodes [E], conditions [K], policies [P].
    reset = _vmap_levels(lambda p_env, m, k: env(p_env).reset_to(k, m, jnp.zeros_like(m)),
                         (None, 0, 0), (0, None, None), (None, 0, None))
    step = _vmap_levels(lambda p_env, s, a: env(p_env).step(s, a),
                        (None, 0, 0), (0, 0, 0), (None, 0, 0))
    policy = _vmap_levels(apply_fn, (None, 0), (None, 0), (0, 0))

    out = _run_episodes(reset, step, policy, num_episodes, horizon, DELTA_THRESHOLD, params,
                        condition_params(env_params, payload_max, push_cap, conditions), key,
                        jnp.asarray(ids))
    return [{c: summarize({k: np.asarray(v[p, ci]) for k, v in out.items()}, ids[p])
             for ci, c in enumerate(conditions)} for p in range(len(motion_ids))]


def with_zero_policy(params):
    """`params` (stacked [P]) and one more policy whose actor weights are all 0 (its
    observation statistics those of the first, so it stays finite): a residual
    that never corrects, a hyperplane (a, b) = 0 that allows every input. Around a
    reference it is that reference alone, on the filters' own episodes (same keys),
    in the same compiled program."""
    first = jax.tree_util.tree_map(lambda x: x[:1], params)
    zero = {**first, "actor": jax.tree_util.tree_map(jnp.zeros_like, first["actor"])}
    return jax.tree_util.tree_map(lambda x, z: jnp.concatenate([x, z]), params, zero)


def evaluate_filters(make_filter, act, params, ref_indices: list[int], motions: MotionSet,
                     motion_ids: list[int | None], num_episodes: int, key: jax.Array,
                     env_params: dict, payload_max: float = 3.0,
                     threshold: float = DELTA_THRESHOLD, push_cap: float = PUSH_CAP,
                     conditions=CONDITIONS) -> list[list[dict]]:
    """Safety filters: P filter policies (stacked params, one `act(params, obs)`), each
    around every reference checkpoint in `ref_indices` [C], under each condition.
    make_filter(base_params) -> a filter env around `G1TrackingEnv(motions, ...)`.
    Returns results[p][c] (see `summarize`). Every (policy, reference) sees the same
    keys, so episodes are paired across filters and references."""
    ids = episode_motions(motion_ids, num_episodes, motions.num_motions)
    horizon = _horizon(motions, ids)
    reset_one = lambda p_env, r, m, k: make_filter(p_env).reset_to(
        k, ref_index=r, motion=m, frame=jnp.zeros_like(m))
    # Batch levels, innermost first: episodes [E], conditions [K], references [C],
    # policies [P].
    reset = _vmap_levels(reset_one, (None, None, 0, 0), (0, None, None, None),
                         (None, 0, None, None), (None, None, 0, None))
    step = _vmap_levels(lambda p_env, s, a: make_filter(p_env).step(s, a),
                        (None, 0, 0), (0, 0, 0), (None, 0, 0), (None, 0, 0))
    policy = _vmap_levels(act, (None, 0), (None, 0), (None, 0), (0, 0))

    out = _run_episodes(reset, step, policy, num_episodes, horizon, threshold, params,
                        condition_params(env_params, payload_max, push_cap, conditions), key,
                        jnp.asarray(ref_indices, jnp.int32), jnp.asarray(ids))
    return [[{cond: summarize({k: np.asarray(v[p, c, ci]) for k, v in out.items()}, ids[p])
              for ci, cond in enumerate(conditions)} for c in range(len(ref_indices))]
            for p in range(len(motion_ids))]


def summarize(episodes: dict, motion_ids: np.ndarray) -> dict:
    """Overall and per-motion E_pos-l (mean, std), fall rate and, for filters, the
    mean correction and intervention share of one condition."""
    def stats(mask):
        e, f = episodes["e_pos_l_mm"][mask], episodes["fell"][mask]
        return {"episodes": int(mask.sum()), "e_pos_l_mm_mean": float(e.mean()),
                "e_pos_l_mm_std": float(e.std()), "fall_rate_pct": 100.0 * float(f.mean()),
                "steps_mean": float(episodes["steps"][mask].mean()),
                "delta_norm_mean": float(episodes["delta_norm"][mask].mean()),
                "intervention_pct": 100.0 * float(episodes["intervened"][mask].mean())}
    out = stats(np.ones_like(motion_ids, bool))
    out["payload_mass_mean_kg"] = float(np.mean(episodes["payload_mass"]))
    out["per_motion"] = {int(m): stats(motion_ids == m) for m in np.unique(motion_ids)}
    return out


CONDITION_TITLES = {"payload": "w. payload", "no_payload": "w/o payload",
                    "push_payload": "pushed, w. payload", "push_no_payload": "pushed, w/o payload"}


def markdown_table(rows: list[tuple[str, dict]], filters: bool = False) -> str:
    """Table 1/2 layout: E_pos-l with/without payload and the fall rate of every
    condition the rows hold; for filters also the mean ||a_applied - a_ref|| with and
    without payload and the intervention share with payload."""
    present = [c for c in CONDITIONS if rows and all(c in r for _, r in rows)]
    tracked = [c for c in ("payload", "no_payload") if c in present]
    heads = [f"E_pos-l {CONDITION_TITLES[c]} (mm)" for c in tracked]
    heads += [f"falls {CONDITION_TITLES[c]} (%)" for c in present]
    if filters:
        heads += [f"mean ‖Δ‖ {CONDITION_TITLES[c]}" for c in tracked]
        heads += ["intervention w. payload (%)"] if "payload" in present else []
    lines = ["| policy | " + " | ".join(heads) + " | episodes |",
             "| --- " * (len(heads) + 2) + "|"]
    for name, r in rows:
        cells = [f"{r[c]['e_pos_l_mm_mean']:.1f} ± {r[c]['e_pos_l_mm_std']:.1f}"
                 for c in tracked]
        cells += [f"{r[c]['fall_rate_pct']:.2f}" for c in present]
        if filters:
            cells += [f"{r[c]['delta_norm_mean']:.3f}" for c in tracked]
            cells += [f"{r['payload']['intervention_pct']:.1f}"] if "payload" in present else []
        episodes = " + ".join(str(r[c]["episodes"]) for c in present)
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {episodes} |")
    return "\n".join(lines) + "\n"


def table_name(row: dict) -> str:
    """A result row's name in the table: its label, and for a loaded checkpoint which one
    (several stages of one policy share a label)."""
    if row.get("step") is None:
        return row["label"]
    steps = row.get("total_env_steps") or row.get("env_steps")
    at = f"chunk {row['step']}" + (f", {steps / 1e6:.2f} M env steps" if steps else "")
    return f"{row['label']} ({at})"


# --- loading policies ------------------------------------------------------------------

def load_motions(policy_dir: Path, meta: dict) -> MotionSet:
    """The motions a tracking policy was trained on: its own clip (single-motion
    policies keep motion.npz), the shipped default set, or its dataset file,
    regenerated from its recipe (num, seed) when missing."""
    from ressafe_jax.motions import load, load_or_generate

    own = Path(policy_dir) / "motion.npz"
    if own.exists():
        return load(own)
    data = meta.get("task_meta", {}).get("dataset")
    if not data:
        raise ConfigError(f"{policy_dir}: meta has no 'dataset' entry")
    return load_or_generate(data["path"], data.get("generate"), field="dataset.path")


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


def load_rollout_env(policy_dir: Path, payload_max: float = 0.0):
    """For scripted rollouts of one exported single-motion tracking policy: (env, act,
    motions), `act(obs) -> action` deterministic, the env of its config playing its
    clip from `reset_to(key, 0, 0)`, payloads U(0, payload_max) kg, pushes off."""
    params, meta, _, folder = load_policy(policy_dir, REFERENCE_KINDS)
    motions = load_motions(folder, meta)
    env = G1TrackingEnv(motions, evaluation_config(reference_env_config(meta)),
                        {"motion_id": 0.0, "payload_max_mass": payload_max, "push_vmax": 0.0})
    apply = policy_fn(meta)
    return env, (lambda obs: apply(params, obs)), motions


# --- evaluating folders --------------------------------------------------------------

def evaluate_dirs(policy_dirs: list, num_episodes: int, seed: int = 0,
                  push_vmax: float = 0.0, payload_max: float = 3.0,
                  dynamics: str = "trained", references: list | None = None,
                  with_reference: bool = False,
                  threshold: float = DELTA_THRESHOLD, push_cap: float = PUSH_CAP,
                  conditions=CONDITIONS) -> list[dict]:
    """Evaluates policy folders ("DIR[@STEP]"); tracking policies and filters alike
    (module docstring). Policies that share a program run as one vmapped group."""
    if dynamics not in DYNAMICS:
        raise ConfigError(f"--dynamics: expected one of {', '.join(DYNAMICS)}, got {dynamics!r}")
    conditions = check_conditions(conditions)
    loaded = [load_policy(d, REFERENCE_KINDS + FILTER_KINDS) for d in policy_dirs]
    common = dict(num_episodes=num_episodes, key=jax.random.PRNGKey(seed),
                  env_params={"push_vmax": push_vmax}, payload_max=payload_max,
                  dynamics=dynamics, push_cap=push_cap, conditions=conditions)
    rows = []
    for items in _groups(loaded).values():
        if items[0][1]["kind"] in REFERENCE_KINDS:
            rows += _evaluate_tracking(items, **common)
        else:
            rows += _evaluate_filter_group(items, references, with_reference, threshold,
                                           **common)
    return rows


def _groups(loaded) -> dict:
    """Policies that can share one vmapped program: the same kind, env, network and
    references, and the same clip (single-motion policies, by `clip_digest`). Groups
    keep the order of their first member; members keep theirs."""
    groups: dict[str, list] = {}
    for item in loaded:
        params, meta, step, folder = item
        sig = json.dumps([meta["kind"], meta.get("task_meta", {}).get("env_config"),
                          meta["ppo"]["hidden_sizes"], meta["obs_size"],
                          meta.get("task_meta", {}).get("references"),
                          clip_digest(folder)], sort_keys=True, default=str)
        groups.setdefault(sig, []).append(item)
    return groups


def clip_digest(folder: Path) -> str | None:
    """A single-motion policy's own clip (motion.npz) by content, not by file bytes
    (each export writes its own copy); None for a policy that plays a dataset."""
    own = Path(folder) / "motion.npz"
    if not own.exists():
        return None
    with np.load(own) as data:
        return checkpoint.array_digest({name: data[name] for name in data.files})


def _env_for(meta: dict, dynamics: str) -> G1EnvConfig:
    cfg = reference_env_config(meta)
    if dynamics == "nominal":
        cfg = override(cfg, {"randomization.dynamics": False})
    return cfg


def _row(meta, step, folder, seconds, common) -> dict:
    return {"policy": str(folder), "label": meta.get("label", Path(folder).name),
            "kind": meta["kind"], "step": step, "env_steps": meta.get("env_steps"),
            "total_env_steps": meta.get("total_env_steps"),
            **_condition_fields(common), "eval_seconds": seconds}


def _condition_fields(common) -> dict:
    return {"push_vmax": common["env_params"]["push_vmax"], "push_cap": common["push_cap"],
            "payload_max_kg": common["payload_max"], "dynamics": common["dynamics"]}


def _evaluate_tracking(items, **common) -> list[dict]:
    params0, meta0, _, folder0 = items[0]
    motions = load_motions(folder0, meta0)
    ids = [reference_motion_id(folder, meta) for _, meta, _, folder in items]
    stacked = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *[it[0] for it in items])
    t0 = time.perf_counter()
    results = evaluate_policies(motions, _env_for(meta0, common["dynamics"]),
                                policy_fn(meta0), stacked, ids, common["num_episodes"],
                                common["key"], common["env_params"], common["payload_max"],
                                common["push_cap"], common["conditions"])
    seconds = time.perf_counter() - t0
    return [{**_row(meta, step, folder, seconds, common), "motion_id": mid, **res}
            for (_, meta, step, folder), mid, res in zip(items, ids, results)]


def _evaluate_filter_group(items, references, with_reference, threshold, **common):
    from ressafe_jax.tasks.g1_filter import filter_setup, make_filter, reference_specs

    meta0 = items[0][1]
    specs = references or reference_specs(meta0["task_meta"])
    setup = filter_setup(specs, meta0["task_meta"]["filter_env_overrides"],
                         dynamics=common["dynamics"])
    kind = meta0["task_meta"]["filter"]  # "residual" or "dh"
    actor_obs = meta0["task_meta"]["actor_obs"]
    act = policy_fn(meta0)
    stacked = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *[it[0] for it in items])
    ids = [setup["motion_id"]] * (len(items) + with_reference)
    refs = list(range(setup["reference"].num_checkpoints))
    dh = meta0["task_meta"].get("dh")  # the DH's plane (None: box, older exports)
    build = lambda p_env: make_filter(kind, setup, {"env": p_env}, actor_obs, evaluation=True,
                                      dh=dh)
    args = (setup["motions"], ids, common["num_episodes"], common["key"],
            common["env_params"], common["payload_max"], threshold, common["push_cap"],
            common["conditions"])
    if with_reference:
        stacked = with_zero_policy(stacked)
    t0 = time.perf_counter()
    results = evaluate_filters(build, act, stacked, refs, *args)
    seconds = time.perf_counter() - t0
    rows = []
    for (_, meta, step, folder), per_ref in zip(items, results):
        for r, res in zip(refs, per_ref):
            rows.append({**_row(meta, step, folder, seconds, common),
                         "reference": setup["reference"].names[r], "reference_index": r,
                         "motion_id": setup["motion_id"], **res})
            rows[-1]["label"] = f"{meta.get('label')} + {_short(setup, r)}"
    if with_reference:
        rows += [reference_row(setup, r, res, common) for r, res in zip(refs, results[-1])]
    return rows


def _short(setup, r) -> str:
    return setup["short_names"][r]


def reference_row(setup, r, res, common) -> dict:
    """A result row of reference checkpoint r alone (`with_zero_policy`)."""
    return {"policy": setup["reference"].names[r], "label": f"{_short(setup, r)} alone",
            "kind": "g1-reference", "reference": setup["reference"].names[r],
            "reference_index": r, "motion_id": setup["motion_id"],
            **_condition_fields(common), **res}


# --- CLI -------------------------------------------------------------------------------

def _finite(value: float, flag: str, low: float = 0.0) -> float:
    if not math.isfinite(value) or value < low:
        raise ConfigError(f"{flag}: must be a finite number >= {low:g}, got {value}")
    return value


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(prog="python -m ressafe_jax.evaluate",
                                     description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("policies", nargs="+", help="policy folders, DIR or DIR@STEP")
    parser.add_argument("--episodes", type=int, default=1000, help="episodes per condition")
    parser.add_argument("--push-vmax", type=float, default=0.0,
                        help="pushes in the payload and no_payload conditions: kick speed "
                        "U(0, v) m/s every 4 s (default 0: none)")
    parser.add_argument("--push-cap", type=float, default=PUSH_CAP,
                        help="the push conditions' kick speed U(0, v) m/s every 4 s (default "
                        f"{PUSH_CAP:g}: the training curriculum's cap)")
    parser.add_argument("--conditions", default=",".join(CONDITIONS),
                        help=f"comma-separated, some of {', '.join(CONDITIONS)} (default all)")
    parser.add_argument("--payload-max", type=float, default=3.0, help="kg per payload link")
    parser.add_argument("--dynamics", default="trained", choices=DYNAMICS,
                        help="trained: the policy's dynamics randomisation; nominal: none")
    parser.add_argument("--reference", nargs="+", default=None, metavar="DIR[@STEP]",
                        help="filters: run around these tracking checkpoints instead of "
                        "their own")
    parser.add_argument("--with-reference", action="store_true",
                        help="filters: also each reference alone, on the same episodes")
    parser.add_argument("--delta-threshold", type=float, default=DELTA_THRESHOLD,
                        help="||a_applied - a_ref|| above which a step is an intervention "
                        f"(default {DELTA_THRESHOLD:g})")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None,
                        help="folder for results.json and results.md (default: print only)")
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args(argv)
    if args.episodes <= 0:
        raise ConfigError(f"--episodes: must be positive, got {args.episodes}")
    _finite(args.push_vmax, "--push-vmax")
    _finite(args.payload_max, "--payload-max")
    _finite(args.delta_threshold, "--delta-threshold")
    _finite(args.push_cap, "--push-cap")
    conditions = check_conditions(c.strip() for c in args.conditions.split(",") if c.strip())
    if args.out is not None and (args.out / "results.json").exists() and not args.overwrite:
        raise FileExistsError(f"--out: {args.out}/results.json exists; pass --overwrite "
                              "or choose another folder")
    device = jax.devices()[0]
    print(f"[evaluate] {len(args.policies)} policies x {len(conditions)} conditions x "
          f"{args.episodes} episodes, {args.dynamics} dynamics, on "
          f"{device.platform}:{device.device_kind}", flush=True)
    rows = evaluate_dirs(args.policies, args.episodes, args.seed, args.push_vmax,
                         args.payload_max, args.dynamics, args.reference,
                         args.with_reference, args.delta_threshold, args.push_cap, conditions)
    filters = any(r["kind"] in FILTER_KINDS for r in rows)
    table = markdown_table([(table_name(r), r) for r in rows], filters)
    print(table)
    if args.out is not None:
        write_results(args.out, rows, table, args, device)
    return rows


def write_results(out: Path, rows, table, args, device) -> None:
    from ressafe_jax.pipeline import write_json
    write_json(out / "results.json",
               {"rows": rows, "device": f"{device.platform}:{device.device_kind}",
                "episodes": args.episodes, "seed": args.seed, "dynamics": args.dynamics,
                "push_vmax": args.push_vmax, "push_cap": args.push_cap,
                "conditions": args.conditions.split(","), "argv": sys.argv[1:]})
    (out / "results.md").write_text(table)
    print(f"[evaluate] wrote {out}/results.json, results.md")
    try:
        from ressafe_jax.plots import per_motion_figure
        if per_motion_figure(rows, out / "per_motion.png"):
            print(f"[evaluate] wrote {out}/per_motion.png")
    except (ImportError, ValueError, KeyError, OSError) as err:  # results are written
        print(f"[evaluate] per_motion.png not written: {err}", file=sys.stderr)


if __name__ == "__main__":
    from ressafe_jax.ppo.checkpoint import CheckpointError
    try:
        main()
    except (ConfigError, FileNotFoundError, FileExistsError, CheckpointError) as err:
        sys.exit(f"error: {err}")
