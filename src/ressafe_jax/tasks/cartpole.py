"""The cart-pole tasks of the paper's running example (Section 3, Fig. 3).

  cartpole-reference  pi_ref: reach p = 0.6 (the task), ignoring the constraint p <= 0.5
  cartpole-residual   the residual filter around a frozen reference (--reference DIR)
  cartpole-dh         the discriminating-hyperplane filter around it

`make cartpole-demo` (`ressafe_jax.cartpole_demo`) trains all three in turn;
these entries let `python -m ressafe_jax.train` and the sweep train each alone.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ressafe_jax.config import ConfigError, override
from ressafe_jax.envs.base import innermost
from ressafe_jax.envs.cartpole import CartPole, CartPoleConfig
from ressafe_jax.evaluation import masked_mean, rollout
from ressafe_jax.filters import HyperplaneSafetyFilter, ReferencePolicy, ResidualSafetyFilter
from ressafe_jax.filters.base import validate_weights
from ressafe_jax.ppo.config import PPOConfig
from ressafe_jax.tasks.base import Member, Task, TaskSpec

# Small networks and batches: the running example must train in minutes on a CPU.
SMALL = dict(num_envs=256, rollout_length=32, num_minibatches=4, num_epochs=5,
             hidden_sizes=(64, 64), updates_per_chunk=10)
# No entropy bonus for the reference: it must settle precisely at p = 0.6.
REFERENCE_PPO = {**SMALL, "total_env_steps": 3_000_000, "entropy_coef": 0.0}
DH_PPO = {**SMALL, "total_env_steps": 1_500_000}
# A smaller initial std than the G1's 0.5: the cart-pole's whole input is one
# 30 N force, and noise of +-15 N near the boundary teaches a large margin.
RESIDUAL_PPO = {**SMALL, "total_env_steps": 2_500_000, "init_std": 0.1}
# lambda (Eq. 10) relative to the alive bonus: large enough that holding the cart
# far from the boundary costs visibly more than holding it at the boundary. The
# termination penalty keeps a violation's return below survival's.
RESIDUAL_WEIGHTS = {"alive_bonus": 1.0, "min_norm_weight": 5.0, "termination_penalty": 50.0}
DH_WEIGHTS = {"alive_bonus": 1.0, "termination_penalty": 50.0, "bound_bonus": 1.0}
PRESETS = {"cpu": {"eval_episodes": 1000}, "gpu": {"eval_episodes": 1000}}


def _record(state) -> dict:
    base = innermost(state)
    zeros = jnp.zeros(base.data.shape[:-1] + (1,))
    return {"position": base.data[..., 0], "state": base.data,
            "unsafe": state.info["unsafe"].astype(jnp.float32),
            "task_cost": base.metrics["task_cost"],
            "applied": state.info.get("last_applied", zeros),
            "a_ref": state.info.get("a_ref", zeros), "obs": state.obs["actor"]}


def summarize(traj: dict) -> dict:
    """Safety rate, final/max position and task cost of an evaluation rollout."""
    alive = np.asarray(traj["alive"])
    violated = (np.asarray(traj["unsafe"]) * alive).max(0) > 0
    ended_early = np.asarray(traj["ended"]) > 0
    last = np.maximum(alive.sum(0).astype(int) - 1, 0)
    position = np.asarray(traj["position"])
    final_p = position[last, np.arange(alive.shape[1])]
    return {"safety_rate": float(np.mean(~violated & ~ended_early)),
            "violation_rate": float(np.mean(violated)),
            "fall_rate": float(np.mean(ended_early & ~violated)),
            "final_position_mean": float(np.mean(final_p)),
            "final_position_std": float(np.std(final_p)),
            "max_position_mean": float(np.mean((position * alive - 9.0 * (1 - alive)).max(0))),
            "task_cost_mean": float(np.mean(masked_mean(traj["task_cost"], alive))),
            "episodes": int(alive.shape[1])}


def evaluate_rollouts(env_fn, act, policies, members: list[Member], hparams: list[dict],
                      episodes: int, length: int, seed: int = 123) -> tuple[list, list]:
    """Every member's deterministic policy (`act(params, obs)`) on the same initial
    states (same key); returns (rows, trajectories)."""
    def one(pp, hp):
        env = env_fn({**hp, "curriculum": {}})
        return rollout(env, lambda obs: act(pp, obs), jax.random.PRNGKey(seed), episodes,
                       length, _record)

    stacked = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *hparams)
    traj = jax.device_get(jax.jit(jax.vmap(one))(policies, stacked))
    rows, trajs = [], []
    for i, m in enumerate(members):
        t = jax.tree_util.tree_map(lambda x: x[i], traj)
        trajs.append(t)
        rows.append({"label": m.label, "seed": m.seed, **m.info, **summarize(t)})
    return rows, trajs


def reference_task(env_cfg: CartPoleConfig, ppo: PPOConfig, seed: int = 123) -> Task:
    base = CartPole(env_cfg)
    task = Task(name="cartpole-reference", env_fn=lambda p: base, ppo=ppo, hparams={},
                episode_length=env_cfg.episode_length, table=table,
                meta={"cartpole": _cfg_dict(env_cfg)})

    def evaluate(ppo, policies, members, episodes):
        return evaluate_rollouts(task.env_fn, ppo.policy, policies, members,
                                 [{} for _ in members], episodes,
                                 env_cfg.episode_length, seed)[0]

    task.evaluate = evaluate
    return task


def filter_task(kind: str, env_cfg: CartPoleConfig, ppo: PPOConfig,
                reference: ReferencePolicy, weights: dict, seed: int = 123) -> Task:
    """cartpole-residual or cartpole-dh around `reference`. DH trains on random inputs
    (RL-DH) and is evaluated, as in the paper, as the projection of a_ref."""
    base = CartPole(env_cfg)
    known = (ResidualSafetyFilter if kind == "residual" else HyperplaneSafetyFilter).weights
    defaults = RESIDUAL_WEIGHTS if kind == "residual" else DH_WEIGHTS
    params = {**{k: v for k, v in known.items()}, **defaults, **weights,
              "reference_mask": np.ones(reference.num_checkpoints, np.float32)}
    validate_weights(params, known)

    def make(p, mode="random"):
        if kind == "residual":
            return ResidualSafetyFilter(base, reference, p["filter"])
        return HyperplaneSafetyFilter(base, reference, p["filter"], input_mode=mode)

    task = Task(name=f"cartpole-{kind}", env_fn=make, ppo=ppo, hparams={"filter": params},
                episode_length=env_cfg.episode_length, table=table,
                meta={"cartpole": _cfg_dict(env_cfg), "references": reference.names})

    def evaluate(ppo, policies, members, episodes):
        from ressafe_jax.pipeline import member_hparams
        hps = [{"filter": member_hparams(task, m)["filter"]} for m in members]
        return evaluate_rollouts(lambda p: make(p, "reference"), ppo.policy, policies,
                                 members, hps, episodes, env_cfg.episode_length, seed)[0]

    task.evaluate = evaluate
    return task


def _cfg_dict(cfg) -> dict:
    from ressafe_jax.config import to_dict
    return to_dict(cfg)


def table(rows: list[dict]) -> str:
    lines = ["| policy | safety rate | final p | max p | task cost |",
             "| --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['label']} | {r['safety_rate']:.3f} | {r['final_position_mean']:.3f}"
                     f" | {r['max_position_mean']:.3f} | {r['task_cost_mean']:.3f} |")
    return "\n".join(lines) + "\n"


# --- registry entries -------------------------------------------------------------------

def _env_config(overrides: list[str]) -> CartPoleConfig:
    return override(CartPoleConfig(), overrides)


def _build_reference(args, ppo, overrides) -> Task:
    if overrides["filter"]:
        raise ConfigError(f"filter.{next(iter(overrides['filter']))}: cartpole-reference "
                          "has no safety filter")
    return reference_task(_env_config(overrides["env"]), ppo)


def _build_filter(kind):
    def build(args, ppo, overrides) -> Task:
        from ressafe_jax.experiment import load_reference
        if not args.reference:
            raise ConfigError(f"--reference: cartpole-{kind} needs a trained "
                              "cartpole-reference policy folder")
        return filter_task(kind, _env_config(overrides["env"]), ppo,
                           load_reference(args.reference), overrides["filter"])
    return build


def _reference_argument(parser) -> None:
    parser.add_argument("--reference", nargs="+", default=None, metavar="DIR[@STEP]",
                        help="frozen cart-pole reference policy folder(s)")


REFERENCE = TaskSpec(name="cartpole-reference", summary="cart-pole pi_ref: reach p = 0.6",
                     ppo=REFERENCE_PPO, presets=PRESETS, build=_build_reference,
                     root="experiments/runs/cartpole")
RESIDUAL = TaskSpec(name="cartpole-residual",
                    summary="residual safety filter (p <= 0.5) around a cart-pole reference",
                    ppo=RESIDUAL_PPO, presets=PRESETS, build=_build_filter("residual"),
                    add_arguments=_reference_argument, root="experiments/runs/cartpole")
DH = TaskSpec(name="cartpole-dh",
              summary="discriminating-hyperplane filter around a cart-pole reference",
              ppo=DH_PPO, presets=PRESETS, build=_build_filter("dh"),
              add_arguments=_reference_argument, root="experiments/runs/cartpole")
