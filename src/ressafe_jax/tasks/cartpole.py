"""The cart-pole tasks of the paper's running example (Section 3, Fig. 3).

  cartpole-reference  pi_ref: reach p = 0.6 (the task), ignoring the constraint p <= 0.5
  cartpole-residual   the residual filter around a frozen reference (--reference DIR)
  cartpole-dh         the discriminating-hyperplane filter around it

`make cartpole-demo` (`ressafe_jax.workflows.cartpole_demo`) trains all three (the filters
side by side); these entries let `python -m ressafe_jax.train` and the sweep train each alone.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ressafe_jax.config import ConfigError, override, to_dict
from ressafe_jax.envs.base import innermost
from ressafe_jax.envs.cartpole import CartPole, CartPoleConfig, start_vector
from ressafe_jax.evaluation.rollout import masked_mean, rollout, rollout_batch
from ressafe_jax.filters import HyperplaneSafetyFilter, ReferencePolicy, ResidualSafetyFilter
from ressafe_jax.filters.base import validate_weights
from ressafe_jax.policies import load_reference
from ressafe_jax.ppo.config import PPOConfig
from ressafe_jax.tasks.base import Member, Options, Task, TaskSpec, member_hparams, option

# Where episodes start (CartPoleConfig fields), for every stage's training and the
# "train" evaluation set: from up to 1.3 m behind the constraint and already moving
# (what a user may reasonably start from; filters trained from U(-0.4, 0.4) at rest
# kept only 72-76 % of such episodes safe). WIDE_START is the second evaluation set,
# wider than training in p and in both velocities (theta as in training): the filters
# must hold off the distribution they were trained on.
# Both stop at p = 0.2: a start must be recoverable. The pole makes the cart-pole
# non-minimum-phase (to brake, the cart must first move further to tilt the pole
# back): over ~300 LQR gains the least overshoot past the start, from
# theta = +0.05 and p_dot = theta_dot = v toward the boundary, is 0.09 / 0.19 / 0.25
# / 0.32 m at v = 0.05 / 0.2 / 0.3 / 0.4 m/s, so starts at p = 0.4 moving at 0.3 m/s
# (the example) cross p = 0.5 whatever a filter does.
TRAIN_START = {"init_position": (-0.8, 0.2), "init_noise": 0.05, "init_velocity": 0.3}
WIDE_START = {"init_position": (-1.0, 0.2), "init_noise": 0.05, "init_velocity": 0.4}
# The reference's reward (alive_reward - cost): the precision well at the target
# (CartPoleConfig.precision_cost) makes the last centimetres worth learning (without
# it three seeds settled anywhere in 0.51-0.66 m); alive_reward 3 keeps the reward
# positive from the farthest starts (|p - 0.6| + well ~ 2.6), else dropping the pole
# early pays (measured: 55 % falls with a well and alive_reward 1).
TASK_ENV = {"precision_cost": 1.0, "precision_width": 0.1, "alive_reward": 3.0}

# Networks and batches sized for a 4-dimensional system on a CPU: two layers of 32
# (a quarter of the flops of 64-64, whose width the stages did not need), 256 envs.
# All three stages: the critic unclipped and learning returns scaled by 0.1 (PPO's
# absolute value clip of +-0.2 per update held value targets of ~100-200 back for
# hundreds of updates), and rsl_rl's KL-adaptive learning rate.
SMALL = dict(num_envs=256, rollout_length=32, num_minibatches=4, num_epochs=5,
             hidden_sizes=(32, 32), updates_per_chunk=10, clip_value_loss=False,
             lr_schedule="adaptive", reward_scale=0.1)
# A small entropy bonus keeps the reference's std from collapsing (with none it fell
# to ~0.01 and a late PPO step of KL 0.1 wrecked a seed's policy). Its final position
# still drifts by a few centimetres from one chunk to the next, so its checkpoint is
# selected too (VALIDATION, `reference_score`).
REFERENCE_PPO = {**SMALL, "total_env_steps": 1_200_000, "entropy_coef": 0.005}
# The DH (filters/hyperplane.py; DH_OPTIONS below): its safety horizon set by gamma 0.97
# (1 / (1 - gamma) = 33 steps, 0.67 s: the time the cart needs to brake), its policy
# std bounded by 0.3 with an entropy bonus of 0.02. Measured over seeds 0-11 around
# the same references and residuals (experiments/cartpole/README.md, "The DH"): with
# the std unbounded and entropy 0.05 the std grew to 10^2-10^3 (actions are clipped
# to the box, so past it the std costs nothing and the bonus keeps paying), the
# sampled planes became random +-1 and the mean policy went untrained: mean
# |u_res - u_DH| 0.18-0.65 on all twelve seeds, one seed's DH oscillating. Bounded at
# 0.3: 0.02-0.14 on eleven; with the "graded" plane every seed's DH safe; with entropy
# 0.02 every DH target on every seed (gaps <= 0.10 at 2 M and at 2.5 M steps).
DH_PPO = {**SMALL, "total_env_steps": 2_000_000, "init_std": 0.2, "max_std": 0.3,
          "learning_rate": 1e-3, "gamma": 0.97, "entropy_coef": 0.02}
# The residual: the DH's safety horizon (gamma 0.97) and an entropy bonus of 0.05 (its
# correction is not clipped where it acts, so its std stays small: no bound needed).
# Measured over seeds 0-11 at 1.5 M steps, min_norm_weight 2, around an earlier set of
# references (README, "The residual"): with gamma 0.99 it held the cart up to 0.62 m
# short of the boundary (final p down to -0.12); with both settings as here 1000 of
# 1000 episodes stayed safe on 11 seeds, 999 on one. The initial std: 0.2 (+-6 N of
# the 30 N force); with 0.1 a seed settled into a limit cycle around p = -0.1.
RESIDUAL_PPO = {**SMALL, "total_env_steps": 1_500_000, "init_std": 0.2, "gamma": 0.97,
                "entropy_coef": 0.05}
# lambda (Eq. 10), the DH's min-norm weight: relative to the alive bonus, large enough
# that holding the cart far from the boundary costs visibly more than holding it at
# the boundary (lambda 1 held it up to 0.15 m further back than 2, lambda 4 less safe
# on the wide set). The termination penalty keeps a violation's return below survival's.
RESIDUAL_WEIGHTS = {"alive_bonus": 1.0, "min_norm_weight": 2.0, "termination_penalty": 200.0}
# DH: the graded anchored plane (b <= 0 allows a_ref; b > 0 moves the boundary
# b radius min(|a|, 1) past it), so that exploration noise on b is a correction of
# a_ref of its own size, as the residual's is, and a plane of undecided side cuts
# little; "local" inputs (uniform within radius of a_ref on a share random_input_prob
# of the steps, a_ref on the others) with the min-norm term on both, RL-DH's bound
# bonus and the residual's survival terms, and the coverage price (mean min-norm
# correction of fixed virtual inputs around a_ref) at 0.1.
DH_INPUT_MODE = "local"
DH_PLANE = "graded"
DH_RADIUS = 1.0  # half the width of U = [-1, 1]
DH_OPTIONS = {"input_mode": DH_INPUT_MODE, "plane": DH_PLANE, "radius": DH_RADIUS}
DH_WEIGHTS = {"alive_bonus": 1.0, "termination_penalty": 200.0, "bound_bonus": 1.0,
              "min_norm_weight": 2.0, "coverage_weight": 0.1, "random_input_prob": 0.1}
PRESETS = {"cpu": {"eval_episodes": 1000}, "gpu": {"eval_episodes": 1000}}
# The filters' checkpoint selection (pipeline.RunOptions.select_every; the demo
# validates every 2 chunks): episodes from the training starts, on initial states of
# their own (the evaluation's seed + seed_offset), scored by `selection_score`;
# scores within one episode (1 / episodes) of the best so far are a tie, which the
# later policy wins. Measured on seeds 3-5 (experiments/cartpole/README.md): without
# selection, late updates left the DH of seed 4 at 83 % safety and the residual of
# seed 5 at 0 %.
# The reference's selection scores the final position's mean distance from the target
# (`reference_score`); position_tolerance (m) is its tie.
VALIDATION = {"episodes": 256, "seed_offset": 1, "intervention_price": 0.02,
              "position_tolerance": 0.002}


def task_config(**overrides) -> CartPoleConfig:
    """The cart-pole of the tasks: TRAIN_START and TASK_ENV over CartPoleConfig's
    defaults, then `overrides` (fields)."""
    return CartPoleConfig(**{**TRAIN_START, **TASK_ENV, **overrides})


def _record(state) -> dict:
    base = innermost(state)
    zeros = jnp.zeros(base.data.shape[:-1] + (1,))
    return {"position": base.data[..., 0], "state": base.data,
            "unsafe": state.info["unsafe"].astype(jnp.float32),
            "task_cost": base.metrics["task_cost"],
            "applied": state.info.get("last_applied", zeros),
            "a_ref": state.info.get("a_ref", zeros), "obs": state.obs["actor"],
            # |applied - input| of the step that led here (a filter's correction)
            "correction": state.metrics.get("filter/delta_norm", zeros[..., 0])}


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


def rollout_program(env_fn, act, episodes: int, length: int, seed: int = 123,
                    starts: jax.Array | None = None):
    """jit(vmap over members) of `episodes` deterministic rollouts from the initial
    states of PRNGKey(seed): (stacked policies, stacked hparams) -> trajectories.
    starts [S, 4] (`envs.cartpole.start_vector` rows; None: the env's own): the same
    episodes from each of S start distributions, set s's at [:, s * episodes + i], all
    in one program (episode i of every set from the same key: paired starts)."""
    def one(pp, hp):
        env = env_fn({**hp, "curriculum": {}})
        policy = lambda obs: act(pp, obs)
        key = jax.random.PRNGKey(seed)
        if starts is None:
            return rollout(env, policy, key, episodes, length, _record)
        keys = jnp.tile(jax.random.split(key, episodes), (len(starts), 1))
        per_episode = jnp.repeat(jnp.asarray(starts, jnp.float32), episodes, axis=0)
        state0 = jax.vmap(lambda k, st: env.reset_to(k, start=st))(keys, per_episode)
        return rollout_batch(jax.vmap(env.step), jax.vmap(policy), state0, length, _record)

    return jax.jit(jax.vmap(one))


def evaluate_rollouts(env_fn, act, policies, members: list[Member], hparams: list[dict],
                      episodes: int, length: int, seed: int = 123) -> tuple[list, list]:
    """Every member's deterministic policy (`act(params, obs)`) on the same initial
    states (same key); returns (rows, trajectories)."""
    return program_rows(rollout_program(env_fn, act, episodes, length, seed), policies,
                        members, hparams)


def evaluate_sets(env_fn, act, policies, members: list[Member], hparams: list[dict],
                  sets: dict[str, CartPoleConfig], episodes: int, length: int,
                  seed: int = 123) -> dict[str, tuple[list, list]]:
    """`evaluate_rollouts` on each start set of `sets` (name -> the config whose start
    distribution it is), all sets in one program: {name: (rows, trajectories)}."""
    starts = jnp.stack([start_vector(c) for c in sets.values()])
    traj = _run(rollout_program(env_fn, act, episodes, length, seed, starts), policies,
                hparams)
    out = {}
    for s, name in enumerate(sets):
        cut = slice(s * episodes, (s + 1) * episodes)
        # [M, T, N, ...] per step; "ended" [M, N] and "initial" [M, N, ...] per episode
        part = {k: v[:, :, cut] for k, v in traj.items() if k not in ("ended", "initial")}
        part["ended"] = traj["ended"][:, cut]
        part["initial"] = {k: v[:, cut] for k, v in traj["initial"].items()}
        out[name] = _rows(part, members)
    return out


def _run(program, policies, hparams: list[dict]) -> dict:
    """The program's trajectories (member-stacked, on the host)."""
    stacked = jax.tree_util.tree_map(lambda *x: np.stack([np.asarray(v) for v in x]),
                                     *hparams)
    return jax.device_get(program(policies, stacked))


def _rows(traj: dict, members: list[Member]) -> tuple[list, list]:
    """(one summary row per member, one trajectory per member) of stacked trajectories."""
    rows, trajs = [], []
    for i, m in enumerate(members):
        t = jax.tree_util.tree_map(lambda x: x[i], traj)
        trajs.append(t)
        rows.append({"label": m.label, "seed": m.seed, **m.info, **summarize(t)})
    return rows, trajs


def program_rows(program, policies, members: list[Member],
                 hparams: list[dict]) -> tuple[list, list]:
    """(rows, trajectories) of a `rollout_program` run on the members' policies."""
    return _rows(_run(program, policies, hparams), members)


def selection_score(traj: dict) -> float:
    """A filter's validation score (checkpoint selection): its safety rate, less
    VALIDATION["intervention_price"] per unit of mean |u - a_ref| (the correction,
    averaged over the steps played), so that safety comes first and, among nearly
    equally safe policies, the least intervening wins."""
    alive = np.asarray(traj["alive"])
    correction = np.asarray(traj["correction"])
    mean_correction = float((correction * alive).sum() / max(alive.sum(), 1.0))
    return summarize(traj)["safety_rate"] - VALIDATION["intervention_price"] * mean_correction


def reference_score(traj: dict, target: float) -> float:
    """The reference's validation score: minus the mean distance of the final position
    from the target (m) over the validation episodes, less the share of them in which
    the pole fell."""
    alive = np.asarray(traj["alive"])
    last = np.maximum(alive.sum(0).astype(int) - 1, 0)
    final_p = np.asarray(traj["position"])[last, np.arange(alive.shape[1])]
    return -float(np.mean(np.abs(final_p - target))) - summarize(traj)["fall_rate"]


def _validator(env_fn, length: int, seed: int, hparams_of, score):
    """task.validate: the members' policies on `episodes` episodes of their own (key
    seed + VALIDATION["seed_offset"]), one `score(trajectory)` each; the program is
    compiled once per run (per PPO object)."""
    compiled = {}

    def validate(ppo, policies, members):
        if compiled.get("ppo") is not ppo:
            compiled.update(ppo=ppo, program=rollout_program(
                env_fn, ppo.policy, VALIDATION["episodes"], length,
                seed + VALIDATION["seed_offset"]))
        trajs = program_rows(compiled["program"], policies, members, hparams_of(members))[1]
        return [score(t) for t in trajs]

    return validate


def reference_task(env_cfg: CartPoleConfig, ppo: PPOConfig, seed: int = 123,
                   validation: bool = False) -> Task:
    """cartpole-reference; with `validation` (the demo's), checkpoints can be selected
    by the final position's distance from the target (`reference_score`)."""
    base = CartPole(env_cfg)
    task = Task(name="cartpole-reference", env_fn=lambda p: base, ppo=ppo, hparams={},
                episode_length=env_cfg.episode_length, table=table,
                meta={"cartpole": to_dict(env_cfg)})
    no_hparams = lambda members: [{} for _ in members]

    def evaluate(ppo, policies, members, episodes):
        return evaluate_rollouts(task.env_fn, ppo.policy, policies, members,
                                 no_hparams(members), episodes, env_cfg.episode_length,
                                 seed)[0]

    task.evaluate = evaluate
    if validation:
        task.validate = _validator(task.env_fn, env_cfg.episode_length, seed, no_hparams,
                                   lambda t: reference_score(t, env_cfg.target_position))
        task.select_tolerance = VALIDATION["position_tolerance"]
    return task


def own_reference(reference: ReferencePolicy, params: dict) -> tuple[ReferencePolicy, dict]:
    """(the one checkpoint that params["reference_mask"] selects, as a reference of its
    own; the params without the mask). Its weights are picked once per step (a dot with
    the one-hot mask: the checkpoint's, exactly), where a K-checkpoint reference runs
    all K networks for every env and keeps one action (K = the demo's seeds)."""
    mask = jnp.asarray(params["reference_mask"], jnp.float32)
    weights = jax.tree_util.tree_map(lambda x: jnp.tensordot(mask, x, axes=1),
                                     reference.params)
    rest = {k: v for k, v in params.items() if k != "reference_mask"}
    return ReferencePolicy(reference.apply, [weights], ["member"]), rest


def check_one_hot(params: dict) -> None:
    """A member of a task built with one_reference=True filters exactly one checkpoint."""
    mask = np.asarray(params["reference_mask"])
    if not (np.sum(mask == 1) == 1 and np.all((mask == 0) | (mask == 1))):
        raise ConfigError(f"filter.reference_mask: one_reference needs a one-hot mask "
                          f"(one checkpoint per member), got {mask.tolist()}")


def filter_env_fn(kind: str, base: CartPole, reference: ReferencePolicy, dh: dict,
                  one_reference: bool):
    """The filter's env_fn: params {"filter": ...} (and a DH input mode) -> the env.
    dh: {"input_mode", "plane", "radius"} (filters/hyperplane.py)."""
    def make(p, mode=dh["input_mode"]):
        ref, fp = own_reference(reference, p["filter"]) if one_reference \
            else (reference, p["filter"])
        if kind == "residual":
            return ResidualSafetyFilter(base, ref, fp)
        return HyperplaneSafetyFilter(base, ref, fp, input_mode=mode, plane=dh["plane"],
                                      radius=dh["radius"])

    return make


def filter_task(kind: str, env_cfg: CartPoleConfig, ppo: PPOConfig,
                reference: ReferencePolicy, weights: dict, seed: int = 123,
                dh: dict | None = None, one_reference: bool = False) -> Task:
    """cartpole-residual or cartpole-dh around `reference`. DH trains on dh["input_mode"]
    inputs (default DH: DH_INPUT_MODE, DH_PLANE, DH_RADIUS) and is evaluated, as in the
    paper, as the projection of a_ref. one_reference: every member's reference_mask is
    one-hot and its filter runs that checkpoint alone (`own_reference`); else each
    episode draws a checkpoint within the member's mask. Checkpoints are selected by
    `selection_score`."""
    dh = {**DH_OPTIONS, **(dh or {})}
    known = (ResidualSafetyFilter if kind == "residual" else HyperplaneSafetyFilter).weights
    defaults = RESIDUAL_WEIGHTS if kind == "residual" else DH_WEIGHTS
    params = {**{k: v for k, v in known.items()}, **defaults, **weights,
              "reference_mask": np.ones(reference.num_checkpoints, np.float32)}
    validate_weights(params, known)
    make = filter_env_fn(kind, CartPole(env_cfg), reference, dh, one_reference)
    evaluated = lambda p: make(p, "reference")  # DH projects a_ref, as in the paper

    def check_member(hp):
        validate_weights(hp["filter"], known)
        if one_reference:
            check_one_hot(hp["filter"])

    def hparams_of(members):  # the task's weights under each member's overrides
        return [{"filter": member_hparams(task, m)["filter"]} for m in members]

    def evaluate(ppo, policies, members, episodes):
        return evaluate_rollouts(evaluated, ppo.policy, policies, members,
                                 hparams_of(members), episodes, env_cfg.episode_length,
                                 seed)[0]

    task = Task(name=f"cartpole-{kind}", env_fn=make, ppo=ppo, hparams={"filter": params},
                episode_length=env_cfg.episode_length, table=table, check_hparams=check_member,
                meta={"cartpole": to_dict(env_cfg), "references": reference.names,
                      **({"dh": dh} if kind == "dh" else {})},
                evaluate=evaluate, select_tolerance=1.0 / VALIDATION["episodes"],
                validate=_validator(evaluated, env_cfg.episode_length, seed, hparams_of,
                                    selection_score))
    return task


def table(rows: list[dict]) -> str:
    lines = ["| policy | safety rate | final p | max p | task cost |",
             "| --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['label']} | {r['safety_rate']:.3f} | {r['final_position_mean']:.3f}"
                     f" | {r['max_position_mean']:.3f} | {r['task_cost_mean']:.3f} |")
    return "\n".join(lines) + "\n"


# --- registry entries -------------------------------------------------------------------

def _env_config(overrides: list[str]) -> CartPoleConfig:
    return override(task_config(), overrides)


@dataclasses.dataclass(frozen=True)
class FilterOptions(Options):
    """cartpole-residual's and cartpole-dh's own setting: the reference they filter."""

    reference: tuple[str, ...] = option((), "frozen cart-pole reference policy folder(s)",
                                        metavar="DIR[@STEP]")


def _build_reference(options, ppo, overrides) -> Task:
    if overrides["filter"]:
        raise ConfigError(f"filter.{next(iter(overrides['filter']))}: cartpole-reference "
                          "has no safety filter")
    return reference_task(_env_config(overrides["env"]), ppo)


def _build_filter(kind):
    def build(options: FilterOptions, ppo, overrides) -> Task:
        if not options.reference:
            raise ConfigError(f"--reference: cartpole-{kind} needs a trained "
                              "cartpole-reference policy folder")
        return filter_task(kind, _env_config(overrides["env"]), ppo,
                           load_reference(list(options.reference)), overrides["filter"])
    return build


REFERENCE = TaskSpec(name="cartpole-reference", summary="cart-pole pi_ref: reach p = 0.6",
                     ppo=REFERENCE_PPO, presets=PRESETS, build=_build_reference,
                     root="cartpole")
RESIDUAL = TaskSpec(name="cartpole-residual",
                    summary="residual safety filter (p <= 0.5) around a cart-pole reference",
                    ppo=RESIDUAL_PPO, presets=PRESETS, build=_build_filter("residual"),
                    options=FilterOptions, root="cartpole")
DH = TaskSpec(name="cartpole-dh",
              summary="discriminating-hyperplane filter around a cart-pole reference",
              ppo=DH_PPO, presets=PRESETS, build=_build_filter("dh"),
              options=FilterOptions, root="cartpole")
