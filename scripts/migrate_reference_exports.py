"""One-off (2026-12-15): the tracking exports that RESULTS.md and the filters use,
moved out of the per-call run folders (experiments/reference/gpu-*/, in git history
before this commit) into role-named folders, with their meta in the pipeline's
format (hparams / curriculum / member / task_meta) and their evaluation beside them.

    python scripts/migrate_reference_exports.py     # from the repository root

Kept for provenance: it says which call's checkpoint each folder holds.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import jax
import numpy as np

from ressafe_jax.ppo import checkpoint
from ressafe_jax.ppo.config import PPOConfig
from ressafe_jax.ppo.networks import ActorCritic
from ressafe_jax.config import from_dict

OLD, NEW = Path("experiments/reference"), Path("experiments/reference")
SINGLE = {  # new folder: (run, label, step)
    "baseline-m0": ("gpu-h", "single-m0-baseline-s0", 37),
    # The next three entries describe the 62.9 M versions, in git at commit c086960. On
    # 2026-12-22 their folders were replaced by the equal-budget continuation to 152.4 M
    # (calls eqb-1..3, step 32; reference/equal-budget-continuation/), copied as exported.
    "baseline_star-m0": ("gpu-e", "single-m0-baseline_star-s0", 44),
    "safety50-m0": ("gpu-e", "single-m0-safety50-s0", 44),
    "safety100-m0": ("gpu-e", "single-m0-safety100-s0", 44),
    # added 2026-12-22 with the same new_meta (gpu-e restored from commit a78da46): the
    # Baseline at Baseline*'s budget, its evaluation.json from gpu-e/results.json
    "baseline-m0-62.9M": ("gpu-e", "single-m0-baseline-s0", 44),
}
GENERAL = [(run, seed, step) for run, steps in
           (("gpu-p", (16, 26)), ("gpu-q", (16, 27)), ("gpu-r", (18, 35)), ("gpu-s", (18, 35)))
           for seed in (0, 1) for step in steps]


def new_meta(old: dict) -> dict:
    params = old["env_params"]
    return {"kind": "g1-reference", "ppo": old["ppo"], "obs_size": old["obs_size"],
            "action_size": old["action_size"], "action_low": old["action_low"],
            "action_high": old["action_high"], "label": old["label"], "seed": old["seed"],
            "member": {"family": old["family"], "variant": old["variant"],
                       "motion_id": old["motion_id"]},
            "chunk": old["chunk"], "env_steps": old["env_steps"],
            "total_env_steps": old["total_env_steps"], "init_from": old["init_from"],
            "task_meta": {"env_config": old["env_config"], "dataset": old["dataset"]},
            "hparams": {"ppo": {k: old["ppo"][k] for k in PPOConfig().numeric()
                                if k in old["ppo"]},
                        "env": {k: params[k] for k in ("payload_max_mass", "safety_weight",
                                                       "motion_id")}},
            "curriculum": {k: params[k] for k in ("push_vmax", "start_hazard") if k in params}}


def learner_target(meta: dict):
    ppo = from_dict(PPOConfig, meta["ppo"])
    net = ActorCritic({k: tuple(v) for k, v in meta["obs_size"].items()}, meta["action_size"],
                      ppo.hidden_sizes, ppo.activation, ppo.init_std)
    return {"params": net.init(jax.random.PRNGKey(0)), "normalizer": net.init_normalizer(),
            "learning_rate": np.float32(0.0)}


def evaluation_row(run: str, label: str, step: int) -> dict | None:
    """The row with the most episodes that evaluated this checkpoint (catalogue.json)."""
    catalogue = json.loads((OLD / "checkpoints.json").read_text())["checkpoints"]
    for c in catalogue:
        if c["run"] == run and c["label"] == label and c["step"] == step:
            return c.get("evaluation")
    return None


def migrate(dest: str, run: str, label: str, step: int) -> None:
    src = OLD / run / "policies" / label
    out = NEW / dest
    if out.exists():
        shutil.rmtree(out)
    policy, meta, _ = checkpoint.restore_policy(src, step)
    meta = new_meta(meta)
    checkpoint.save_policy(out, step, jax.device_get(policy), meta)
    if (src / "motion.npz").exists():
        shutil.copy(src / "motion.npz", out / "motion.npz")
    learner_dir = src / "learner"
    if dest in SINGLE and checkpoint.latest_step(learner_dir) == step:
        learner, lmeta, _ = checkpoint.restore_learner(learner_dir, learner_target(meta))
        checkpoint.save_learner(out / "learner", step, jax.device_get(learner),
                                new_meta(lmeta))
    row = evaluation_row(run, label, step)
    if row is not None:
        (out / "evaluation.json").write_text(json.dumps(
            {**row, "source_checkpoint": f"{run}/policies/{label}@{step}"}, indent=2) + "\n")
    print(f"{out}: {run}/{label}@{step}, {meta['total_env_steps'] / 1e6:.1f} M env steps")


def main() -> None:
    for dest, (run, label, step) in SINGLE.items():
        migrate(dest, run, label, step)
    for run, seed, step in GENERAL:
        label = f"general-baseline-s{seed}"
        meta = checkpoint.read_meta(OLD / run / "policies" / label, step)
        dest = f"general/s{seed}-{meta['total_env_steps'] / 1e6:.1f}M"
        migrate(dest, run, label, step)


if __name__ == "__main__":
    main()
