"""ResSafe on the G1: the residual safety filter (`g1-residual`) and the
discriminating-hyperplane baseline (`g1-dh`) around frozen tracking policies.

    make train-g1                                  # CPU smoke run, a few minutes
    python -m ressafe_jax.train_g1 --preset gpu    # the paper's Table 1 residual
    python -m ressafe_jax.train_g1 --reference experiments/reference/general/s0-141M \\
        experiments/reference/general/s1-151M ...  # several checkpoints, one per episode

The reference: `--reference DIR[@STEP] ...` exported tracking checkpoints
(task g1-reference), stacked in one `ReferencePolicy`; every episode draws one
(`filter.reference_mask`), frozen, inside the compiled step. They must share
observations, actions, env config and motions; a single-motion reference brings
its own clip. The filter's base env is the references' own env (their exported
env config: action offsets, randomisation switches), changed only where the
filter's training needs it (`FILTER_ENV`): the paper's Table 8.

  - HuB dynamics randomisation as the reference had it;
  - payloads U(0, 3) kg on the six arm links in every training episode;
  - pushes every 4 s, v_max from 0 by the paper's episode-length curriculum
    (+0.01 m/s when the mean episode length is > 300 steps, -0.01 below 250,
    within [0, 0.5]), the curriculum state of each member;
  - the clip loops (G1EnvConfig.loop) from a uniform random start frame, and
    episodes end on a fall or at 1000 steps (20 s): long enough for the
    curriculum, whereas one 351-frame clip from a random frame lasts 175 steps
    on average.

Reward (the paper's Table 4, every weight traced under "filter", each term
logged as env/filter/rew_<term>): alive 1.6, base linear velocity 2.5 *
exp(-|v_xy|^2 / 0.3^2), base angular velocity 4 * exp(-|w|^2 / 1.2^2),
termination -60, minimal intervention -0.07 ||a_applied - a_ref||^2,
smoothness -0.01 ||a_t - a_{t-1}||^2.

Levers beside the paper's formulation, all traced (a sweep trains a grid of them in one
compile; `scripts/lever_study.sh` is the study that compares them): the stabilisation kernels
against the reference motion's own base velocities (`term/base_lin_vel_motion`,
`term/base_ang_vel_motion`, 0 by default; `envs.g1.rewards.safety_terms`), an L1 price on the
correction (`min_norm_l1_weight`), the share of training episodes that carry the payloads
(`env.payload_prob`, traced where the static `env.randomization.payload_prob` is below 1), and
the calm price (`min_norm_calm_weight`, `calm_price_cap`, `calm_terms_scale`; 0, 0, 1 by
default): on the steps the env reports calm (privileged: no payload, no push within
`push.disturbed_window` s) a correction costs more and the kernels pay less
(`filters.residual`; `scripts/calm_study.sh`), and the calm pull (`calm_pull_weight`, 0 by
default): on those steps the PPO loss pulls the actor's mean correction toward 0, the
reward unchanged (`scripts/pull_study.sh`).

The lambda curriculum (`--lambda-curriculum`, off by default; residual tasks only): the
min-norm weight moves over each member's training, linearly from `filter.min_norm_weight`
(lambda0, the first update's) to `filter.min_norm_final` (lambda1; default the member's own
lambda0, a constant) over `filter.min_norm_ramp` env steps (0: lambda1 throughout),

    lambda(t) = lambda0 + (lambda1 - lambda0) * clip(t / ramp, 0, 1)

(`filters.base.min_norm_schedule`). Both are traced hparams, so a grid sweeps them in one
compile. t is the member's curriculum state `min_norm_env_steps`: the env steps it trained
under the schedule, num_envs x rollout_length more after each PPO update. Every update,
the first included, prices the correction at lambda(t) of its own start; the curriculum's
`min_norm_weight`, logged as curriculum/min_norm_weight, is lambda after the update (the
next update's). `--resume` restores the whole curriculum state. A warm start (`--init-from`,
`--init`) takes the curriculum from its source's export: after a source that trained with
the curriculum the clock goes on along the schedule; after any other source (an export of an
earlier version, or of a run without the flag) it starts at 0. Without the flag, nothing of
this exists: the hparams, the curriculum state and the training are those of earlier
versions.

Observations: actor 122 = proprioception 93 + a_ref 29 (Table 6); critic
691 = rigid bodies 447 + applied action 29 + two proprioception frames 186 +
a_ref 29 (Table 5). `--actor-obs critic` gives the actor the critic's 691 (the
paper's Appendix B: its Table 1 and 2 residuals use the full state).
`--actor-obs history` gives it the deployable state at t and t-1, 186 + a_ref 29 = 215
(not the paper's: a deployable actor that can see one step of the dynamics).

Table numbers are the paper's, in its order: 1-2 results, 3 real world, 4 reward,
5 critic and 6 actor observations, 7 hyperparameters, 8 randomisation.

PPO: the paper's Table 7, with two documented changes for the return scale:
the per-step reward reaches 8.1 and the termination -60, so values reach
hundreds; the value loss is not clipped (an absolute +-0.2 clip would let the
critic move 0.2 per update) and the critic learns returns of reward x 0.1
(`ppo.reward_scale`; advantages are normalised, so the policy gradient is
unchanged). The residual starts at Delta ~ 0: the actor's last layer is
initialised at scale 0.01 (`ppo.networks.ActorCritic`), so the first
evaluation is the reference's own.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import jax
import numpy as np

from ressafe_jax import paths, policies
from ressafe_jax.config import ConfigError, check, override, override_in, to_dict
from ressafe_jax.envs.g1 import G1TrackingEnv, default_params
from ressafe_jax.envs.g1 import randomize as R
from ressafe_jax.envs.g1.config import (
    G1EnvConfig,
    check_env_hparams,
    set_traced_defaults,
    split_env_overrides,
)
from ressafe_jax.evaluation.g1 import (
    CONDITIONS,
    by_split,
    evaluate_filters,
    evaluation_config,
    markdown_table,
    parse_conditions,
    with_zero_policy,
)
from ressafe_jax.filters import HyperplaneSafetyFilter, ResidualSafetyFilter
from ressafe_jax.filters.base import ACTOR_OBS, min_norm_schedule, validate_weights
from ressafe_jax.policies import load_motions, load_references, reference_env_config
from ressafe_jax.ppo.train import Curriculum
from ressafe_jax.tasks.base import Member, Options, Task, TaskSpec, option

DEFAULT_REFERENCE = paths.DEFAULT_REFERENCE  # found by paths.default_reference()
REFERENCE_KINDS = ("g1-reference",)
EPISODE_LENGTH = 1000  # steps (20 s at 50 Hz): the time limit of a looping clip

# What the filter's training changes in the references' env (module docstring).
FILTER_ENV = {"loop": True, "random_start": True, "start.sampling": "uniform",
              "start.motions": "uniform", "push.enabled": True,
              "push.curriculum": "episode_length", "push.vmax_init": 0.0,
              "randomization.payload": True, "randomization.payload_prob": 1.0,
              "randomization.payload_max_mass": 3.0}

RESIDUAL_WEIGHTS = {"alive_bonus": 1.6, "min_norm_weight": 0.07, "smoothness_weight": 0.01,
                    "termination_penalty": 60.0, "term/base_lin_vel": 2.5,
                    "term/base_ang_vel": 4.0, "term/base_lin_vel_motion": 0.0,
                    "term/base_ang_vel_motion": 0.0}
# DH: the formulation the cart-pole study arrived at (filters/hyperplane.py,
# experiments/cartpole/README.md), not RL-DH's all-random inputs: uniform actions on
# all 29 joints drop the G1 within a fraction of a second, more surely than they drop
# the pole, so the only hyperplane that survives them pins u (a controller, not a set).
# "mixed" inputs (uniform on 1 % of the steps, a_ref on the others), the "box" plane,
# the min-norm price of the projection's correction at the residual's lambda, the same
# price on 16 fixed virtual inputs (coverage), the bound bonus and the residual's
# survival and stabilisation terms (experiments/ressafe/README.md, "The DH"). The share
# is 1 %, not the cart-pole's 10 %: U is the joint-limit box (up to +-10 action units
# a joint), and a half-space removes one direction of a uniform 29-dim input, so it
# cannot make one safe; the more uniform inputs, the shorter the episodes under a plane
# that allows all of U (scripts/probe_dh_input_share.py), and at 10 % the falls no plane
# prevents dominate the return and the push curriculum (> 300 steps to rise) never starts.
DH_INPUT_MODE = "mixed"
DH_PLANE = "box"
# --dh-plane anchored (filters/hyperplane.py): the plane's boundary placed relative to a_ref,
# its uniform inputs and coverage inputs in the cube of half-width --dh-radius around a_ref
# ("local" inputs). With "box" the G1's DH never intervened (experiments/ressafe/README.md:
# moving a_ref excludes half of U, and the coverage term charges more than survival pays).
DH_PLANES = ("box", "anchored")
DH_RADIUS = 1.0  # action units (0.25 effort / kp rad a joint)
# The lambda curriculum (module docstring): its two filter weights beside min_norm_weight
# (min_norm_final's default is the member's own min_norm_weight) and its curriculum state.
LAMBDA_WEIGHTS = {"min_norm_final": 0.0, "min_norm_ramp": 0.0}
LAMBDA_CLOCK = "min_norm_env_steps"  # env steps trained under the schedule
LAMBDA_NOW = "min_norm_weight"  # lambda after the last update (logged; the env uses the clock)
DH_WEIGHTS = {"alive_bonus": 1.6, "termination_penalty": 60.0, "smoothness_weight": 0.0,
              "bound_bonus": 1.6, "term/base_lin_vel": 2.5, "term/base_ang_vel": 4.0,
              "min_norm_weight": 0.07, "coverage_weight": 0.07, "random_input_prob": 0.01}

# The paper's Table 7, but for the initial std: 0.5 is in the paper's action units,
# and in ours (0.25 effort / kp rad per unit, 0.07-0.55 rad) a N(0, 0.5^2) residual
# makes the Baseline fall where 0.3 does not (RESULTS.md, Transfer checks); 0.3 is also
# the std the references trained with. Its learning rate 1e-3 is the start of rsl_rl's
# KL-adaptive schedule (desired KL 0.01, rsl_rl's and HuB's default), which keeps each
# update from moving the residual far; a fixed 1e-3 lets a few updates grow the
# correction until every episode falls.
FILTER_PPO = dict(rollout_length=36, num_minibatches=12, num_epochs=5, learning_rate=1e-3,
                  gamma=0.99, gae_lambda=0.95, clip_eps=0.2, entropy_coef=0.001,
                  max_grad_norm=5.0, value_coef=1.0, init_std=0.3,
                  hidden_sizes=(512, 256, 128), lr_schedule="adaptive", desired_kl=0.01,
                  clip_value_loss=False, reward_scale=0.1)
PRESETS = {
    # one member, a few minutes: a smoke run that learns little
    "cpu": {"num_envs": 24, "total_env_steps": 24 * 36 * 2 * 3, "updates_per_chunk": 2,
            "eval_episodes": 4, "stages": 1},
    # 12288 envs, where the env alone nears its best throughput on one GPU
    # (BENCHMARKS.md); 36 steps x 12288 = 442 k samples per update
    "gpu": {"num_envs": 12288, "total_env_steps": 100_000_000, "updates_per_chunk": 5,
            "eval_episodes": 1000, "stages": 4},
}


def filter_setup(specs: list[str], env_overrides: list[str] | dict,
                 dynamics: str = "trained", evaluation: dict | None = None) -> dict:
    """What every filter around the references `specs` shares: {"reference",
    "references" (path, step, env steps per checkpoint), "env_config", "motions",
    "motion_id", "short_names"}. Checks that the references fit one base env.
    evaluation: an evaluation's own env overrides (`evaluation.g1.evaluation_overrides`)."""

    reference, infos = load_references(specs, REFERENCE_KINDS)
    configs = [to_dict(reference_env_config(i["meta"])) for i in infos]
    motions = [load_motions(i["path"], i["meta"]) for i in infos]
    for info, cfg, mot in zip(infos[1:], configs[1:], motions[1:]):
        if mot.qpos.shape != motions[0].qpos.shape or not np.array_equal(
                np.asarray(mot.qpos), np.asarray(motions[0].qpos)):
            raise ConfigError(f"--reference: {info['path']} tracks other motions than "
                              f"{infos[0]['path']}: references of one filter share a motion set")
        if cfg != configs[0]:
            raise ConfigError(f"--reference: {info['path']} was trained in another env "
                              f"config than {infos[0]['path']}")
    env_cfg = override(reference_env_config(infos[0]["meta"]), FILTER_ENV)
    env_cfg = override_in("env", env_cfg, env_overrides)
    if dynamics == "nominal":
        env_cfg = override(env_cfg, {"randomization.dynamics": False})
    env_cfg = override(env_cfg, evaluation or {})
    own_clip = (Path(infos[0]["path"]) / "motion.npz").exists()
    setup = {"reference": reference, "env_config": env_cfg, "motions": motions[0],
             "motion_id": 0 if own_clip else None,
             "references": [{"path": i["path"], "step": i["step"],
                             "label": i["meta"].get("label"),
                             "env_steps": i["meta"].get("env_steps"),
                             "total_env_steps": i["meta"].get("total_env_steps")}
                            for i in infos],
             "short_names": [_short_name(i) for i in infos]}
    _check_reference_fits(setup, infos[0]["meta"])
    return setup


def reference_specs(task_meta: dict, near: str | Path | None = None) -> list[str]:
    """The "DIR@STEP" specs of the references a filter was built around (its task meta);
    relative paths are looked up from the working folder, then above `near`, the
    filter's export (`paths.locate`)."""
    return [f"{paths.locate(r['path'], near)}@{r['step']}"
            for r in task_meta.get("references", [])]


def _short_name(info: dict) -> str:
    return f"{Path(info['path']).name}@{info['step']}"


def _check_reference_fits(setup: dict, meta: dict) -> None:
    """The references' network must read this env's observation and act in its box."""
    env = G1TrackingEnv(setup["motions"], setup["env_config"])
    obs = env.observation_size["actor"]
    if tuple(meta["obs_size"]["actor"]) != tuple(obs):
        raise ConfigError(f"--reference: {setup['references'][0]['path']} reads actor "
                          f"observations of size {meta['obs_size']['actor']}, the env gives "
                          f"{list(obs)}")
    low, high = env.action_bounds
    if meta["action_size"] != env.action_size or not (
            np.allclose(meta["action_low"], low) and np.allclose(meta["action_high"], high)):
        raise ConfigError(f"--reference: {setup['references'][0]['path']} acts in another "
                          f"action space (size {meta['action_size']}) than the env "
                          f"(size {env.action_size}, offsets "
                          f"{setup['env_config'].action_offset!r})")


def make_filter(kind: str, setup: dict, params: dict, actor_obs: str,
                evaluation: bool = False, dh: dict | None = None, env_class=G1TrackingEnv):
    """The filter env of `kind` ("residual" or "dh") around the setup's references, for the traced
    `params` {"env", "filter", "curriculum"} (missing parts take defaults).
    evaluation: full clips from frame 0 of every motion; the DH projects a_ref. Training
    plays the setup's "train_motions" where it has them (`hold_out_motions`).
    dh: the DH's {"plane", "radius"} (an export's meta["dh"]; None: box, as before it
    was recorded). env_class: the base env (G1TrackingEnv's signature)."""

    cfg = evaluation_config(setup["env_config"]) if evaluation else setup["env_config"]
    curriculum = params.get("curriculum", {})
    env_params = {**params.get("env", {}), **base_env_curriculum(curriculum)}
    motions = setup["motions"] if evaluation else setup.get("train_motions", setup["motions"])
    base = env_class(motions, cfg, env_params)
    weights = scheduled_weights(params.get("filter"), curriculum)
    if kind not in ("residual", "dh"):
        raise ValueError(f"kind: 'residual' or 'dh', got {kind!r}")
    if kind == "residual":
        return ResidualSafetyFilter(base, setup["reference"], weights, actor_obs=actor_obs)
    dh = dh or {"plane": DH_PLANE, "radius": DH_RADIUS}
    training_inputs = "local" if dh["plane"] == "anchored" else DH_INPUT_MODE
    return HyperplaneSafetyFilter(base, setup["reference"], weights,
                                  input_mode="reference" if evaluation else training_inputs,
                                  actor_obs=actor_obs, plane=dh["plane"], radius=dh["radius"])


def export_filter_env(task_meta: dict, specs: list[str], env_params: dict,
                      actor_obs: str | None = None, dynamics: str = "trained"):
    """(the evaluation env of an exported filter around the references `specs`, their
    setup): the export's filter and env overrides (its meta's task_meta), the base env's
    traced `env_params`; `actor_obs` another actor observation than the export's (e.g.
    for a probe that plays no policy)."""
    setup = filter_setup(specs, task_meta["filter_env_overrides"], dynamics=dynamics)
    env = make_filter(task_meta["filter"], setup, {"env": env_params},
                      actor_obs or task_meta["actor_obs"], evaluation=True,
                      dh=task_meta.get("dh"))
    return env, setup


def base_env_curriculum(curriculum: dict) -> dict:
    """The curriculum state the base env reads (push v_max): the lambda curriculum's is
    the filter's."""
    return {k: v for k, v in curriculum.items() if k not in (LAMBDA_CLOCK, LAMBDA_NOW)}


def lambda_at(weights: dict, env_steps) -> jax.Array:
    """The lambda curriculum's min-norm weight after `env_steps` (module docstring)."""
    return min_norm_schedule(weights["min_norm_weight"], weights["min_norm_final"],
                             weights["min_norm_ramp"], env_steps)


def scheduled_weights(weights: dict | None, curriculum: dict) -> dict | None:
    """The filter's reward weights at the curriculum's clock: with the lambda curriculum's
    weights, min_norm_weight = lambda(t) and those weights left out; without, unchanged."""
    if weights is None or "min_norm_ramp" not in weights:
        return weights
    if LAMBDA_CLOCK not in curriculum:
        raise ConfigError(f"filter.min_norm_ramp: the lambda curriculum needs its clock, "
                          f"curriculum[{LAMBDA_CLOCK!r}] (the task's curriculum_init)")
    rest = {k: v for k, v in weights.items() if k not in LAMBDA_WEIGHTS}
    return {**rest, "min_norm_weight": lambda_at(weights, curriculum[LAMBDA_CLOCK])}


def advance_lambda(curriculum: dict, filter_weights: dict, steps_per_update: int) -> dict:
    """The lambda curriculum after one PPO update of `steps_per_update` env steps."""
    clock = curriculum[LAMBDA_CLOCK] + steps_per_update
    return {**curriculum, LAMBDA_CLOCK: clock, LAMBDA_NOW: lambda_at(filter_weights, clock)}


ACTOR_OBS_HELP = {"safety": "the deployable 122 dims",
                  "critic": "the 691-dim state (on hardware it needs a base-velocity estimate)",
                  "history": "the deployable state at t and t-1, 215 dims"}


def actor_obs_option(default: str):
    """The --actor-obs field of a filter task's Options, its default named first."""
    names = [default, *(n for n in ACTOR_OBS if n != default)]
    return option(default, "; ".join(f"{n}: {ACTOR_OBS_HELP[n]}" for n in names),
                  choices=ACTOR_OBS)


@dataclasses.dataclass(frozen=True)
class FilterOptions(Options):
    """g1-residual's own settings (`tasks.make("g1-residual", ...)`, or its flags)."""

    reference: tuple[str, ...] = option(
        (), f"frozen tracking checkpoints DIR[@STEP] (none: {DEFAULT_REFERENCE})",
        metavar="DIR[@STEP]")
    actor_obs: str = actor_obs_option("safety")
    held_out_motions: int = option(0, "hold every N-th motion of a multi-motion reference "
                                   "set (i %% N == N - 1) out of training, for evaluation on "
                                   "motions the filter never saw (0: none)")
    eval_conditions: str = option(",".join(CONDITIONS), "the conditions the run's "
                                  "evaluation plays, comma-separated (default all)")
    lambda_curriculum: bool = option(False, "move the min-norm weight over training, "
                                     "linearly from filter.min_norm_weight to "
                                     "filter.min_norm_final (default: the same, a constant) "
                                     "over filter.min_norm_ramp env steps per member (0: the "
                                     "final value throughout); both traced, logged as "
                                     "curriculum/min_norm_weight")

    def __post_init__(self):
        check(self.actor_obs in ACTOR_OBS, "--actor-obs",
              f"must be one of {ACTOR_OBS}, got {self.actor_obs!r}")
        check(self.held_out_motions == 0 or self.held_out_motions >= 2, "--held-out-motions",
              f"0 or >= 2 (every N-th motion), got {self.held_out_motions}")
        self.conditions  # an unknown name is refused here, before anything compiles

    @property
    def conditions(self) -> tuple[str, ...]:
        return parse_conditions(self.eval_conditions, "--eval-conditions")


@dataclasses.dataclass(frozen=True)
class DHOptions(FilterOptions):
    """g1-dh's own settings: the residual's, and the plane (filters/hyperplane.py)."""

    dh_plane: str = option(DH_PLANE, "box: the threshold's level within U; anchored: the "
                           "boundary placed relative to a_ref, inputs probed near it",
                           choices=DH_PLANES)
    dh_radius: float = option(DH_RADIUS, "anchored plane: the scale of b and the half-width "
                              "of the local inputs' cube around a_ref, in action units")

    def __post_init__(self):
        super().__post_init__()
        check(self.dh_plane in DH_PLANES, "--dh-plane",
              f"one of {', '.join(DH_PLANES)}, got {self.dh_plane!r}")
        check(bool(np.isfinite(self.dh_radius) and self.dh_radius > 0), "--dh-radius",
              f"a positive number of action units, got {self.dh_radius}")

    @property
    def dh(self) -> dict:
        return {"plane": self.dh_plane, "radius": float(self.dh_radius)}


@dataclasses.dataclass(frozen=True)
class MinimalOptions(FilterOptions):
    """g1-residual-minimal's settings: the residual's, its actor on the full state."""

    actor_obs: str = actor_obs_option("critic")


GENERAL = Path("experiments/reference/general")  # the general tracking checkpoints


@dataclasses.dataclass(frozen=True)
class GeneralOptions(FilterOptions):
    """g1-residual-general's settings: the residual's, around the general family's train
    checkpoints (`policies.split`) by default, every 4th motion held out of training."""

    reference: tuple[str, ...] = option(
        (), f"frozen tracking checkpoints DIR[@STEP] (none: the train half of {GENERAL})",
        metavar="DIR[@STEP]")
    held_out_motions: int = option(4, "hold every N-th motion (i %% N == N - 1) out of "
                                   "training (0: none)")


def build(kind: str, options: FilterOptions, ppo, overrides: dict) -> Task:
    """The g1-residual / g1-dh task (module docstring)."""
    dh = options.dh if kind == "dh" else None
    static, traced = split_env_overrides(overrides["env"])
    setup = filter_setup(list(options.reference) or _default_references(options), static)
    split = hold_out_motions(setup, options.held_out_motions)
    env_cfg = setup["env_config"]
    known = (ResidualSafetyFilter if kind == "residual" else HyperplaneSafetyFilter).weights
    check_lambda_curriculum(kind, options, overrides["filter"])
    known = {**known, **LAMBDA_WEIGHTS} if options.lambda_curriculum else known
    weights = {**known, **(RESIDUAL_WEIGHTS if kind == "residual" else DH_WEIGHTS),
               **overrides["filter"]}
    if options.lambda_curriculum:
        weights["min_norm_final"] = overrides["filter"].get("min_norm_final",
                                                            weights["min_norm_weight"])
    validate_weights(weights, known)
    weights["reference_mask"] = np.ones(setup["reference"].num_checkpoints, np.float32)
    env_defaults = default_params(env_cfg)
    motion_id = -1.0 if setup["motion_id"] is None else float(setup["motion_id"])
    hparams = {"env": {"payload_max_mass": env_defaults["payload_max_mass"],
                       "payload_prob": env_defaults["payload_prob"], "motion_id": motion_id},
               "filter": weights}
    set_traced_defaults(hparams["env"], traced, ("payload_max_mass", "payload_prob"))
    curriculum = Curriculum(update=lambda c, hp, stats: {
        **c, "push_vmax": R.push_curriculum(c["push_vmax"], stats, env_cfg.push)})
    meta = {"env_config": to_dict(env_cfg), "references": setup["references"],
            "filter_env_overrides": static, "actor_obs": options.actor_obs,
            "filter": kind, "motion_id": setup["motion_id"], "dh": dh, "motion_split": split}
    task = Task(name=f"g1-{kind}", ppo=ppo, hparams=hparams, episode_length=EPISODE_LENGTH,
                env_fn=lambda p: make_filter(kind, setup, p, options.actor_obs, dh=dh),
                curriculum=curriculum, curriculum_init={"push_vmax": env_cfg.push.vmax_init},
                meta=meta, table=_table, training_panels=TRAINING_PANELS,
                check_hparams=lambda hp: _check_hparams(hp, known, env_cfg))
    if options.lambda_curriculum:
        with_lambda_curriculum(task, "min_norm_final" in overrides["filter"])
    task.evaluate = lambda ppo_, policies, members, episodes: evaluate_members(
        kind, setup, options.actor_obs, ppo_, policies, members, episodes, dh, split,
        options.conditions)
    return task


def check_lambda_curriculum(kind: str, options: FilterOptions, filter_overrides: dict) -> None:
    """--lambda-curriculum is the residual's; its weights need it."""
    if options.lambda_curriculum and kind != "residual":
        raise ConfigError(f"--lambda-curriculum: schedules the residual filter's lambda "
                          f"(g1-residual, g1-residual-general), not g1-{kind}'s")
    for name in LAMBDA_WEIGHTS:
        if name in filter_overrides and not options.lambda_curriculum:
            raise ConfigError(f"filter.{name}: a weight of the lambda curriculum; train "
                              "with --lambda-curriculum to set it")


def with_lambda_curriculum(task: Task, task_sets_final: bool) -> None:
    """`task` (built without it) with the lambda curriculum (module docstring): its clock
    and lambda in the curriculum state, advanced after the push curriculum at every
    update, its panel in training.png, and min_norm_final defaulting to each member's own
    min_norm_weight unless the task's overrides set it."""
    push, steps = task.curriculum.update, task.ppo.steps_per_update
    task.curriculum = Curriculum(update=lambda c, hp, stats: advance_lambda(
        push(c, hp, stats), hp["filter"], steps))
    task.curriculum_init = {**task.curriculum_init, LAMBDA_CLOCK: 0.0,
                            LAMBDA_NOW: float(lambda_at(task.hparams["filter"], 0.0))}
    task.training_panels = (*task.training_panels,
                            ("curriculum/min_norm_weight", "lambda, the min-norm weight"))
    task.meta["lambda_curriculum"] = True
    if not task_sets_final:
        task.member_defaults = final_at_own_lambda


def final_at_own_lambda(hparams: dict, member: Member) -> dict:
    """A member's hparams whose min_norm_final, unless the member sets it, is its own
    min_norm_weight (a constant lambda by default, whatever lambda a grid gives it)."""
    if "min_norm_final" in member.hparams.get("filter", {}):
        return hparams
    weights = hparams["filter"]
    return {**hparams, "filter": {**weights, "min_norm_final": weights["min_norm_weight"]}}


def _default_references(options: FilterOptions) -> list[str]:
    """The general filter's train checkpoints, or the single-motion filters' Baseline."""
    if not isinstance(options, GeneralOptions):
        return [paths.default_reference()]
    if not GENERAL.is_dir():
        raise ConfigError(f"--reference: {GENERAL} (the general checkpoints) is not under the "
                          "working folder; run from the project's root or name the references")
    return policies.split_specs(GENERAL)["train"]


def motion_split(num_motions: int, every: int) -> dict[str, list[int]]:
    """{"train", "held_out"} motion ids: every `every`-th motion (i % every == every - 1)
    held out, the others trained on."""
    ids = list(range(num_motions))
    held = [i for i in ids if i % every == every - 1]
    return {"train": [i for i in ids if i not in held], "held_out": held}


def hold_out_motions(setup: dict, every: int) -> dict | None:
    """The split of a multi-motion setup's motions (None without --held-out-motions); the
    setup's "train_motions" are then the train ones, which training plays alone."""
    if not every:
        return None
    if setup["motion_id"] is not None or setup["motions"].num_motions < every:
        raise ConfigError(f"--held-out-motions: needs references that play a motion set of "
                          f">= {every} motions (these play {setup['motions'].num_motions})")
    split = motion_split(setup["motions"].num_motions, every)
    setup["train_motions"] = setup["motions"].select(split["train"])
    return split


def _check_hparams(hparams: dict, known: dict, env_cfg: G1EnvConfig) -> None:
    validate_weights(hparams["filter"], known)
    check_env_hparams(hparams["env"], env_cfg)


EVAL_SEED = 12345  # every filter run's evaluation episodes (the Tables' and Fig. 4's)


def evaluate_members(kind, setup, actor_obs, ppo, policies, members: list[Member],
                     episodes: int, dh: dict | None = None,
                     split: dict | None = None, conditions=CONDITIONS) -> list[dict]:
    """The trained members around their own references, with the references alone on
    the same episodes (`evaluation.g1.evaluate_filters`, every condition); with a motion
    split, each row also by split (`evaluation.g1.by_split`)."""

    refs = list(range(setup["reference"].num_checkpoints))
    act = lambda params, obs: ppo.policy(params, obs)
    build_env = lambda p_env: make_filter(kind, setup, {"env": p_env}, actor_obs, True, dh)
    results = evaluate_filters(build_env, act, with_zero_policy(policies), refs,
                               setup["motions"], [setup["motion_id"]] * (len(members) + 1),
                               episodes, jax.random.PRNGKey(EVAL_SEED), {"push_vmax": 0.0},
                               conditions=conditions)
    rows = []
    for m, per_ref in zip(members, results):
        for r, res in enumerate(per_ref):
            rows.append({"label": f"{m.label} + {setup['short_names'][r]}", "member": m.label,
                         "seed": m.seed, "reference_index": r, **m.info, **res})
    rows += [{"label": f"{setup['short_names'][r]} alone", "member": None,
              "reference_index": r, **res} for r, res in enumerate(results[-1])]
    return [{**r, "splits": by_split(r, split)} for r in rows] if split else rows


def _table(rows: list[dict]) -> str:
    return markdown_table([(r["label"], r) for r in rows], filters=True)


TRAINING_PANELS = (("episode/return", "episode return"),
                   ("episode/length", "episode length (steps)"),
                   ("episode/termination_rate", "falls / finished episodes"),
                   ("curriculum/push_vmax", "push v_max (m/s)"),
                   ("env/filter/delta_norm", "mean ||a_applied - a_ref||"),
                   ("env/e_pos_l_mm", "E_pos-l (mm)"))


RESIDUAL = TaskSpec(name="g1-residual",
                    summary="ResSafe: residual safety filter around frozen G1 tracking policies",
                    ppo=FILTER_PPO, presets=PRESETS, build=lambda *a: build("residual", *a),
                    options=FilterOptions, root="g1")
# g1-residual-minimal: the calm pull (issue 50) with the full-state actor, the formulation
# measured to meet every target of issue 50 but pushes (experiments/ressafe/
# calm-pull-full-state-gpu-53M, 3 seeds at Table 1's 53.1 M env steps: 1.0-1.4 % loaded falls,
# no unloaded fall in 1000, tracking at 0.94-0.98 x the Baseline's, the unloaded correction
# about 0.2 x the loaded one). The paper's reward; the PPO loss pulls the mean correction
# toward 0 on calm steps; a quarter of the training episodes unloaded. `--actor-obs safety`
# keeps the deployable 122 dims (calm-pull-gpu-53M, -71M, -84M: 3.8-5.0 % loaded falls at
# 84.0 M). The user's own overrides of these win.
MINIMAL_FILTER = {"calm_pull_weight": 0.3}
MINIMAL_ENV = ("randomization.payload_prob=0.75",)


def build_minimal(options: FilterOptions, ppo, overrides: dict) -> Task:
    """g1-residual with the calm pull's defaults (MINIMAL_FILTER, MINIMAL_ENV). The task,
    and so its exports' kind, stays g1-residual, which evaluate, export and transfer
    load; the run's config names the registry entry."""
    return build("residual", options, ppo, {
        **overrides, "env": [*MINIMAL_ENV, *overrides["env"]],
        "filter": {**MINIMAL_FILTER, **overrides["filter"]}})


DH = TaskSpec(name="g1-dh",
              summary="discriminating-hyperplane filter around frozen G1 tracking policies",
              ppo=FILTER_PPO, presets=PRESETS, build=lambda *a: build("dh", *a),
              options=DHOptions, root="g1")
GENERAL_RESIDUAL = TaskSpec(
    name="g1-residual-general",
    summary="ResSafe over the general tracking checkpoints and motions, motions held out",
    ppo=FILTER_PPO, presets=PRESETS, build=lambda *a: build("residual", *a),
    options=GeneralOptions, root="g1")
MINIMAL_RESIDUAL = TaskSpec(
    name="g1-residual-minimal",
    summary="ResSafe with the calm pull and a full-state actor: the correction off where "
    "the reference is safe",
    ppo=FILTER_PPO, presets=PRESETS, build=build_minimal, options=MinimalOptions, root="g1")
