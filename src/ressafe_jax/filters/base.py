"""Safety filters: wrappers around a base env and a frozen reference policy.

A filter's action is not the applied control; `filter_action` turns it (and
the input u, normally a_ref) into the applied control. The base env steps with
the applied control; the filter ends the episode on a constraint violation
(`info["unsafe"]`) and computes its own reward from weights in `params`
(traced arrays, so reward weights can be swept with `jax.vmap`):

  reward = alive_bonus
           - min_norm_weight     * ||Delta||^2                   (lambda)
           - smoothness_weight   * ||a_t - a_{t-1}||^2            (applied)
           - termination_penalty * failed   (a violation or base-env failure,
                                              not the base env's own time limit)
           + sum_k params["term/<k>"] * info["safety_terms"][k]  (env-specific)

Observations (the actor sees the deployable state and the input u):
  actor  = [base obs["safety_actor"],  u]
  critic = [base obs["safety_critic"], u]
Base envs never read `state.obs` in `step`, so replacing it is safe.
"""

from __future__ import annotations

import abc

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


def validate_weights(params: dict) -> None:
    """Rejects unknown or negative weights by name (concrete values only)."""
    for name, value in params.items():
        if name not in DEFAULT_WEIGHTS and not name.startswith("term/"):
            raise ConfigError(f"{name}: unknown safety-filter weight "
                              f"(known: {', '.join(DEFAULT_WEIGHTS)}, term/<name>)")
        if name != "alive_bonus" and not name.startswith("term/"):
            try:
                negative = float(value) < 0
            except (TypeError, jax.errors.ConcretizationTypeError):
                continue  # traced inside jit/vmap: checked before tracing
            if negative:
                raise ConfigError(f"{name}: must be >= 0, got {float(value)}")


class SafetyFilter(Wrapper, abc.ABC):
    """Common machinery of the residual and hyperplane filters."""

    def __init__(self, env: Env, reference: ReferencePolicy, params: dict | None = None):
        super().__init__(env)
        self.reference = reference
        params = {**DEFAULT_WEIGHTS, **(params or {})}
        validate_weights(params)
        self.params = params
        self.base_low, self.base_high = (jnp.asarray(b, jnp.float32) for b in env.action_bounds)

    # --- to implement ---
    @abc.abstractmethod
    def filter_action(self, action: jax.Array, u: jax.Array) -> jax.Array:
        """Applied control (in the base env's bounds) for filter action and input u."""

    def input_action(self, key: jax.Array, a_ref: jax.Array) -> jax.Array:
        """The control to be filtered; a_ref unless a filter says otherwise."""
        return a_ref

    # --- env interface ---
    def _obs(self, base_obs: dict, u: jax.Array) -> dict:
        return {"actor": jnp.concatenate([base_obs["safety_actor"], u]),
                "critic": jnp.concatenate([base_obs["safety_critic"], u])}

    def _next_input(self, state_info: dict, base_obs: dict, key: jax.Array):
        a_ref = self.reference(state_info["ref_index"], base_obs)
        return a_ref, self.input_action(key, a_ref)

    def reset(self, key: jax.Array) -> State:
        key_env, key_ref, key_u, key_filter = jax.random.split(key, 4)
        state = self.env.reset(key_env)
        info = {**state.info, "ref_index": self.reference.sample_index(key_ref),
                "filter_key": key_filter}
        a_ref, u = self._next_input(info, state.obs, key_u)
        zeros = jnp.zeros_like(a_ref)
        info.update(a_ref=a_ref, u=u, last_applied=zeros)
        zero = jnp.zeros(())
        metrics = {**state.metrics, "filter/delta_sq": zero, "filter/intervened": zero,
                   "filter/unsafe": zero, "filter/alive": zero}
        return state.replace(obs=self._obs(state.obs, u), reward=zero, done=zero,
                             metrics=metrics, info=info)

    def step(self, state: State, action: jax.Array) -> State:
        info = state.info
        u = info["u"]
        applied = jnp.clip(self.filter_action(action, u), self.base_low, self.base_high)
        delta = applied - u
        nxt = self.env.step(state, applied)
        unsafe = nxt.info["unsafe"]
        # The base env may end the episode at its own time limit (info["time_out"]):
        # the episode is over, but that is no failure and earns no penalty.
        time_out = nxt.info.get("time_out", jnp.zeros(()))
        failed = jnp.maximum(nxt.done * (1.0 - time_out), unsafe.astype(jnp.float32))
        terminated = jnp.maximum(nxt.done, failed)

        key_u, key_filter = jax.random.split(info["filter_key"])
        a_ref, u_next = self._next_input(nxt.info, nxt.obs, key_u)

        p = self.params
        delta_sq = jnp.sum(jnp.square(self.penalised_delta(action, delta)))
        smooth_sq = jnp.sum(jnp.square(applied - info["last_applied"]))
        reward = (p["alive_bonus"] - p["min_norm_weight"] * delta_sq
                  - p["smoothness_weight"] * smooth_sq - p["termination_penalty"] * failed)
        terms = nxt.info.get("safety_terms", {})
        for name, value in terms.items():
            if f"term/{name}" in p:
                reward = reward + p[f"term/{name}"] * value

        metrics = {**nxt.metrics, "filter/delta_sq": delta_sq,
                   "filter/intervened": (delta_sq > 1e-6).astype(jnp.float32),
                   "filter/unsafe": unsafe.astype(jnp.float32), "filter/alive": 1.0 - failed}
        new_info = {**nxt.info, "a_ref": a_ref, "u": u_next, "last_applied": applied,
                    "filter_key": key_filter}
        return nxt.replace(obs=self._obs(nxt.obs, u_next), reward=reward, done=terminated,
                           metrics=metrics, info=new_info)

    def penalised_delta(self, action: jax.Array, delta: jax.Array) -> jax.Array:
        """The correction that the min-norm term penalises (default: applied - u)."""
        return delta
