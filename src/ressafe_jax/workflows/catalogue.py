"""The catalogue of exported tracking policies: an index of every export under a folder
(its label, family, seed, env steps and the evaluation kept beside it), and the
train/test split of the general family for the generalisation experiment (the paper's
Fig. 4). `python -m ressafe_jax.catalogue` (`cli/catalogue.py`) prints it.

One row per export and checkpoint step: its label, family, seed, env steps
(`total_env_steps`: counted over the whole chain it was warm-started along),
and the evaluation kept beside it (`evaluation.json`: fall rates and E_pos-l
with and without payload, episodes, card). The split: each seed's general
checkpoints in order of env steps alternate train, test, train, ... (seed 0
starting with train, seed 1 with test), so both halves span the same range of
training and both seeds (`split`).
"""

from __future__ import annotations

from pathlib import Path

from ressafe_jax import results
from ressafe_jax.config import ConfigError
from ressafe_jax.ppo import checkpoint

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


def markdown(rows: list[dict]) -> str:
    lines = ["| policy | step | env steps (M) | split | falls w/o payload (%) | "
             "falls w. payload (%) | E_pos-l w/o payload (mm) | evaluated |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        e = r["evaluation"] or {}
        cell = lambda c, k: f"{e[c][k]:.1f}" if c in e else ""
        lines.append(f"| {r['policy']} | {r['step']} | {r['total_env_steps'] / 1e6:.1f} | "
                     f"{r.get('split', '')} | {cell('no_payload', 'fall_rate_pct')} | "
                     f"{cell('payload', 'fall_rate_pct')} | "
                     f"{cell('no_payload', 'e_pos_l_mm_mean')} | "
                     f"{e.get('device', '')}, {e.get('episodes', '')} episodes |"
                     if e else f"| {r['policy']} | {r['step']} | "
                     f"{r['total_env_steps'] / 1e6:.1f} | {r.get('split', '')} | | | | |")
    return "\n".join(lines) + "\n"
