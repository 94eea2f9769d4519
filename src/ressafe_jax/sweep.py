"""`python -m ressafe_jax.sweep`: train a grid of hyperparameters x seeds in one compile.

Every numeric hyperparameter is a traced array, so the whole grid is one
compiled program (`Runner(num_members=...)`: vmapped on an accelerator, members
in sequence on the CPU); evaluation is vmapped.

    python -m ressafe_jax.sweep --task cartpole-residual \\
        --grid min_norm_weight=0.01,0.1,0.5 --grid learning_rate=3e-4,1e-3 --seeds 0,1

Grid keys are the task's env weights (e.g. min_norm_weight, alive_bonus,
termination_penalty) or PPO numeric hyperparameters (learning_rate,
entropy_coef, ...). Writes experiments/sweeps/<run>/{results.json, sweep.png,
config.json, checkpoints/}.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import time
from pathlib import Path
from typing import Callable

import jax
import jax.numpy as jnp

from ressafe_jax.config import ConfigError, override, to_dict
from ressafe_jax.evaluation import rollout
from ressafe_jax.experiment import choose_run_dir, load_reference, reference_from_stage, \
    train_stage, write_json
from ressafe_jax.ppo import checkpoint
from ressafe_jax.ppo.config import NUMERIC_FIELDS, PPOConfig
from ressafe_jax.ppo.runner import Runner, stack_hparams, steps_per_second
from ressafe_jax.ppo.train import default_hparams, make_ppo


@dataclasses.dataclass
class Task:
    """What a sweep needs to know about a task."""

    env_fn: Callable[[dict], object]
    ppo: PPOConfig
    env_params: dict[str, float]
    episode_length: int
    summarize: Callable[[dict], dict]  # eval trajectory (one member) -> scalars
    record: Callable  # State -> per-step arrays kept by the evaluation rollout


def _cartpole_task(kind: str, reference_dir: Path | None, work_dir: Path, overrides) -> Task:
    from ressafe_jax.cartpole_demo import CartPoleDemoConfig, summarize
    from ressafe_jax.envs.cartpole import CartPole
    from ressafe_jax.filters import HyperplaneSafetyFilter, ResidualSafetyFilter

    cfg = override(CartPoleDemoConfig(), overrides)
    base = CartPole(cfg.cartpole)
    T = cfg.cartpole.episode_length
    if reference_dir is not None:
        reference = load_reference([reference_dir])
    else:
        ref = train_stage("reference", lambda p: base, cfg.reference, {}, T, work_dir,
                          resume=True, meta={"experiment": "sweep"})
        reference = reference_from_stage(ref)
    record = lambda s: {"position": s.data[..., 0], "unsafe": s.info["unsafe"].astype(jnp.float32),
                        "task_cost": s.metrics["task_cost"]}
    if kind == "residual":
        return Task(lambda p: ResidualSafetyFilter(base, reference, p), cfg.residual,
                    {"alive_bonus": cfg.alive_bonus, "min_norm_weight": cfg.min_norm_weight,
                     "termination_penalty": cfg.termination_penalty}, T, summarize, record)
    return Task(lambda p: HyperplaneSafetyFilter(base, reference, p, cfg.dh_input_mode), cfg.dh,
                {"alive_bonus": cfg.alive_bonus, "termination_penalty": cfg.termination_penalty},
                T, summarize, record)


TASKS = {
    "cartpole-residual": lambda *a: _cartpole_task("residual", *a),
    "cartpole-dh": lambda *a: _cartpole_task("dh", *a),
}
# The env weights each task accepts in --grid (checked before anything is trained).
TASK_WEIGHTS = {
    "cartpole-residual": ("alive_bonus", "min_norm_weight", "termination_penalty"),
    "cartpole-dh": ("alive_bonus", "termination_penalty"),
}


def check_grid(task_name: str, grid: dict[str, list[float]]) -> None:
    weights = TASK_WEIGHTS[task_name]
    for name, values in grid.items():
        if name not in weights and name not in NUMERIC_FIELDS:
            raise ConfigError(f"--grid {name}: not a weight of task {task_name} "
                              f"({', '.join(weights)}) nor a PPO hyperparameter "
                              f"({', '.join(NUMERIC_FIELDS)})")
        if name != "alive_bonus" and min(values) < 0:
            raise ConfigError(f"--grid {name}: must be >= 0, got {min(values)}")


def parse_grid(items: list[str]) -> dict[str, list[float]]:
    grid = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--grid {item}: expected name=v1,v2,...")
        name, values = item.split("=", 1)
        try:
            grid[name.strip()] = [float(v) for v in values.split(",") if v.strip()]
        except ValueError:
            raise ConfigError(f"--grid {name}: values must be numbers, got {values!r}") from None
        if not grid[name.strip()]:
            raise ConfigError(f"--grid {name}: no values")
    return grid


def build_members(task: Task, grid: dict[str, list[float]], seeds: list[int]):
    """All grid points x seeds: (list of labels, stacked keys, stacked hparams)."""
    names = list(grid)
    labels, keys, hps = [], [], []
    for values in itertools.product(*(grid[n] for n in names)):
        point = dict(zip(names, values))
        for seed in seeds:
            env_params = {**task.env_params, **{k: v for k, v in point.items()
                                                if k in task.env_params}}
            cfg = dataclasses.replace(task.ppo, **{k: v for k, v in point.items()
                                                   if k in NUMERIC_FIELDS})
            hps.append(default_hparams(cfg, env_params))
            keys.append(jax.random.PRNGKey(seed))
            labels.append({**point, "seed": seed})
    return labels, jnp.stack(keys), stack_hparams(hps)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--task", default="cartpole-residual", choices=sorted(TASKS))
    parser.add_argument("--grid", action="append", default=[],
                        help="name=v1,v2,... (repeatable; the product is trained)")
    parser.add_argument("--seeds", default="0", help="comma-separated seeds")
    parser.add_argument("--reference", type=Path, default=None,
                        help="reference run folder (default: train one into the sweep folder)")
    parser.add_argument("--run", default="sweep")
    parser.add_argument("--root", type=Path, default=Path("experiments/sweeps"))
    parser.add_argument("--resume", action="store_true")
    parser.add_argument("--overwrite", action="store_true")
    parser.add_argument("--eval-episodes", type=int, default=1000)
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("overrides", nargs="*", help="task config overrides, key=value")
    args = parser.parse_args(argv)
    grid = parse_grid(args.grid or ["min_norm_weight=0.01,0.1,0.5"])
    try:
        seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    except ValueError:
        raise ConfigError(f"--seeds: expected integers, got {args.seeds!r}") from None
    if args.eval_episodes <= 0:
        raise ConfigError("--eval-episodes: must be positive")
    check_grid(args.task, grid)
    run_dir = choose_run_dir(args.root, args.run, args.resume, args.overwrite)
    run_dir.mkdir(parents=True, exist_ok=True)
    task = TASKS[args.task](args.reference, run_dir, args.overrides)
    labels, keys, hparams = build_members(task, grid, seeds)
    write_json(run_dir / "config.json", {"task": args.task, "grid": grid, "seeds": seeds,
                                         "members": labels, "ppo": to_dict(task.ppo),
                                         "overrides": args.overrides})
    print(f"[sweep] {len(labels)} runs ({' x '.join(f'{k}:{len(v)}' for k, v in grid.items())}"
          f" x seeds:{len(seeds)}) in one compile -> {run_dir}")

    ppo = make_ppo(task.env_fn, task.ppo, task.env_params, task.episode_length)
    runner = Runner(ppo, num_members=len(labels))
    t0 = time.perf_counter()
    state, history = runner.train(keys, hparams, run_dir / "train", resume=args.resume,
                                  meta={"task": args.task, "members": labels},
                                  desc="sweep", progress=not args.no_progress)
    train_seconds = time.perf_counter() - t0

    policy_params = runner.policy_params(state)

    def evaluate_member(pp, hp, key):
        env = task.env_fn(hp["env"])
        return rollout(env, lambda obs: ppo.policy(pp, obs), key, args.eval_episodes,
                       task.episode_length, task.record)

    eval_keys = jnp.stack([jax.random.PRNGKey(10_000)] * len(labels))  # same initial states
    traj = jax.device_get(jax.jit(jax.vmap(evaluate_member))(policy_params, state.hparams,
                                                             eval_keys))
    rows = []
    for m, label in enumerate(labels):
        member = jax.tree_util.tree_map(lambda x: x[m], traj)
        rows.append({**label, **task.summarize(member)})
    results = {"task": args.task, "rows": rows, "train_seconds": train_seconds,
               "env_steps_per_second": steps_per_second(history),
               "device": str(jax.devices()[0].device_kind)}
    write_json(run_dir / "results.json", results)
    from ressafe_jax.plots import sweep_figure

    sweep_figure(rows, grid, run_dir / "sweep.png")
    _print_rows(rows)
    print(f"train {train_seconds:.0f} s, {results['env_steps_per_second']:,.0f} env-steps/s "
          f"over all runs -> {run_dir}")
    return results


def _print_rows(rows: list[dict]) -> None:
    keys = list(rows[0])
    shown = [k for k in keys if k in ("seed", "safety_rate", "final_position_mean",
                                      "task_cost_mean") or k not in
             ("violation_rate", "fall_rate", "final_position_std", "max_position_mean",
              "episodes")]
    print(" | ".join(f"{k:>14}" for k in shown))
    for r in rows:
        print(" | ".join(f"{r[k]:>14.4g}" if isinstance(r[k], float) else f"{r[k]:>14}"
                         for k in shown))


if __name__ == "__main__":
    try:
        main()
    except (ConfigError, FileNotFoundError, FileExistsError, checkpoint.CheckpointError) as err:
        raise SystemExit(f"error: {err}")
