"""The discriminating-hyperplane (DH) safety filter baseline (L4DC 2024).

The filter's action is a hyperplane (a(x), b(x)), a in R^m and b in R (each
bounded to [-1, 1]). The applied control is the min-norm projection of the
input u onto {u in U : a^T u >= b}:

    Delta = max{0, b - a^T u} * a / ||a||^2,   applied = clip(u + Delta, U).

Its reward is survival (alive bonus and termination penalty). With
`input_mode="random"` the filtered input during training is a uniform random
action from U instead of a_ref, as in the RL-DH paper, so that the learned safe
set does not depend on one reference policy.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ressafe_jax.config import ConfigError
from ressafe_jax.envs.base import Env
from ressafe_jax.filters.base import SafetyFilter
from ressafe_jax.filters.reference import ReferencePolicy

INPUT_MODES = ("reference", "random")


def project_to_halfspace(u: jax.Array, a: jax.Array, b: jax.Array, low, high,
                         eps: float = 1e-6) -> jax.Array:
    """Min-norm projection of u onto {a^T u >= b}, then clipped to [low, high].

    u, a: [m]; b: scalar. An already-safe u is returned unchanged (up to the clip).
    """
    gap = b - jnp.dot(a, u)
    delta = jnp.maximum(0.0, gap) * a / (jnp.dot(a, a) + eps)
    return jnp.clip(u + delta, low, high)


class HyperplaneSafetyFilter(SafetyFilter):
    """DH filter: the policy outputs [a (m dims), b (1 dim)] in [-1, 1]."""

    def __init__(self, env: Env, reference: ReferencePolicy, params: dict | None = None,
                 input_mode: str = "reference"):
        if input_mode not in INPUT_MODES:
            raise ConfigError(f"input_mode: must be one of {INPUT_MODES}, got {input_mode!r}")
        super().__init__(env, reference, params)
        self.input_mode = input_mode

    @property
    def action_size(self) -> int:
        return self.env.action_size + 1

    def split(self, action: jax.Array) -> tuple[jax.Array, jax.Array]:
        return action[:-1], action[-1]

    def filter_action(self, action: jax.Array, u: jax.Array) -> jax.Array:
        a, b = self.split(jnp.clip(action, -1.0, 1.0))
        return project_to_halfspace(u, a, b, self.base_low, self.base_high)

    def input_action(self, key: jax.Array, a_ref: jax.Array) -> jax.Array:
        if self.input_mode == "random":
            return jax.random.uniform(key, a_ref.shape, minval=self.base_low,
                                      maxval=self.base_high)
        return a_ref

    def with_input_mode(self, input_mode: str) -> "HyperplaneSafetyFilter":
        """The same filter with another input mode (e.g. 'reference' for evaluation)."""
        return HyperplaneSafetyFilter(self.env, self.reference, self.params, input_mode)
