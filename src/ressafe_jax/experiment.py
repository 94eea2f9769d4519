"""Helpers shared by the experiment CLIs: run folders, PPO stages, frozen references."""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from ressafe_jax.config import to_dict
from ressafe_jax.envs.base import Env
from ressafe_jax.filters.reference import ReferencePolicy
from ressafe_jax.ppo import checkpoint
from ressafe_jax.ppo.config import PPOConfig
from ressafe_jax.ppo.networks import ActorCritic, make_inference_fn
from ressafe_jax.ppo.runner import Runner, steps_per_second
from ressafe_jax.ppo.train import default_hparams, make_ppo


def choose_run_dir(root: Path, run: str, resume: bool, overwrite: bool) -> Path:
    """The folder to write a run into; never silently reuses a user's results.

    resume:    continue in root/run (it must exist).
    overwrite: delete root/run first.
    otherwise: root/run if free, else the first free root/run-1, run-2, ...
    """
    path = root / run
    if resume:
        if not path.exists():
            raise FileNotFoundError(f"run: {path} does not exist, nothing to resume")
        return path
    if overwrite and path.exists():
        shutil.rmtree(path)
    if not path.exists():
        return path
    i = 1
    while (root / f"{run}-{i}").exists():
        i += 1
    new = root / f"{run}-{i}"
    print(f"[ressafe_jax] {path} exists; writing this run to {new} instead "
          "(use --resume to continue it or --overwrite to replace it)")
    return new


def write_json(path: Path, data: Any) -> None:
    """Writes JSON atomically (temp file + rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=True, default=_json_default))
    tmp.replace(path)


def _json_default(x):
    if isinstance(x, (np.ndarray, jax.Array)):
        return np.asarray(x).tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    raise TypeError(f"not JSON serialisable: {type(x)}")


def train_stage(name: str, env_fn: Callable[[dict], Env], cfg: PPOConfig, env_params: dict,
                episode_length: int, run_dir: Path, resume: bool, meta: dict,
                checkpoint_every: int = 10, progress: bool = True) -> dict:
    """Trains one PPO stage into run_dir/name (resuming or skipping it if already done).

    Returns {"policy_params", "wall_seconds", "env_steps_per_second", "history"}.
    """
    stage_dir = run_dir / name
    ppo = make_ppo(env_fn, cfg, env_params, episode_length)
    runner = Runner(ppo)
    meta = {**meta, "stage": name, "ppo": to_dict(cfg), "env_params": env_params,
            "episode_length": episode_length,
            "obs_size": {k: list(v) for k, v in ppo.net.obs_size.items()},
            "action_size": ppo.net.action_size,
            "action_low": np.asarray(ppo.action_bounds[0]).tolist(),
            "action_high": np.asarray(ppo.action_bounds[1]).tolist()}
    done_step = checkpoint.latest_step(stage_dir)
    if done_step is not None and done_step >= cfg.num_chunks and (stage_dir / "stage.json").exists():
        policy, _, _ = checkpoint.restore_policy(stage_dir)
        summary = json.loads((stage_dir / "stage.json").read_text())
        print(f"[{name}] already trained ({done_step} chunks), reusing {stage_dir}")
        return {**summary, "policy_params": policy, "ppo": ppo}
    key = jax.random.PRNGKey(cfg.seed)
    t0 = time.perf_counter()
    state, history = runner.train(
        key, default_hparams(cfg, env_params), stage_dir, resume=done_step is not None and resume,
        meta=meta, checkpoint_every=checkpoint_every, desc=name, progress=progress)
    wall = time.perf_counter() - t0
    summary = {"wall_seconds": wall, "env_steps": float(state.env_steps),
               "env_steps_per_second": steps_per_second(history, skip_first=False),
               "env_steps_per_second_after_compile": steps_per_second(history),
               "final_episode_return": history[-1]["episode/return"] if history else None}
    write_json(stage_dir / "stage.json", summary)
    return {**summary, "policy_params": jax.device_get(ppo.policy_params(state)), "ppo": ppo}


def load_reference(run_dirs: list[Path], steps: list[int | None] | None = None) -> ReferencePolicy:
    """A frozen `ReferencePolicy` over the checkpoints in `run_dirs` (same architecture)."""
    if not run_dirs:
        raise ValueError("run_dirs: need at least one reference checkpoint")
    steps = steps or [None] * len(run_dirs)
    params, apply = [], None
    for run_dir, step in zip(run_dirs, steps):
        policy, meta, _ = checkpoint.restore_policy(run_dir, step)
        cfg = PPOConfig(**{k: tuple(v) if isinstance(v, list) else v
                           for k, v in meta["ppo"].items()})
        if apply is None:
            net = ActorCritic({k: tuple(v) for k, v in meta["obs_size"].items()},
                              meta["action_size"], cfg.hidden_sizes, cfg.activation, cfg.init_std)
            low = jnp.asarray(meta["action_low"], jnp.float32)
            high = jnp.asarray(meta["action_high"], jnp.float32)
            apply = make_inference_fn(net, cfg.normalize_obs, low, high)
        params.append(policy)
    return ReferencePolicy(apply, params)


def reference_from_stage(stage: dict) -> ReferencePolicy:
    """A frozen reference from a `train_stage` result in memory."""
    return ReferencePolicy(stage["ppo"].policy, [stage["policy_params"]])
