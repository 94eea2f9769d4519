"""ResSafe's residual safety filter (paper Section 4.1, Eq. 10).

The filter's action is the correction Delta; the applied control is
clip(a_ref + Delta) to the base env's action box, and the min-norm term
penalises ||a_applied - a_ref||^2, the correction that reaches the robot
(Table 4), so a Delta that pushes past the box is not charged for the part
the clip removes.

Its reward (`reward_terms`; the paper's Table 4 for the G1, weights in the task):

  reward = alive_bonus
           - min_norm_weight     * ||a_applied - a_ref||^2          (lambda)
           - smoothness_weight   * ||a_t - a_{t-1}||^2              (applied actions)
           - termination_penalty * failed
           - min_norm_l1_weight  * ||a_applied - a_ref||_1
           - calm * cap * (1 - exp(-min_norm_calm_weight * ||a_applied - a_ref||^2 / cap))
             (cap = calm_price_cap, or the alive bonus where it is 0)
           + (1 - calm * (1 - calm_terms_scale))
             * sum_k params["term/<k>"] * the base env's kernel k   (the G1's base
             velocity stabilisation: envs.g1.rewards.safety_terms)

calm = 1 - info["disturbed"], the base env's privileged flag (the G1: 1.0 while the
episode carries a payload or a push landed within push.disturbed_window seconds; a
base env without it is disturbed throughout, so calm = 0). The calm price
(min_norm_calm_weight > 0) charges a correction more where no disturbance acts (about
min_norm_calm_weight * ||Delta||^2 for a small one, never more than the alive bonus
unless calm_price_cap says otherwise: `calm_price`), and
calm_terms_scale < 1 pays the stabilisation kernels less there: a filter trained so
learns to stay out of the way of a reference that is safe on its own, and to correct
where a disturbance acts. The actor never observes the flag; it has to tell the two
apart from its own observations. Defaults (0, 0, 1): the paper's reward.

lambda is a constant of the run, or, with g1-residual's --lambda-curriculum, lambda(t):
the task sets min_norm_weight anew at every PPO update (tasks/g1_filter.py), so this
filter prices each step at the lambda of its update.

calm_pull_weight (default 0) acts on the policy, not on the reward: on calm steps the
trainer adds calm_pull_weight * ||mean action||^2 to the PPO loss (`pull_weight` in
filters/base.py), a pull of the residual's mean Delta toward 0 where no disturbance acts.
Unlike the calm price, it charges neither the exploration noise nor survival: a price on
the sampled Delta of a G1 residual is mostly the noise's (training's E||Delta||^2 is 2.8
where the deterministic policy's ||Delta|| is 0.9, experiments/ressafe/residual-gpu-53M),
and a price that outgrows the alive bonus teaches the residual to fall.

min_norm_l1_weight (default 0) adds -w ||a_applied - a_ref||_1: unlike the squared
norm, whose pull vanishes at Delta = 0, it charges the first bit of a correction as
much as the last, so it favours corrections that are exactly zero where none is needed.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ressafe_jax.envs.base import Env
from ressafe_jax.filters.base import (
    DEFAULT_WEIGHTS,
    RewardInputs,
    SafetyFilter,
    env_terms,
    survival_terms,
)
from ressafe_jax.filters.reference import ReferencePolicy


class ResidualSafetyFilter(SafetyFilter):
    """Residual RL filter: applied = clip(a_ref + Delta).

    max_delta: bound on |Delta| per dim; by default the width of the base
    action box, so that any applied control is reachable from any a_ref.
    """

    weights = {**DEFAULT_WEIGHTS, "min_norm_l1_weight": 0.0, "min_norm_calm_weight": 0.0,
               "calm_price_cap": 0.0, "calm_terms_scale": 1.0, "calm_pull_weight": 0.0}

    def __init__(self, env: Env, reference: ReferencePolicy, params: dict | None = None,
                 max_delta: float | None = None, actor_obs: str = "safety"):
        super().__init__(env, reference, params, actor_obs)
        width = self.base_high - self.base_low
        self.max_delta = width if max_delta is None else jnp.full_like(width, max_delta)

    @property
    def action_size(self) -> int:
        return self.env.action_size

    @property
    def action_bounds(self):
        return -self.max_delta, self.max_delta

    def filter_action(self, action: jax.Array, u: jax.Array, a_ref: jax.Array) -> jax.Array:
        return u + jnp.clip(action, -self.max_delta, self.max_delta)

    def reward_terms(self, r: RewardInputs) -> dict[str, jax.Array]:
        p = self.params
        correction = r.applied - r.u
        calm = 1.0 - r.disturbed
        env_scale = 1.0 - calm * (1.0 - p["calm_terms_scale"])
        return {**survival_terms(p, r),
                "min_norm_l1": -p["min_norm_l1_weight"] * jnp.sum(jnp.abs(correction)),
                "min_norm_calm": -calm * calm_price(
                    p["min_norm_calm_weight"], p["calm_price_cap"], p["alive_bonus"],
                    jnp.sum(jnp.square(correction))),
                **{k: env_scale * v for k, v in env_terms(p, r.env_terms).items()}}


def calm_price(weight, cap, alive_bonus, delta_sq) -> jax.Array:
    """The calm price of a correction: weight * ||Delta||^2 for a small one, saturating
    at `cap`, cap * (1 - exp(-weight * ||Delta||^2 / cap)); cap <= 0 (the default): the
    alive bonus, so that the calm price never takes more than survival earns (what
    is left to pay is the paper's own small lambda and smoothness terms). A
    plain quadratic (a cap of 1e9 is one to float precision) at weight 3 costs more
    than the alive bonus of 1.6 for ||Delta|| > 0.73: a residual that has not yet learnt
    to keep still then gains by ending its calm episodes, and learns to fall (measured:
    experiments/ressafe/calm-price-gpu-53M). With no cap and an alive bonus <= 0 the
    price is void (capped at 1e-6): set calm_price_cap where survival pays nothing."""
    cap = jnp.where(cap > 0, cap, alive_bonus)
    cap = jnp.maximum(cap, 1e-6)
    return -cap * jnp.expm1(-weight * delta_sq / cap)
