"""The discriminating-hyperplane (DH) safety filter baseline (L4DC 2024, RL-DH).

The filter's action is a hyperplane (a(x), b(x)), a in R^m and b in R, each
bounded to [-1, 1], a function of the state x only: the actor observes the
deployable state, not the input it filters (else it could learn to block
whatever the reference asks). The applied control is the min-norm projection
of the input u onto the safe set within the action box U = [low, high]:

    applied = argmin_v ||v - u||^2   s.t.   a^T v >= b,  low <= v <= high,

solved exactly (`project_to_safe_set`): v(mu) = clip(u + mu a, U) is the
solution for the multiplier mu >= 0 at which a^T v(mu) = b; a^T v(mu) is
piecewise linear and nondecreasing in mu with breakpoints where coordinates
enter or leave the box, so mu is found on the sorted breakpoints and
interpolated linearly (exact, no iterations). When no v in U satisfies
a^T v >= b, the point of U with the largest a^T v closest to u is returned
(mu -> infinity).

Plane parametrisation (`plane`): the policy's b in [-1, 1] is read as

  "raw"   (RL-DH, the default): b itself. The set {a^T v >= b} is invariant to
          scaling (a, b), so its threshold b / |a| is a ratio of two noisy policy
          outputs: near the initial (a, b) ~ (0, 0) it is Cauchy-distributed, and
          whatever the exploration std, about half of the sampled planes cut U
          near its middle (the untrained DH blocks half of U at every step).
  "box"   (the G1's default): the threshold's level along a within the box,
          b_eff = m(a) + max(b, 0) (M(a) - m(a)) with m(a), M(a) the least and
          largest a^T v over U: b <= 0 allows all of U, b = 1 only the
          box's corner furthest along a. Scale-free in |a|, never empty (the
          bound bonus is then constant), and exploration noise around a policy
          that allows everything excludes only slivers of U.
  "anchored" (for wide boxes such as the G1's): the boundary is
          placed relative to the reference's action a_ref = pi_ref(x) (a function
          of the state, so the plane still is): b_eff = a^T a_ref + b radius |a|.
          b <= 0 allows a_ref (the boundary up to `radius` behind it), b > 0 moves it by
          b * radius along a / |a| (inside the box). With "box", a_ref sits at
          the middle of a wide U along every a, so any plane that moves it
          excludes half of U, and the coverage price of that exceeds what
          survival pays (scripts/probe_dh_plane_cost.py: 3.6 per step on the G1
          against an alive bonus of 1.6); anchored, moving a_ref costs the
          exclusion of half of a cube of half-width `radius` around it. And the
          exploration noise on b is a correction of a_ref of its own size wherever
          a_ref is, where with "box" it moves an absolute threshold that touches
          a_ref only where a_ref is near the end of U (on the cart-pole the box DH
          needed millions of steps to sample the braking near the constraint:
          experiments/cartpole/README.md).
  "graded" (the cart-pole's): "anchored", but a cut moves a_ref by b radius
          min(|a|, 1) (b > 0; b <= 0 as anchored). The anchored plane's cut is
          scale-free in a, so near a = 0, where the untrained policy starts, the
          exploration noise on a flips the side it cuts from one step to the next
          at full depth: a_ref is pushed forward as often as it is braked, and the
          braking a survival return could reward is rarely sampled twice in a row.
          Graded, a plane of undecided direction cuts little, and the cut grows
          with the policy's commitment to its side (continuous in a through 0, as
          a residual's correction is).

Training inputs (`input_mode`): the hyperplane is learned from the survival
return of the inputs it filters, so what those inputs are decides which set
it learns.

  "random"  (RL-DH, the default): every step's input is uniform on U. The
            return then measures the survival of a random walk inside the
            set, not the existence of a safe continuation (Eq. 3's maximal
            safe action set is "all u after which *some* control keeps x
            safe"). Where the system is unstable without control (the
            cart-pole's pole: uniform +-30 N drops it in well under a second)
            the only surviving hyperplane is one that pins u to a stabilising
            value at every state: the "set" becomes a controller, and the
            projection of a_ref at evaluation is that controller's action,
            whatever a_ref asks (the cart parks where the controller holds it).
  "mixed"   (a principled variant; the G1's default): each
            step's input is uniform on U with probability
            params["random_input_prob"], else a_ref. The random inputs still
            probe the whole of U at every state
            the filter visits, but they are isolated steps followed by the
            (filtered) reference, which keeps the pole up: a u is then kept in
            the set exactly when one step of it, followed by the filtered
            reference, stays safe, i.e. the safe action set relative to that
            backup, which is all of U away from the constraint and shrinks
            only near it. The min-norm term below prices each excluded input,
            so the hyperplane is pushed to the largest safe half-space (on the
            a_ref steps it is the paper's min-norm objective, Eq. 5).
  "local"   ("mixed" near the reference, for the "anchored" plane; the
            cart-pole's): the
            uniform inputs lie in the cube of half-width `radius` around a_ref
            (clipped to U), so they probe the set where the plane can move.
  "reference": every input is a_ref: evaluation, as in the paper (the DH
            filter is the min-norm projection of a_ref onto its set).

Reward (`reward_terms`): survival (alive bonus, termination penalty, smoothness) plus

  bound_bonus   * 1[the safe set meets the box] (RL-DH's bonus: the only
                  pressure against a hyperplane that excludes every input)
  - min_norm_weight * ||applied - u||^2 (the mean correction of a uniform
                  input is smallest for the largest safe half-space, so the
                  hyperplane is pushed to allow all it safely can)
  - coverage_weight * mean_k ||Pi(v_k) - v_k||^2 over `coverage_samples` fixed
                  virtual inputs v_k spread uniformly over U (never applied):
                  the same min-norm price of the excluded inputs, but without
                  putting random inputs into the system, so a plane that pins u
                  (a set shrunk to a point: a controller) costs what it
                  excludes whatever input the step filters; with the "anchored"
                  plane the virtual inputs lie in the cube of half-width
                  `radius` around a_ref instead

params["random_input_prob"] (traced, in [0, 1]) is read in "mixed" and "local" modes.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ressafe_jax.config import ConfigError
from ressafe_jax.envs.base import Env
from ressafe_jax.filters.base import (
    DEFAULT_WEIGHTS,
    RewardInputs,
    SafetyFilter,
    _concrete,
    env_terms,
    survival_terms,
)
from ressafe_jax.filters.reference import ReferencePolicy

INPUT_MODES = ("reference", "random", "mixed", "local")
PLANES = ("raw", "box", "anchored", "graded")
ANCHORED = ("anchored", "graded")  # the planes placed relative to a_ref
FEASIBLE_TOL = 1e-5


def project_to_halfspace(u: jax.Array, a: jax.Array, b: jax.Array, eps: float = 1e-6
                         ) -> jax.Array:
    """Min-norm projection of u onto {v : a^T v >= b}, no box: u + max{0, b - a^T u} a / |a|^2."""
    gap = b - jnp.dot(a, u)
    return u + jnp.maximum(0.0, gap) * a / (jnp.dot(a, a) + eps)


def project_to_safe_set(u: jax.Array, a: jax.Array, b: jax.Array, low: jax.Array,
                        high: jax.Array) -> jax.Array:
    """Exact min-norm projection of u onto {v in [low, high] : a^T v >= b} (module
    docstring). u, a, low, high: [m]; b: scalar. A u already in the set is returned
    unchanged (a u outside the box: its clip, if that is in the set)."""
    if u.shape[-1] == 1:
        return _project_to_interval(u, a, b, low, high)
    # v(mu) = clip(u + mu a): coordinate i is linear in mu between the two mu where
    # u_i + mu a_i crosses low_i and high_i, constant outside (inf where a_i = 0).
    safe_a = jnp.where(a == 0, 1.0, a)
    cross = jnp.concatenate([(low - u) / safe_a, (high - u) / safe_a])
    cross = jnp.where(jnp.concatenate([a, a]) == 0, jnp.inf, cross)
    cross = jnp.where(cross > 0, cross, jnp.inf)  # only mu >= 0 matters
    mus = jnp.sort(jnp.concatenate([jnp.zeros(1), cross]))  # [2m + 1], mus[0] = 0
    finite = jnp.isfinite(mus)
    mus_f = jnp.where(finite, mus, 0.0)
    g = jax.vmap(lambda mu: jnp.dot(a, jnp.clip(u + mu * a, low, high)))(mus_f)
    g = jnp.where(finite, g, -jnp.inf)  # nondecreasing over the finite ones
    # First breakpoint k with g_k >= b; the solution lies on segment [k-1, k].
    reached = g >= b
    k = jnp.argmax(reached)
    k_prev = jnp.maximum(k - 1, 0)
    slope = (g[k] - g[k_prev]) / jnp.maximum(mus_f[k] - mus_f[k_prev], 1e-12)
    mu_star = mus_f[k_prev] + (b - g[k_prev]) / jnp.maximum(slope, 1e-12)
    mu_star = jnp.where(k == 0, 0.0, jnp.clip(mu_star, mus_f[k_prev], mus_f[k]))
    # Infeasible: every coordinate that a moves is at its bound (the largest a^T v).
    last = jnp.max(jnp.where(finite, mus_f, 0.0))
    mu_star = jnp.where(jnp.any(reached), mu_star, last)
    return jnp.clip(u + mu_star * a, low, high)


def _project_to_interval(u: jax.Array, a: jax.Array, b: jax.Array, low: jax.Array,
                         high: jax.Array) -> jax.Array:
    """`project_to_safe_set` for one input (m = 1), in closed form: the set is the
    interval [b / a, high] (a > 0) or [low, b / a] (a < 0) of the box, so the answer is
    clip(max(u, b / a)) or clip(min(u, b / a)); an empty set gives the box's end
    furthest along a, and a = 0 gives clip(u), as the breakpoint search does. No sort:
    the cart-pole's DH calls this for every env and coverage input at every step."""
    safe_a = jnp.where(a == 0, 1.0, a)
    level = b / safe_a
    v = jnp.where(a > 0, jnp.maximum(u, level), jnp.minimum(u, level))
    return jnp.clip(jnp.where(a == 0, u, v), low, high)


class HyperplaneSafetyFilter(SafetyFilter):
    """DH filter: the policy outputs [a (m dims), b (1 dim)] in [-1, 1]."""

    # random_input_prob: the share of uniform inputs in "mixed" mode (no reward weight).
    weights = {**DEFAULT_WEIGHTS, "bound_bonus": 0.0, "coverage_weight": 0.0,
               "random_input_prob": 1.0}

    def __init__(self, env: Env, reference: ReferencePolicy, params: dict | None = None,
                 input_mode: str = "random", actor_obs: str = "safety", plane: str = "raw",
                 coverage_samples: int = 16, radius: float = 1.0):
        if input_mode not in INPUT_MODES:
            raise ConfigError(f"input_mode: must be one of {INPUT_MODES}, got {input_mode!r}")
        if plane not in PLANES:
            raise ConfigError(f"plane: must be one of {PLANES}, got {plane!r}")
        if not (np.isfinite(radius) and radius > 0):
            raise ConfigError(f"radius: the anchored plane's and local inputs' scale must be "
                              f"a positive number of action units, got {radius}")
        self.plane, self.radius = plane, float(radius)
        super().__init__(env, reference, params, actor_obs)
        prob = _concrete(self.params["random_input_prob"])
        if prob is not None and prob > 1.0:
            raise ConfigError(f"filter.random_input_prob: a probability in [0, 1], got {prob}")
        self.input_mode = input_mode
        if coverage_samples < 1:
            raise ConfigError(f"coverage_samples: must be >= 1, got {coverage_samples}")
        self.coverage_samples = coverage_samples
        # Fixed virtual inputs (stratified along each dimension, shuffled per dimension):
        # constants, computed when the filter is built, not ops of the step that builds it.
        with jax.ensure_compile_time_eval():
            m = self.base_low.shape[0]
            keys = jax.random.split(jax.random.PRNGKey(0), m)
            strata = (jnp.arange(coverage_samples) + 0.5) / coverage_samples
            frac = jnp.stack([jax.random.permutation(k, strata) for k in keys], axis=-1)
            self._frac = frac  # [K, m] in (0, 1)
            self._virtual = self.base_low + frac * (self.base_high - self.base_low)  # [K, m]

    @property
    def action_size(self) -> int:
        return self.env.action_size + 1

    @property
    def action_bounds(self):
        ones = jnp.ones(self.action_size, jnp.float32)
        return -ones, ones

    def split(self, action: jax.Array, a_ref: jax.Array) -> tuple[jax.Array, jax.Array]:
        """The hyperplane (a, b) of the set {a^T v >= b} that a policy action means at
        a state whose reference action is a_ref (`plane`, module docstring)."""
        action = jnp.clip(action, -1.0, 1.0)
        a, b = action[:-1], action[-1]
        if self.plane in ANCHORED:
            norm = jnp.linalg.norm(a)
            if self.plane == "graded":  # the cut's depth b radius min(|a|, 1)
                b = jnp.where(b > 0.0, b * jnp.minimum(norm, 1.0), b)
            b = jnp.dot(a, a_ref) + b * self.radius * norm
        elif self.plane == "box":
            lo, hi = self.box_range(a)
            b = lo + jnp.maximum(b, 0.0) * (hi - lo)
        return a, b

    def box_range(self, a: jax.Array) -> tuple[jax.Array, jax.Array]:
        """(least, largest) a^T v over the action box U: the "box" plane's b = 0 and 1."""
        return (jnp.sum(jnp.minimum(a * self.base_low, a * self.base_high)),
                jnp.sum(jnp.maximum(a * self.base_low, a * self.base_high)))

    def filter_action(self, action: jax.Array, u: jax.Array, a_ref: jax.Array) -> jax.Array:
        a, b = self.split(action, a_ref)
        return project_to_safe_set(u, a, b, self.base_low, self.base_high)

    def actor_input(self, base_obs: dict, u: jax.Array) -> jax.Array:
        # (a(x), b(x)): the hyperplane is a function of the state only.
        return self.actor_state(base_obs)

    def reward_terms(self, r: RewardInputs) -> dict[str, jax.Array]:
        """The module docstring's reward: survival, min-norm and smoothness (shared),
        RL-DH's bound bonus, the coverage price (left out when its weight is a
        concrete 0) and the base env's weighted kernels."""
        p = self.params
        a, b = self.split(r.action, r.a_ref)
        feasible = (jnp.dot(a, r.applied) >= b - FEASIBLE_TOL).astype(jnp.float32)
        terms = {**survival_terms(p, r), "bound_bonus": p["bound_bonus"] * feasible}
        if _concrete(p["coverage_weight"]) != 0.0:  # traced, or nonzero
            center = r.a_ref if self.plane in ANCHORED else None
            terms["coverage"] = -p["coverage_weight"] * self.excluded(a, b, center)
        return {**terms, **env_terms(p, r.env_terms)}

    def excluded(self, a: jax.Array, b: jax.Array, center: jax.Array | None = None
                 ) -> jax.Array:
        """Mean squared min-norm correction of the fixed virtual inputs spread over U
        (center None), or over the cube of half-width `radius` around `center`
        (clipped to U): how much of it the plane {a^T v >= b} excludes (0 when it
        allows all of it)."""
        virtual = self._virtual if center is None else jnp.clip(
            center + self.radius * (2.0 * self._frac - 1.0), self.base_low, self.base_high)
        proj = jax.vmap(lambda v: project_to_safe_set(v, a, b, self.base_low,
                                                      self.base_high))(virtual)
        return jnp.mean(jnp.sum(jnp.square(proj - virtual), axis=-1))

    def input_action(self, key: jax.Array, a_ref: jax.Array) -> jax.Array:
        if self.input_mode == "reference":
            return a_ref
        if self.input_mode == "local":
            uniform = jnp.clip(a_ref + self.radius * jax.random.uniform(
                key, a_ref.shape, minval=-1.0, maxval=1.0), self.base_low, self.base_high)
        else:
            uniform = jax.random.uniform(key, a_ref.shape, minval=self.base_low,
                                         maxval=self.base_high)
        if self.input_mode == "random":
            return uniform
        pick = jax.random.uniform(jax.random.fold_in(key, 1)) < self.params["random_input_prob"]
        return jnp.where(pick, uniform, a_ref)

    def with_input_mode(self, input_mode: str) -> "HyperplaneSafetyFilter":
        """The same filter with another input mode (e.g. 'reference' for evaluation)."""
        return HyperplaneSafetyFilter(self.env, self.reference, self.params, input_mode,
                                      self.actor_obs, self.plane, self.coverage_samples,
                                      self.radius)
