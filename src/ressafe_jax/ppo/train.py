"""Pure-functional PPO: `init(key, hparams, curriculum) -> TrainState`, `train_chunk(state)`.

`make_ppo` reads the static config and returns pure functions. One
`train_chunk` scans `updates_per_chunk` PPO updates; each update is a rollout
scan, GAE, and `num_epochs x num_minibatches` Adam steps. Everything numeric
that one may want to sweep lives in `state.hparams` as arrays, one namespace
per owner so that names never collide:

  hparams = {"ppo": {learning_rate, gamma, ...},   # PPOConfig.NUMERIC_FIELDS
             "env": {...},                        # the base env's traced params
             "filter": {...}}                     # a safety filter's reward weights

What training itself learns along the way (the push curriculum's v_max, the
tracking env's start-hazard table) is not a hyperparameter: it lives in
`state.curriculum`, a dict of arrays. The env is rebuilt inside the trace from

  env_fn({"env": hparams["env"], "filter": hparams["filter"], ..., "curriculum": curriculum})

so `jax.vmap(train_chunk)` over a batch of hparams trains a grid in one
compile, and each member follows its own curriculum. A `Curriculum` is

  update(curriculum, hparams, stats) -> curriculum    after every PPO update
  record(env_state) -> {name: array}                 optional, per step

with stats {"episodes", "episode_length" (mean), "terminations"} of the
update's finished episodes and, with `record`, stats["steps"] holding its
values of the state *before* each step [T, N] plus "terminated" (done by a
failure, not a time limit): e.g. the tracking env's motion and frame, for
failure-weighted start frames. Scalar curriculum entries are logged as
metrics "curriculum/<name>".
"""

from __future__ import annotations

import functools
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import optax
from brax.training.acme import running_statistics
from flax import struct

from ressafe_jax.envs.base import Env
from ressafe_jax.envs.wrappers import wrap_for_training
from ressafe_jax.ppo.config import PPOConfig
from ressafe_jax.ppo.losses import Transition, compute_gae, ppo_loss
from ressafe_jax.ppo.networks import ActorCritic, make_inference_fn, policy_obs

EnvFn = Callable[[dict[str, dict]], Env]


class Curriculum(NamedTuple):
    """What the trainer updates after every PPO update (module docstring)."""

    update: Callable[[dict, dict, dict], dict]
    record: Callable[[Any], dict] | None = None


@struct.dataclass
class TrainState:
    params: dict  # {"actor", "log_std", "critic"}
    opt_state: Any
    normalizer: running_statistics.RunningStatisticsState
    env_state: Any  # batched env State, leading dim num_envs
    key: jax.Array  # the trainer's RNG key (raw uint32[2])
    update_step: jax.Array  # PPO updates done, int32
    env_steps: jax.Array  # env steps done, float32 (exact up to 2^24 * steps_per_update)
    hparams: dict  # traced hyperparameters, see module docstring
    curriculum: dict  # state learned along training (push v_max, start hazard)


class PPO(NamedTuple):
    """The pure functions built by `make_ppo`, plus their static setup."""

    init: Callable[[jax.Array, dict], TrainState]
    train_chunk: Callable[[TrainState], tuple[TrainState, dict]]
    policy: Callable  # (policy_params, obs, key|None) -> action (clipped)
    policy_params: Callable[[TrainState], dict]
    learner_state: Callable[[TrainState], dict]
    net: ActorCritic
    env_fn: EnvFn
    config: PPOConfig
    action_bounds: tuple[jax.Array, jax.Array]


def _make_optimizer(cfg: PPOConfig, lr, max_grad_norm):
    return optax.chain(
        optax.inject_hyperparams(optax.clip_by_global_norm)(max_norm=max_grad_norm),
        optax.inject_hyperparams(optax.adam)(learning_rate=lr, b1=cfg.adam_b1, b2=cfg.adam_b2),
    )


def _get_lr(opt_state):
    return opt_state[1].hyperparams["learning_rate"]


def _set_lr(opt_state, lr):
    adam = opt_state[1]
    hyper = {**adam.hyperparams, "learning_rate": jnp.asarray(lr, jnp.float32)}
    return (opt_state[0], adam._replace(hyperparams=hyper))


def as_arrays(tree: dict) -> dict:
    """A (nested) dict of numbers as float32 arrays."""
    return jax.tree_util.tree_map(lambda v: jnp.asarray(v, jnp.float32), tree)


def default_hparams(cfg: PPOConfig, task_hparams: dict[str, dict] | None = None) -> dict:
    """The hparams pytree for one run: {"ppo": the config's numeric fields, and each
    namespace of `task_hparams` ("env", "filter", ...)}, as float32 arrays."""
    task_hparams = task_hparams or {}
    if "ppo" in task_hparams:
        raise ValueError("task_hparams: 'ppo' is the PPO config's namespace")
    return {"ppo": as_arrays(cfg.numeric()), **as_arrays(dict(task_hparams))}


def env_params(hparams: dict, curriculum: dict) -> dict:
    """What `env_fn` gets: every hparams namespace but "ppo", and the curriculum."""
    return {**{k: v for k, v in hparams.items() if k != "ppo"}, "curriculum": curriculum}


class _Setup(NamedTuple):
    """What the pure functions close over: static, built once by `make_ppo`."""

    cfg: PPOConfig
    net: ActorCritic
    low: jax.Array
    high: jax.Array
    env_fn: EnvFn
    episode_length: int
    curriculum: Curriculum | None

    def training_env(self, hparams: dict, curriculum_state: dict) -> Env:
        return wrap_for_training(self.env_fn(env_params(hparams, curriculum_state)),
                                 self.episode_length)


def make_ppo(env_fn: EnvFn, cfg: PPOConfig, task_hparams: dict[str, dict] | None,
             episode_length: int, curriculum: Curriculum | None = None,
             curriculum_init: dict | None = None) -> PPO:
    """Builds the pure PPO functions for the env made by `env_fn(env_params(...))`
    (module docstring). `task_hparams` and `curriculum_init` are one member's values,
    used here only to probe the env's shapes."""
    probe = env_fn(env_params(default_hparams(cfg, task_hparams),
                              as_arrays(dict(curriculum_init or {}))))
    net = ActorCritic(probe.observation_size, probe.action_size, cfg.hidden_sizes,
                      cfg.activation, cfg.init_std, cfg.max_std)
    low, high = (jnp.asarray(b, jnp.float32) for b in probe.action_bounds)
    setup = _Setup(cfg, net, low, high, env_fn, episode_length, curriculum)
    return PPO(init=functools.partial(_init, setup),
               train_chunk=functools.partial(_train_chunk, setup),
               policy=make_inference_fn(net, cfg.normalize_obs, low, high),
               policy_params=_policy_params, learner_state=_learner_state, net=net,
               env_fn=env_fn, config=cfg, action_bounds=(low, high))


def _init(setup: _Setup, key: jax.Array, hparams: dict,
          curriculum_state: dict | None = None) -> TrainState:
    cfg, net = setup.cfg, setup.net
    key_net, key_env, key_train = jax.random.split(key, 3)
    curriculum_state = as_arrays(dict(curriculum_state or {}))
    params = net.init(key_net)
    hp = hparams["ppo"]
    opt_state = _make_optimizer(cfg, hp["learning_rate"], hp["max_grad_norm"]).init(params)
    env_state = setup.training_env(hparams, curriculum_state).reset(
        jax.random.split(key_env, cfg.num_envs))
    return strong_types(TrainState(
        params=params, opt_state=opt_state, normalizer=net.init_normalizer(),
        env_state=env_state, key=key_train, update_step=jnp.zeros((), jnp.int32),
        env_steps=jnp.zeros((), jnp.float32), hparams=hparams, curriculum=curriculum_state))


def strong_types(tree):
    """`tree` with no weakly typed leaf (a Python scalar, or `jnp.where(c, 1.0, 0.0)`
    in an env). The state a chunk returns is the next chunk's input, and `lax.scan`
    lets a weak type through: were a leaf weak on one side only, the jitted chunk
    would compile a second time. Applied to init's state and to the chunk's."""
    def strong(x):
        weak = getattr(x, "weak_type", isinstance(x, (bool, int, float)))
        return jnp.asarray(x, jnp.result_type(x)) if weak else x

    return jax.tree_util.tree_map(strong, tree)


def _act(setup: _Setup, params, normalizer, obs, key):
    """Samples an action; returns (clipped action, raw action, mean, std, value)."""
    net = setup.net
    nobs = net.normalize(normalizer, obs, setup.cfg.normalize_obs)
    mean, std = net.mean_std(params, nobs["actor"])
    raw = mean + std * jax.random.normal(key, mean.shape)
    return jnp.clip(raw, setup.low, setup.high), raw, mean, std, net.value(params, nobs["critic"])


def _rollout(setup: _Setup, state: TrainState, env: Env):
    """`rollout_length` steps of every env: (env state, key, transitions [T, N],
    finished-episode sums, per-step metric means, the curriculum's per-step records)."""
    curriculum = setup.curriculum

    def step(carry, _):
        env_state, key = carry
        key, key_act = jax.random.split(key)
        obs = policy_obs(env_state.obs)
        action, raw, mean, std, value = _act(setup, state.params, state.normalizer, obs,
                                             key_act)
        nxt = env.step(env_state, action)
        done, truncated = nxt.done, nxt.info["truncation"]
        pull = env_state.info.get("pull_weight", jnp.zeros_like(done))
        tr = Transition(obs=obs, action=raw, log_prob=setup.net.log_prob(mean, std, raw),
                        mean=mean, std=std, value=value, reward=nxt.reward, done=done,
                        truncation=truncated, pull=pull)
        episode = {"episodes": done.sum(), "terminations": (done * (1.0 - truncated)).sum(),
                   "episode_return": (done * nxt.metrics["episode_return"]).sum(),
                   "episode_length": (done * nxt.metrics["episode_length"]).sum()}
        step_metrics = {k: v.mean() for k, v in nxt.metrics.items()
                        if k not in ("episode_return", "episode_length")}
        per_step = {}
        if curriculum is not None and curriculum.record is not None:
            per_step = {**curriculum.record(env_state), "terminated": done * (1.0 - truncated)}
        return (nxt, key), (tr, episode, step_metrics, per_step)

    key, key_roll = jax.random.split(state.key)
    (env_state, _), (traj, episodes, step_metrics, per_step) = jax.lax.scan(
        step, (state.env_state, key_roll), None, length=setup.cfg.rollout_length)
    return env_state, key, traj, episodes, step_metrics, per_step


def _learn(setup: _Setup, state: TrainState, data, hp: dict, key: jax.Array):
    """`num_epochs` x `num_minibatches` Adam steps on the flattened batch `data`
    (transitions, advantages, targets): (params, opt_state, loss metrics)."""
    cfg, net = setup.cfg, setup.net
    batch_size = cfg.num_envs * cfg.rollout_length
    minibatch_size = batch_size // cfg.num_minibatches
    tx = _make_optimizer(cfg, hp["learning_rate"], hp["max_grad_norm"])
    grad_fn = jax.value_and_grad(ppo_loss, has_aux=True)

    def minibatch_step(carry, mb):
        params, opt_state = carry
        batch, adv, tgt = mb
        (_, metrics), grads = grad_fn(params, state.normalizer, batch, adv, tgt, hp, net,
                                      cfg.normalize_obs, cfg.clip_value_loss)
        if cfg.lr_schedule == "adaptive":
            # rsl_rl's rule: shrink the step when the policy moved too far.
            lr, kl, target = _get_lr(opt_state), metrics["loss/approx_kl"], hp["desired_kl"]
            lr = jnp.where(kl > 2.0 * target, jnp.maximum(1e-5, lr / 1.5), lr)
            lr = jnp.where((kl < 0.5 * target) & (kl > 0.0), jnp.minimum(1e-2, lr * 1.5), lr)
            opt_state = _set_lr(opt_state, lr)
        updates, opt_state = tx.update(grads, opt_state, params)
        params = optax.apply_updates(params, updates)
        metrics["optim/grad_norm"] = jnp.sqrt(
            sum(jnp.sum(jnp.square(g)) for g in jax.tree_util.tree_leaves(grads)))
        return (params, opt_state), metrics

    def epoch(carry, key_perm):
        perm = jax.random.permutation(key_perm, batch_size)
        shuffled = jax.tree_util.tree_map(
            lambda x: x[perm].reshape((cfg.num_minibatches, minibatch_size) + x.shape[1:]),
            data)
        return jax.lax.scan(minibatch_step, carry, shuffled)

    opt_state = state.opt_state
    if cfg.lr_schedule == "linear":  # annealed to 0 at total_env_steps (cleanrl's anneal_lr)
        frac = jnp.clip(1.0 - state.env_steps / cfg.total_env_steps, 0.0, 1.0)
        opt_state = _set_lr(opt_state, hp["learning_rate"] * frac)
    (params, opt_state), loss_metrics = jax.lax.scan(
        epoch, (state.params, opt_state), jax.random.split(key, cfg.num_epochs))
    return params, opt_state, {k: v.mean() for k, v in loss_metrics.items()}


def _update(setup: _Setup, state: TrainState, _):
    """One PPO update: rollout, GAE, learning, observation statistics, curriculum."""
    cfg, net = setup.cfg, setup.net
    hp = state.hparams["ppo"]
    env = setup.training_env(state.hparams, state.curriculum)
    env_state, key, traj, episodes, step_metrics, per_step = _rollout(setup, state, env)

    # The loss sees the observations through the statistics the rollout acted
    # with, so that the ratio and KL compare the same function (0 before the first
    # step; the adaptive lr reacts to parameter changes only). The statistics take
    # in this rollout afterwards, for the next one.
    last_obs = net.normalize(state.normalizer, policy_obs(env_state.obs), cfg.normalize_obs)
    bootstrap = net.value(state.params, last_obs["critic"])
    # The critic learns the scaled return (PPOConfig.reward_scale); the policy
    # gradient, with normalised advantages, is the same either way.
    advantages, targets = compute_gae(
        traj.reward * hp["reward_scale"], traj.value, bootstrap, traj.done,
        traj.truncation, hp["gamma"], hp["gae_lambda"])
    batch_size = cfg.num_envs * cfg.rollout_length
    flat = lambda x: x.reshape((batch_size,) + x.shape[2:])
    key, key_epochs = jax.random.split(key)
    params, opt_state, metrics = _learn(
        setup, state, jax.tree_util.tree_map(flat, (traj, advantages, targets)), hp, key_epochs)

    normalizer = state.normalizer
    if cfg.normalize_obs:
        normalizer = running_statistics.update(normalizer, traj.obs,
                                               std_min_value=cfg.obs_std_min)
    metrics.update({f"env/{k}": v.mean() for k, v in step_metrics.items()})
    metrics["optim/learning_rate"] = _get_lr(opt_state)
    metrics["reward/mean"] = traj.reward.mean()
    metrics.update({f"sum/{k}": v.sum() for k, v in episodes.items()})
    curriculum_state = _next_curriculum(setup, state, episodes, per_step)
    metrics.update({f"curriculum/{k}": v for k, v in curriculum_state.items()
                    if jnp.ndim(v) == 0})
    new_state = state.replace(
        params=params, opt_state=opt_state, normalizer=normalizer, env_state=env_state,
        key=key, update_step=state.update_step + 1,
        env_steps=state.env_steps + batch_size, curriculum=curriculum_state)
    return new_state, metrics


def _next_curriculum(setup: _Setup, state: TrainState, episodes: dict, per_step: dict):
    """The curriculum state after one update (module docstring: `Curriculum`)."""
    if setup.curriculum is None:
        return state.curriculum
    count = episodes["episodes"].sum()
    stats = {"episodes": count, "terminations": episodes["terminations"].sum(),
             "episode_length": episodes["episode_length"].sum() / jnp.maximum(count, 1.0)}
    if per_step:
        stats["steps"] = per_step
    return setup.curriculum.update(state.curriculum, state.hparams, stats)


def _train_chunk(setup: _Setup, state: TrainState) -> tuple[TrainState, dict]:
    """`updates_per_chunk` PPO updates; metrics averaged over them."""
    state, metrics = jax.lax.scan(functools.partial(_update, setup), state, None,
                                  length=setup.cfg.updates_per_chunk)
    out = {k: v.mean() for k, v in metrics.items()
           if not k.startswith(("sum/", "curriculum/"))}
    episodes = metrics["sum/episodes"].sum()
    denom = jnp.maximum(episodes, 1.0)
    out["episode/count"] = episodes
    out["episode/return"] = metrics["sum/episode_return"].sum() / denom
    out["episode/length"] = metrics["sum/episode_length"].sum() / denom
    out["episode/termination_rate"] = metrics["sum/terminations"].sum() / denom
    out.update({k: v[-1] for k, v in metrics.items() if k.startswith("curriculum/")})
    return strong_types(state), out


def _policy_params(state: TrainState) -> dict:
    """What inference needs: the actor, its log-std and the normaliser."""
    norm = state.normalizer
    return {"actor": state.params["actor"], "log_std": state.params["log_std"],
            "normalizer": {"mean": norm.mean["actor"], "std": norm.std["actor"]}}


def _learner_state(state: TrainState) -> dict:
    """What a warm start needs (`warm_start`): all network parameters, the
    observation statistics and the current learning rate (Adam's moments are
    left out: a warm start restarts them)."""
    return {"params": state.params, "normalizer": state.normalizer,
            "learning_rate": _get_lr(state.opt_state)}


def warm_start(state: TrainState, learner: dict) -> TrainState:
    """`state` (fresh from `init`) with the parameters, observation statistics and
    learning rate of `learner` (`PPO.learner_state` of an earlier run, same network
    sizes): training goes on from those networks with fresh envs, a fresh RNG
    stream and restarted Adam moments. Works on member-stacked states too."""
    lr = jnp.broadcast_to(jnp.asarray(learner["learning_rate"], jnp.float32),
                          jnp.shape(_get_lr(state.opt_state)))
    like = lambda new, old: jax.tree_util.tree_map(
        lambda n, o: jnp.asarray(n, o.dtype), new, old)
    return state.replace(params=like(learner["params"], state.params),
                         normalizer=like(learner["normalizer"], state.normalizer),
                         opt_state=_set_lr(state.opt_state, lr))
