"""`make cartpole-demo`: the paper's running example (Section 3, Fig. 3) end to end.

Stages: train the reference policy on the task (reach p = 0.6), then the DH
filter and the residual filter around it (constraint p <= 0.5), then evaluate
all three on the same random initial states and draw Fig. 3.

    python -m ressafe_jax.cartpole_demo --run default [--resume|--overwrite] [key=value ...]

Writes experiments/cartpole/<run>/{metrics.json, figure.png, config.json,
reference/, dh/, residual/} (each stage folder holds its checkpoints and
metrics.jsonl).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ressafe_jax.config import ConfigError, check, override, to_dict
from ressafe_jax.envs.cartpole import CartPole, CartPoleConfig
from ressafe_jax.evaluation import masked_mean, rollout
from ressafe_jax.experiment import choose_run_dir, reference_from_stage, train_stage, write_json
from ressafe_jax.filters import HyperplaneSafetyFilter, ResidualSafetyFilter
from ressafe_jax.ppo.config import PPOConfig

# Small networks and batches: the running example must train in minutes on a CPU.
_SMALL = dict(num_envs=256, rollout_length=32, num_minibatches=4, num_epochs=5,
              hidden_sizes=(64, 64), updates_per_chunk=10)


@dataclasses.dataclass(frozen=True)
class CartPoleDemoConfig:
    cartpole: CartPoleConfig = CartPoleConfig()
    # No entropy bonus for the reference: it must settle precisely at p = 0.6.
    reference: PPOConfig = PPOConfig(**_SMALL, total_env_steps=3_000_000, seed=0,
                                     entropy_coef=0.0)
    dh: PPOConfig = PPOConfig(**_SMALL, total_env_steps=1_500_000, seed=1)
    # A smaller initial std than the G1's 0.5: the cart-pole's whole input is one
    # 30 N force, and noise of +-15 N near the boundary teaches a large margin.
    residual: PPOConfig = PPOConfig(**_SMALL, total_env_steps=2_500_000, seed=2, init_std=0.1)
    # lambda in Eq. (10). Relative to the alive bonus it must be large enough that
    # holding the cart far from the boundary (|Delta| ~ 0.5) costs visibly more
    # than holding it at the boundary (|Delta| ~ 0.15); see experiments/RESULTS.md.
    min_norm_weight: float = 5.0
    alive_bonus: float = 1.0
    # Paid once at a violation (the paper's G1 reward has -60). It keeps the
    # episode's reward sum below that of surviving although lambda*||Delta||^2
    # can exceed the alive bonus during hard braking.
    termination_penalty: float = 50.0
    dh_input_mode: str = "reference"  # or "random" (RL-DH)
    eval_episodes: int = 1000
    eval_seed: int = 123
    plot_episodes: int = 6

    def __post_init__(self):
        check(self.min_norm_weight >= 0, "min_norm_weight",
              f"must be >= 0, got {self.min_norm_weight}")
        check(self.termination_penalty >= 0, "termination_penalty",
              f"must be >= 0, got {self.termination_penalty}")
        check(self.eval_episodes > 0, "eval_episodes", "must be positive")
        check(self.dh_input_mode in ("reference", "random"), "dh_input_mode",
              f"must be 'reference' or 'random', got {self.dh_input_mode!r}")


def evaluate(env, policy, cfg: CartPoleDemoConfig) -> dict:
    """Rolls out `eval_episodes` episodes; returns per-step arrays (numpy)."""
    record = lambda s: {"position": s.data[..., 0], "state": s.data,
                        "unsafe": s.info["unsafe"].astype(jnp.float32),
                        "task_cost": s.metrics["task_cost"],
                        "applied": s.info.get("last_applied", jnp.zeros(s.data.shape[:-1] + (1,))),
                        "a_ref": s.info.get("a_ref", jnp.zeros(s.data.shape[:-1] + (1,))),
                        "obs": s.obs["actor"]}
    fn = jax.jit(lambda key: rollout(env, policy, key, cfg.eval_episodes,
                                     cfg.cartpole.episode_length, record))
    return jax.device_get(fn(jax.random.PRNGKey(cfg.eval_seed)))


def summarize(traj: dict) -> dict:
    alive = traj["alive"]
    violated = (traj["unsafe"] * alive).max(0) > 0
    ended_early = traj["ended"] > 0
    last = np.maximum(alive.sum(0).astype(int) - 1, 0)
    final_p = traj["position"][last, np.arange(alive.shape[1])]
    return {
        "safety_rate": float(np.mean(~violated & ~ended_early)),
        "violation_rate": float(np.mean(violated)),
        "fall_rate": float(np.mean(ended_early & ~violated)),
        "final_position_mean": float(np.mean(final_p)),
        "final_position_std": float(np.std(final_p)),
        "max_position_mean": float(np.mean((traj["position"] * alive + -9.0 * (1 - alive)).max(0))),
        "task_cost_mean": float(np.mean(masked_mean(traj["task_cost"], alive))),
        "episodes": int(alive.shape[1]),
    }


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--run", default="default", help="run name under --root")
    parser.add_argument("--root", default="experiments/cartpole", type=Path)
    parser.add_argument("--resume", action="store_true", help="continue an existing run")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing run")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("overrides", nargs="*", help="config overrides, e.g. min_norm_weight=0.2")
    args = parser.parse_args(argv)
    cfg = override(CartPoleDemoConfig(), args.overrides)
    run_dir = choose_run_dir(args.root, args.run, args.resume, args.overwrite)
    run_dir.mkdir(parents=True, exist_ok=True)
    write_json(run_dir / "config.json", to_dict(cfg))
    t_all = time.perf_counter()
    progress = not args.no_progress
    meta = {"experiment": "cartpole_demo", "config": to_dict(cfg)}
    base = CartPole(cfg.cartpole)
    T = cfg.cartpole.episode_length

    ref = train_stage("reference", lambda p: base, cfg.reference, {}, T, run_dir, args.resume,
                      meta, progress=progress)
    reference = reference_from_stage(ref)

    dh_params = {"alive_bonus": cfg.alive_bonus, "termination_penalty": cfg.termination_penalty}
    dh = train_stage("dh", lambda p: HyperplaneSafetyFilter(base, reference, p, cfg.dh_input_mode),
                     cfg.dh, dh_params, T, run_dir, args.resume, meta, progress=progress)
    res_params = {"alive_bonus": cfg.alive_bonus, "min_norm_weight": cfg.min_norm_weight,
                  "termination_penalty": cfg.termination_penalty}
    res = train_stage("residual", lambda p: ResidualSafetyFilter(base, reference, p),
                      cfg.residual, res_params, T, run_dir, args.resume, meta, progress=progress)

    # --- evaluation on the same initial states (same key) ---
    t_eval = time.perf_counter()
    dh_env = HyperplaneSafetyFilter(base, reference, dh_params, "reference")
    res_env = ResidualSafetyFilter(base, reference, res_params)
    ref_policy = lambda obs: reference(0, obs)
    dh_policy = lambda obs: dh["ppo"].policy(dh["policy_params"], obs)
    res_policy = lambda obs: res["ppo"].policy(res["policy_params"], obs)
    traj = {"reference": evaluate(base, ref_policy, cfg),
            "dh": evaluate(dh_env, dh_policy, cfg),
            "residual": evaluate(res_env, res_policy, cfg)}
    metrics = {name: summarize(t) for name, t in traj.items()}

    # |u_res - u_DH| at the states the DH-filtered runs visit (same obs [x, a_ref]).
    obs = traj["dh"]["obs"]
    alive = traj["dh"]["alive"]
    flat = {"actor": obs.reshape(-1, obs.shape[-1])}
    u_dh = jax.vmap(lambda o: dh_env.filter_action(dh_policy({"actor": o}), o[-1:]))(flat["actor"])
    u_res = jax.vmap(lambda o: res_env.filter_action(res_policy({"actor": o}), o[-1:]))(
        flat["actor"])
    u_dh = jnp.clip(u_dh, -1, 1)
    u_res = jnp.clip(u_res, -1, 1)
    gap = np.abs(np.asarray(u_res - u_dh)).reshape(alive.shape)
    metrics["residual_vs_dh_abs_action_gap"] = float((gap * alive).sum() / alive.sum())
    eval_seconds = time.perf_counter() - t_eval

    metrics["stages"] = {
        name: {"wall_seconds": st["wall_seconds"], "env_steps": st["env_steps"],
               "env_steps_per_second": st["env_steps_per_second"],
               "env_steps_per_second_after_compile": st["env_steps_per_second_after_compile"]}
        for name, st in (("reference", ref), ("dh", dh), ("residual", res))}
    metrics["stages"]["evaluation"] = {"wall_seconds": eval_seconds,
                                       "env_steps": 3 * cfg.eval_episodes * T}
    from ressafe_jax.plots import cartpole_figure  # matplotlib only when plotting

    cartpole_figure(traj, dh_env, dh_policy, res_env, res_policy, cfg, run_dir / "figure.png")
    metrics["total_wall_seconds"] = time.perf_counter() - t_all
    metrics["device"] = str(jax.devices()[0].device_kind)
    write_json(run_dir / "metrics.json", metrics)
    _print_table(metrics, run_dir)
    return metrics


def _print_table(metrics: dict, run_dir: Path) -> None:
    print(f"\nCart-pole demo -> {run_dir}")
    print(f"{'policy':<10} {'safety rate':>11} {'final p':>8} {'task cost':>9}")
    for name in ("reference", "dh", "residual"):
        m = metrics[name]
        print(f"{name:<10} {m['safety_rate']:>11.3f} {m['final_position_mean']:>8.3f} "
              f"{m['task_cost_mean']:>9.3f}")
    print(f"mean |u_residual - u_DH| = {metrics['residual_vs_dh_abs_action_gap']:.3f}")
    print(f"total wall time {metrics['total_wall_seconds']:.0f} s")


if __name__ == "__main__":
    try:
        main()
    except (ConfigError, FileNotFoundError, FileExistsError) as err:
        raise SystemExit(f"error: {err}")
