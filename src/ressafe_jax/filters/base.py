"""Safety filters: wrappers around a base env and a frozen reference policy.

A filter's action is not the applied control; `filter_action` turns it (and
the filtered input u, normally a_ref) into the applied control. The base env
steps with the applied control; the filter ends the episode on a constraint
violation (`info["unsafe"]`) and computes its own reward from weights in
`params` (traced arrays, so reward weights can be swept with `jax.vmap`).

Each filter defines its whole reward in its own module: `reward_terms` returns
every weighted term by name (summed into the reward, each logged as
metrics["filter/rew_<term>"]) and the class's `weights` declares each weight
with its default. The terms every filter shares are kernels here
(`survival_terms`: the alive bonus, the min-norm price of the applied
correction ||a_applied - u||^2, the smoothness price ||a_t - a_{t-1}||^2 and the
termination penalty; `env_terms`: the base env's own kernels
info["safety_terms"][k], weighted by params["term/<k>"], e.g. the G1's base
velocity stabilisation). Adding a term is one entry in the filter's
`reward_terms` and `weights`, plus its kernel. `min_norm_schedule` is the lambda
curriculum's min-norm weight over training (a task's choice: g1-residual's
--lambda-curriculum sets the filter's min_norm_weight to it at every update).

State: the filter keeps the base env's whole `State` in `data` and its own
keys in `info` (ref_index, a_ref, u, last_applied, filter_key), plus the
base env's `unsafe` and `time_out` flags for the wrappers and the trainer, and
`pull_weight`: the weight, at this state, of the trainer's pull loss, which
pulls the actor's mean action toward 0, no correction (`ppo.losses.ppo_loss`).
It is params["calm_pull_weight"] on calm states (the base env's
info["disturbed"] is 0) and 0 elsewhere, and 0 for a filter that does not know
the weight. No base env carries anything for the filter.

Observations (the actor sees the deployable state and the input u):
  actor  = [base obs["safety_actor"],  u]   (the critic's with actor_obs="critic", the
                                           state with its last step with "history")
  critic = [base obs["safety_critic"], u]

params["reference_mask"] [K] (optional): the reference checkpoints an episode
may draw (`ReferencePolicy.sample_index`); absent: all of them.
"""

from __future__ import annotations

import abc
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ressafe_jax.config import ConfigError
from ressafe_jax.envs.base import Env, State, Wrapper
from ressafe_jax.filters.reference import ReferencePolicy

DEFAULT_WEIGHTS = {
    "alive_bonus": 1.0,
    "min_norm_weight": 0.0,
    "smoothness_weight": 0.0,
    "termination_penalty": 0.0,
}
ARRAY_PARAMS = ("reference_mask",)


class RewardInputs(NamedTuple):
    """What a step's reward terms may read: the filter's action, the filtered input
    u, the reference's action, the applied control (after the clip), the previous
    applied control, the failure flag (1.0: a violation or a base-env failure, not
    the base env's own time limit), the base env's unweighted kernels and its
    privileged disturbance flag (info["disturbed"]: 1.0 while a payload or a recent
    push acts; 1.0 throughout for a base env that does not report it)."""
    action: jax.Array
    u: jax.Array
    a_ref: jax.Array
    applied: jax.Array
    last_applied: jax.Array
    failed: jax.Array
    env_terms: dict
    disturbed: jax.Array = 1.0


def disturbed_flag(base_info: dict) -> jax.Array:
    """The base env's privileged disturbance flag (info["disturbed"]), 1.0 where the base
    env does not report one: without a flag every step counts as disturbed."""
    return jnp.asarray(base_info.get("disturbed", 1.0), jnp.float32)


def survival_terms(p: dict, r: RewardInputs) -> dict[str, jax.Array]:
    """The terms every filter shares (weights in DEFAULT_WEIGHTS): survival, the
    min-norm price of the correction that reaches the robot (after the clip, so a
    saturating correction costs what it really changes) and smoothness."""
    return {"alive": p["alive_bonus"] * jnp.ones(()),
            "min_norm": -p["min_norm_weight"] * jnp.sum(jnp.square(r.applied - r.u)),
            "smoothness": -p["smoothness_weight"]
            * jnp.sum(jnp.square(r.applied - r.last_applied)),
            "termination": -p["termination_penalty"] * r.failed}


def min_norm_schedule(start, final, ramp, env_steps) -> jax.Array:
    """The lambda curriculum's min-norm weight after `env_steps` env steps (traced or
    concrete): lambda(t) = start + (final - start) * clip(t / ramp, 0, 1), linear from
    `start` at t = 0 to `final` at t = ramp, `final` after it; ramp 0: `final` throughout
    (with final = start, the default: a constant lambda)."""
    ramp = jnp.asarray(ramp, jnp.float32)
    progress = jnp.clip(jnp.asarray(env_steps, jnp.float32) / jnp.where(ramp > 0, ramp, 1.0),
                        0.0, 1.0)
    progress = jnp.where(ramp > 0, progress, 1.0)
    return start + (final - start) * progress


def env_terms(p: dict, kernels: dict) -> dict[str, jax.Array]:
    """The base env's kernels that params weight (`term/<name>`); others are left out."""
    return {name: p[f"term/{name}"] * value for name, value in kernels.items()
            if f"term/{name}" in p}


# --actor-obs: the base env observation the filter's actor sees (before a_ref)
ACTOR_HEADS = {"safety": "safety_actor", "critic": "safety_critic",
               "history": "safety_history"}
ACTOR_OBS = tuple(ACTOR_HEADS)


def _concrete(value):
    """A Python float of a concrete scalar, or None when traced (checked before tracing)."""
    try:
        return float(value)
    except (TypeError, jax.errors.ConcretizationTypeError):
        return None


def validate_weights(params: dict, known: dict = DEFAULT_WEIGHTS) -> None:
    """Rejects unknown, non-finite or negative weights by name (concrete values only)."""
    for name, value in params.items():
        if name in ARRAY_PARAMS:
            continue
        if name not in known and not name.startswith("term/"):
            raise ConfigError(f"filter.{name}: unknown safety-filter weight "
                              f"(known: {', '.join(known)}, term/<name>)")
        x = _concrete(value)
        if x is None:
            continue
        if not math.isfinite(x):
            raise ConfigError(f"filter.{name}: must be a finite number, got {x}")
        if name != "alive_bonus" and not name.startswith("term/") and x < 0:
            raise ConfigError(f"filter.{name}: must be >= 0, got {x}")


class SafetyFilter(Wrapper, abc.ABC):
    """Common machinery of the residual and hyperplane filters."""

    weights: dict = DEFAULT_WEIGHTS  # the reward weights this filter knows

    def __init__(self, env: Env, reference: ReferencePolicy, params: dict | None = None,
                 actor_obs: str = "safety"):
        super().__init__(env)
        if actor_obs not in ACTOR_OBS:
            raise ConfigError(f"actor_obs: must be one of {ACTOR_OBS}, got {actor_obs!r}")
        self.reference = reference
        self.actor_obs = actor_obs
        params = {**self.weights, **(params or {})}
        validate_weights(params, self.weights)
        mask = params.get("reference_mask")
        if mask is not None and jnp.shape(mask) != (reference.num_checkpoints,):
            raise ConfigError(f"filter.reference_mask: needs one entry per reference "
                              f"checkpoint ({reference.num_checkpoints}), got shape "
                              f"{tuple(jnp.shape(mask))}")
        self.params = params
        self.base_low, self.base_high = (jnp.asarray(b, jnp.float32) for b in env.action_bounds)

    # --- to implement ---
    @abc.abstractmethod
    def filter_action(self, action: jax.Array, u: jax.Array, a_ref: jax.Array) -> jax.Array:
        """Applied control (before the clip to the base env's bounds) for filter
        action and input u; a_ref is the reference's action at this state (u itself
        unless the filter trains on other inputs)."""

    def input_action(self, key: jax.Array, a_ref: jax.Array) -> jax.Array:
        """The control to be filtered; a_ref unless a filter says otherwise."""
        return a_ref

    def actor_input(self, base_obs: dict, u: jax.Array) -> jax.Array:
        """The actor's observation; the deployable state and u unless a filter says
        otherwise (the hyperplane sees the state only)."""
        return jnp.concatenate([self.actor_state(base_obs), u])

    def actor_state(self, base_obs: dict) -> jax.Array:
        """The base env's observation that `actor_obs` names (ACTOR_HEADS)."""
        key = ACTOR_HEADS[self.actor_obs]
        if key not in base_obs:
            raise ConfigError(f"actor_obs: {self.actor_obs!r} reads the base env's "
                              f"obs[{key!r}], which {type(self.env.unwrapped).__name__} "
                              f"does not give")
        return base_obs[key]

    @abc.abstractmethod
    def reward_terms(self, r: RewardInputs) -> dict[str, jax.Array]:
        """Every weighted term of this filter's reward, by name (their sum is the reward)."""

    # --- env interface ---
    def _obs(self, base_obs: dict, u: jax.Array) -> dict:
        return {"actor": self.actor_input(base_obs, u),
                "critic": jnp.concatenate([base_obs["safety_critic"], u])}

    def _next_input(self, ref_index: jax.Array, base_obs: dict, key: jax.Array):
        a_ref = self.reference(ref_index, base_obs)
        return a_ref, self.input_action(key, a_ref)

    def applied_action(self, action: jax.Array, u: jax.Array, a_ref: jax.Array) -> jax.Array:
        return jnp.clip(self.filter_action(action, u, a_ref), self.base_low, self.base_high)

    def pull_weight(self, disturbed: jax.Array) -> jax.Array:
        """The pull loss's weight at a base state with this disturbance flag (module
        docstring): the calm pull weight where no disturbance acts, else 0."""
        return jnp.asarray(self.params.get("calm_pull_weight", 0.0), jnp.float32) * (
            1.0 - disturbed)

    def reset(self, key: jax.Array) -> State:
        return self.reset_to(key)

    def reset_to(self, key: jax.Array, ref_index: jax.Array | None = None,
                 **base_kwargs) -> State:
        """`reset` with the reference checkpoint given (evaluation; None draws one as
        `reset` does) and `base_kwargs` passed to the base env's `reset_to` (e.g. the
        G1's motion and start frame). The same key gives the same base episode
        whatever the filter, so filters and references compare on paired episodes."""
        key_env, key_ref, key_u, key_filter = jax.random.split(key, 4)
        inner = self.env.reset_to(key_env, **base_kwargs) if base_kwargs \
            else self.env.reset(key_env)
        if ref_index is None:
            ref_index = self.reference.sample_index(key_ref, self.params.get("reference_mask"))
        ref_index = jnp.asarray(ref_index, jnp.int32)
        a_ref, u = self._next_input(ref_index, inner.obs, key_u)
        zero = jnp.zeros(())
        info = {"ref_index": ref_index, "a_ref": a_ref, "u": u,
                "last_applied": jnp.zeros_like(a_ref), "filter_key": key_filter,
                "unsafe": inner.info["unsafe"], "time_out": inner.info.get("time_out", zero),
                "pull_weight": self.pull_weight(disturbed_flag(inner.info))}
        blank = jnp.zeros(self.action_size)
        names = self.reward_terms(RewardInputs(blank, u, a_ref, u, u, zero,
                                               inner.info.get("safety_terms", {})))
        metrics = {**inner.metrics, "filter/delta_sq": zero, "filter/delta_norm": zero,
                   "filter/intervened": zero, "filter/unsafe": zero, "filter/alive": zero,
                   "filter/disturbed": zero,
                   **{f"filter/rew_{k}": zero for k in names}}
        return State(data=inner, obs=self._obs(inner.obs, u), reward=zero, done=zero,
                     metrics=metrics, info=info)

    def step(self, state: State, action: jax.Array) -> State:
        info = state.info
        u, a_ref_now = info["u"], info["a_ref"]
        applied = self.applied_action(action, u, a_ref_now)
        nxt = self.env.step(state.data, applied)
        unsafe = nxt.info["unsafe"]
        # The base env may end the episode at its own time limit (info["time_out"]):
        # the episode is over, but that is no failure and earns no penalty.
        time_out = nxt.info.get("time_out", jnp.zeros(()))
        failed = jnp.maximum(nxt.done * (1.0 - time_out), unsafe.astype(jnp.float32))
        terminated = jnp.maximum(nxt.done, failed)

        key_u, key_filter = jax.random.split(info["filter_key"])
        a_ref, u_next = self._next_input(info["ref_index"], nxt.obs, key_u)

        delta_sq = jnp.sum(jnp.square(applied - u))
        disturbed = disturbed_flag(nxt.info)
        terms = self.reward_terms(RewardInputs(action, u, a_ref_now, applied,
                                               info["last_applied"], failed,
                                               nxt.info.get("safety_terms", {}), disturbed))
        reward = sum(terms.values())

        metrics = {**nxt.metrics, "filter/delta_sq": delta_sq,
                   "filter/delta_norm": jnp.sqrt(delta_sq),
                   "filter/intervened": (delta_sq > 1e-6).astype(jnp.float32),
                   "filter/unsafe": unsafe.astype(jnp.float32), "filter/alive": 1.0 - failed,
                   "filter/disturbed": disturbed,
                   **{f"filter/rew_{k}": v for k, v in terms.items()}}
        new_info = {"ref_index": info["ref_index"], "a_ref": a_ref, "u": u_next,
                    "last_applied": applied, "filter_key": key_filter, "unsafe": unsafe,
                    "time_out": time_out, "pull_weight": self.pull_weight(disturbed)}
        return State(data=nxt, obs=self._obs(nxt.obs, u_next), reward=reward, done=terminated,
                     metrics=metrics, info=new_info)
