"""`make cartpole-demo`: the paper's running example (Section 3, Fig. 3) end to end.

Stages, each one pipeline run (`ressafe_jax.pipeline`) with one member per seed:
the reference policy on the task (reach p = 0.6), then the DH filter and the
residual filter around it (constraint p <= 0.5; member k filters seed k's
reference), then all three evaluated on the same initial states, and Fig. 3.

    python -m ressafe_jax.cartpole_demo --run default [--resume|--overwrite] [key=value ...]

Writes experiments/cartpole/<run>/{metrics.json, figure.png, config.json,
reference/, dh/, residual/} (each stage folder is a pipeline run folder: its
policies, metrics.jsonl and TensorBoard events).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ressafe_jax import pipeline
from ressafe_jax.config import ConfigError, check, override, to_dict
from ressafe_jax.envs.cartpole import CartPole, CartPoleConfig
from ressafe_jax.experiment import load_policy, load_reference, policy_fn
from ressafe_jax.filters import HyperplaneSafetyFilter, ResidualSafetyFilter
from ressafe_jax.ppo import checkpoint
from ressafe_jax.ppo.config import PPOConfig
from ressafe_jax.tasks import cartpole as tasks
from ressafe_jax.tasks.base import Member


@dataclasses.dataclass(frozen=True)
class CartPoleDemoConfig:
    cartpole: CartPoleConfig = CartPoleConfig()
    reference: PPOConfig = PPOConfig(**tasks.REFERENCE_PPO)
    dh: PPOConfig = PPOConfig(**tasks.DH_PPO)
    residual: PPOConfig = PPOConfig(**tasks.RESIDUAL_PPO)
    seeds: tuple[int, ...] = (0, 1, 2)
    # The filters' reward weights (tasks.cartpole.RESIDUAL_WEIGHTS / DH_WEIGHTS).
    min_norm_weight: float = tasks.RESIDUAL_WEIGHTS["min_norm_weight"]
    alive_bonus: float = tasks.RESIDUAL_WEIGHTS["alive_bonus"]
    termination_penalty: float = tasks.RESIDUAL_WEIGHTS["termination_penalty"]
    dh_bound_bonus: float = tasks.DH_WEIGHTS["bound_bonus"]
    eval_episodes: int = 1000
    eval_seed: int = 123
    plot_episodes: int = 6

    def __post_init__(self):
        for name in ("min_norm_weight", "termination_penalty", "dh_bound_bonus"):
            check(getattr(self, name) >= 0, name, f"must be >= 0, got {getattr(self, name)}")
        check(self.eval_episodes > 0, "eval_episodes", "must be positive")
        check(len(self.seeds) > 0, "seeds", "needs at least one seed")
        check(len(set(self.seeds)) == len(self.seeds), "seeds", f"repeated in {self.seeds}")

    def weights(self, kind: str) -> dict:
        common = {"alive_bonus": self.alive_bonus,
                  "termination_penalty": self.termination_penalty}
        if kind == "residual":
            return {**common, "min_norm_weight": self.min_norm_weight}
        return {**common, "bound_bonus": self.dh_bound_bonus}


def _stage(name: str, task, members, run_dir: Path, cfg, options) -> dict:
    """One stage: trained into run_dir/name, or reused when it already finished."""
    stage_dir = run_dir / name
    done = stage_dir / "results.json"
    if done.exists():
        print(f"[{name}] finished earlier, reusing {stage_dir}")
        return json.loads(done.read_text())
    stage_dir.mkdir(parents=True, exist_ok=True)
    resume = checkpoint.latest_step(stage_dir / "train") is not None
    result = pipeline.train_members(task, members, stage_dir,
                                    dataclasses.replace(options, resume=resume))
    summary = {"summary": result["summary"], "rows": result["rows"]}
    pipeline.write_json(done, summary)
    return summary


def run_stages(cfg: CartPoleDemoConfig, run_dir: Path, progress: bool) -> dict:
    """Trains the three stages (or reuses finished ones); returns their summaries."""
    options = pipeline.RunOptions(eval_episodes=cfg.eval_episodes, progress=progress)
    seeds = list(cfg.seeds)
    ref_members = [Member(f"s{s}", s) for s in seeds]
    out = {"reference": _stage("reference", tasks.reference_task(cfg.cartpole, cfg.reference,
                                                                 cfg.eval_seed),
                               ref_members, run_dir, cfg, options)}
    reference = load_reference([run_dir / "reference" / "policies" / m.label
                                for m in ref_members])
    for kind in ("dh", "residual"):
        ppo = cfg.dh if kind == "dh" else cfg.residual
        task = tasks.filter_task(kind, cfg.cartpole, ppo, reference, cfg.weights(kind),
                                 cfg.eval_seed)
        members = [Member(f"s{s}", s, hparams={"filter": {"reference_mask": np.asarray(
                              reference.mask([i]))}}, info={"reference": f"s{s}"})
                   for i, s in enumerate(seeds)]
        out[kind] = _stage(kind, task, members, run_dir, cfg, options)
    return out, reference


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--run", default="default", help="run name under --root")
    parser.add_argument("--root", default="experiments/cartpole", type=Path)
    parser.add_argument("--resume", action="store_true", help="continue an existing run")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing run")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("overrides", nargs="*",
                        help="config overrides, e.g. min_norm_weight=0.2 seeds=0,1")
    args = parser.parse_args(argv)
    cfg = override(CartPoleDemoConfig(), args.overrides)
    run_dir, _ = pipeline.prepare_run_dir(args.root, args.run, to_dict(cfg), args.resume,
                                          args.overwrite)
    t_all = time.perf_counter()
    stages, reference = run_stages(cfg, run_dir, not args.no_progress)
    metrics = compare(cfg, run_dir, reference)
    metrics["stages"] = {k: {"train_seconds": v["summary"]["train_seconds"],
                             "env_steps": v["summary"]["env_steps"],
                             "env_steps_per_second": v["summary"]["env_steps_per_second"]}
                         for k, v in stages.items()}
    metrics["total_wall_seconds"] = time.perf_counter() - t_all
    metrics["device"] = str(jax.devices()[0].device_kind)
    pipeline.write_json(run_dir / "metrics.json", metrics)
    _print_table(metrics, run_dir)
    return metrics


def compare(cfg: CartPoleDemoConfig, run_dir: Path, reference) -> dict:
    """All three policies of every seed on the same initial states; the gap between
    the residual's and DH's filtered actions along the residual's trajectories; Fig. 3."""
    metrics, trajs, envs, acts = {"seeds": list(cfg.seeds)}, {}, {}, {}
    for kind in ("reference", "dh", "residual"):
        policies = [load_policy(run_dir / kind / "policies" / f"s{s}") for s in cfg.seeds]
        act = policy_fn(policies[0][1])
        stacked = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *[p[0] for p in policies])
        members = [Member(f"s{s}", s) for s in cfg.seeds]
        if kind == "reference":
            env_fn, hps = (lambda p: CartPole(cfg.cartpole)), [{} for _ in members]
        else:
            task = tasks.filter_task(kind, cfg.cartpole, cfg.dh, reference, cfg.weights(kind))
            env_fn = _eval_env_fn(kind, cfg, reference)
            hps = [{"filter": {**task.hparams["filter"],
                               "reference_mask": np.asarray(reference.mask([i]))}}
                   for i in range(len(members))]
        rows, traj = tasks.evaluate_rollouts(env_fn, act, stacked, members, hps,
                                             cfg.eval_episodes, cfg.cartpole.episode_length,
                                             cfg.eval_seed)
        metrics[kind] = {"per_seed": rows, **_mean_rows(rows)}
        trajs[kind], envs[kind], acts[kind] = traj, (env_fn, hps), (act, stacked)
    metrics["residual_vs_dh_abs_action_gap"] = _action_gaps(cfg, trajs, envs, acts)
    from ressafe_jax.plots import cartpole_figure  # matplotlib only when plotting
    cartpole_figure({k: v[0] for k, v in trajs.items()}, cfg, run_dir / "figure.png",
                    **_figure_actions(cfg, trajs["residual"][0], envs, acts))
    return metrics


def _eval_env_fn(kind, cfg, reference):
    base = CartPole(cfg.cartpole)
    if kind == "residual":
        return lambda p: ResidualSafetyFilter(base, reference, p["filter"])
    return lambda p: HyperplaneSafetyFilter(base, reference, p["filter"], input_mode="reference")


def _mean_rows(rows: list[dict]) -> dict:
    keys = [k for k, v in rows[0].items() if isinstance(v, float)]
    return {k: float(np.mean([r[k] for r in rows])) for k in keys}


def _filtered_actions(kind, envs, acts, seed_index, obs):
    """The applied action of filter `kind` (seed_index) at actor observations obs [N, O],
    whose last entry is a_ref (the residual's observation; DH reads the state part)."""
    env_fn, hps = envs[kind]
    act, stacked = acts[kind]
    env = env_fn({**hps[seed_index], "curriculum": {}})
    params = jax.tree_util.tree_map(lambda x: x[seed_index], stacked)
    u = obs[:, -1:]
    if kind == "dh":
        obs = obs[:, :-1]
    return jax.vmap(lambda o, uu: env.applied_action(act(params, {"actor": o}), uu))(obs, u)


def _action_gaps(cfg, trajs, envs, acts) -> dict:
    """Per seed, mean |u_residual - u_DH| over the states of the residual's trajectories."""
    gaps = []
    for i, t in enumerate(trajs["residual"]):
        obs = jnp.asarray(t["obs"]).reshape(-1, t["obs"].shape[-1])
        u_res = _filtered_actions("residual", envs, acts, i, obs)
        u_dh = _filtered_actions("dh", envs, acts, i, obs)
        alive = np.asarray(t["alive"]).reshape(-1)
        gap = np.abs(np.asarray(u_res - u_dh))[:, 0]
        gaps.append(float((gap * alive).sum() / alive.sum()))
    return {"per_seed": gaps, "mean": float(np.mean(gaps))}


def _figure_actions(cfg, traj, envs, acts) -> dict:
    """Panel (c) along the first residual trajectory of seed 0: a_ref, both filtered
    actions and DH's safe action set."""
    alive = np.asarray(traj["alive"][:, 0]) > 0
    obs = jnp.asarray(traj["obs"][alive, 0])
    act, stacked = acts["dh"]
    params = jax.tree_util.tree_map(lambda x: x[0], stacked)
    ab = np.asarray(jax.vmap(lambda o: jnp.clip(act(params, {"actor": o[:-1]}), -1, 1))(obs))
    return {"u_ref": np.asarray(obs[:, -1]),
            "u_dh": np.asarray(_filtered_actions("dh", envs, acts, 0, obs))[:, 0],
            "u_res": np.asarray(_filtered_actions("residual", envs, acts, 0, obs))[:, 0],
            "hyperplane": ab}


def _print_table(metrics: dict, run_dir: Path) -> None:
    print(f"\nCart-pole demo -> {run_dir} (seeds {metrics['seeds']})")
    print(f"{'policy':<10} {'seed':>4} {'safety rate':>11} {'final p':>8} {'task cost':>9}")
    for name in ("reference", "dh", "residual"):
        for r in metrics[name]["per_seed"]:
            print(f"{name:<10} {r['seed']:>4} {r['safety_rate']:>11.3f} "
                  f"{r['final_position_mean']:>8.3f} {r['task_cost_mean']:>9.3f}")
    gaps = metrics["residual_vs_dh_abs_action_gap"]
    print("mean |u_residual - u_DH| per seed: " + ", ".join(f"{g:.3f}" for g in gaps["per_seed"]))
    print(f"total wall time {metrics['total_wall_seconds']:.0f} s")


if __name__ == "__main__":
    try:
        main()
    except (ConfigError, FileNotFoundError, FileExistsError, checkpoint.CheckpointError) as err:
        sys.exit(f"error: {err}")
