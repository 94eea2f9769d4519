import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ressafe_jax.config import ConfigError
from ressafe_jax.envs.base import innermost
from ressafe_jax.envs.cartpole import CartPole
from ressafe_jax.envs.wrappers import wrap_for_training
from ressafe_jax.filters import (
    HyperplaneSafetyFilter,
    ReferencePolicy,
    ResidualSafetyFilter,
    constant_policy,
    project_to_halfspace,
    project_to_safe_set,
)
from ressafe_jax.filters.base import RewardInputs
from ressafe_jax.ppo.config import PPOConfig
from ressafe_jax.ppo.networks import policy_obs
from ressafe_jax.ppo.runner import Runner
from ressafe_jax.ppo.train import default_hparams, make_ppo

LOW, HIGH = -jnp.ones(2), jnp.ones(2)


def _brute_force(u, a, b, low, high, n=401):
    """The min-norm point of {v in box : a.v >= b} on a dense grid (2-D), or None."""
    xs = np.linspace(low[0], high[0], n)
    ys = np.linspace(low[1], high[1], n)
    grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
    ok = grid @ np.asarray(a) >= float(b) - 1e-9
    if not ok.any():
        return None
    d = np.sum((grid[ok] - np.asarray(u)) ** 2, -1)
    return grid[ok][np.argmin(d)]


def test_projection_leaves_safe_action_unchanged():
    u = jnp.array([0.3, -0.2])
    a, b = jnp.array([1.0, 0.5]), jnp.array(-0.5)  # a.u = 0.2 >= -0.5
    np.testing.assert_allclose(project_to_safe_set(u, a, b, LOW, HIGH), u)
    np.testing.assert_allclose(project_to_halfspace(u, a, b), u)


def test_projection_inside_the_box_is_the_halfspace_projection():
    u = jnp.array([0.1, 0.0])
    a, b = jnp.array([0.6, 0.8]), jnp.array(0.5)  # a.u = 0.06 < 0.5
    out = project_to_safe_set(u, a, b, LOW, HIGH)
    np.testing.assert_allclose(jnp.dot(a, out), b, atol=1e-5)
    np.testing.assert_allclose(out, project_to_halfspace(u, a, b), atol=1e-5)


def test_box_constrained_projection_is_exact():
    """Half-space projection then clip is not the min-norm point when a coordinate
    saturates: with u = 0, a = (1, 0.1), b = 1.05 the answer is (1, 0.5)."""
    u, a, b = jnp.zeros(2), jnp.array([1.0, 0.1]), jnp.array(1.05)
    clipped = jnp.clip(project_to_halfspace(u, a, b), LOW, HIGH)
    assert float(jnp.dot(a, clipped)) < 1.05 - 1e-3  # the old answer is infeasible
    np.testing.assert_allclose(project_to_safe_set(u, a, b, LOW, HIGH), [1.0, 0.5], atol=1e-5)
    # Against a brute-force search over the box, on random problems.
    rng = np.random.default_rng(0)
    for _ in range(40):
        u = rng.uniform(-1.2, 1.2, 2)
        a = rng.uniform(-1, 1, 2)
        b = rng.uniform(-1.5, 1.5)
        out = np.asarray(project_to_safe_set(jnp.asarray(u), jnp.asarray(a), jnp.asarray(b),
                                             LOW, HIGH))
        best = _brute_force(u, a, b, -np.ones(2), np.ones(2))
        if best is None:  # infeasible: the point of the box with the largest a.v
            assert float(out @ a) == pytest.approx(np.abs(a).sum(), abs=1e-5)
            continue
        assert float(out @ a) >= b - 1e-4
        assert np.sum((out - u) ** 2) <= np.sum((best - u) ** 2) + 2e-4


def test_one_input_projection_is_the_breakpoint_search_in_closed_form():
    """m = 1 takes the closed form (the cart-pole's DH): on random problems, u outside
    the box, empty sets and a = 0 it gives what the breakpoint search gives for the
    same problem with a second, unconstrained coordinate (a_2 = 0)."""
    rng = np.random.default_rng(1)
    low1, high1 = -jnp.ones(1), jnp.ones(1)
    cases = [(rng.uniform(-1.3, 1.3), rng.uniform(-1, 1), rng.uniform(-1.5, 1.5))
             for _ in range(300)]
    cases += [(0.2, 0.0, 0.5), (0.2, 0.0, -0.5), (1.4, 0.5, 0.2), (-0.3, 0.4, 0.6),
              (0.3, -0.4, 0.6), (0.9, -1.0, -0.2)]  # a = 0, outside U, infeasible
    for u, a, b in cases:
        one = project_to_safe_set(jnp.array([u]), jnp.array([a]), jnp.array(b), low1, high1)
        two = project_to_safe_set(jnp.array([u, 0.3]), jnp.array([a, 0.0]), jnp.array(b),
                                  LOW, HIGH)
        assert float(one[0]) == pytest.approx(float(two[0]), abs=1e-6), (u, a, b)


def test_projection_29_dims_safe_unchanged_unsafe_on_the_plane():
    """The G1's action: a safe a_ref is left alone, an unsafe one lands on a^T v = b."""
    key = jax.random.PRNGKey(0)
    low, high = -3.0 * jnp.ones(29), 3.0 * jnp.ones(29)
    a = jax.random.uniform(key, (29,), minval=-1, maxval=1)
    u = jax.random.uniform(jax.random.PRNGKey(1), (29,), minval=-1, maxval=1)
    safe_b = jnp.dot(a, u) - 0.5
    np.testing.assert_allclose(project_to_safe_set(u, a, safe_b, low, high), u, atol=1e-6)
    unsafe_b = jnp.dot(a, u) + 2.0
    out = project_to_safe_set(u, a, unsafe_b, low, high)
    assert float(jnp.dot(a, out)) == pytest.approx(float(unsafe_b), abs=1e-4)
    assert bool(jnp.all((out >= low - 1e-6) & (out <= high + 1e-6)))
    # Inside the box the min-norm correction is along a.
    np.testing.assert_allclose(out, project_to_halfspace(u, a, unsafe_b), atol=1e-4)


def test_hyperplane_filter_bounds_state_only_obs_and_random_inputs():
    base = CartPole()
    env = HyperplaneSafetyFilter(base, constant_policy(jnp.array([1.0])), input_mode="random")
    assert env.action_size == 2
    low, high = env.action_bounds
    assert low.shape == high.shape == (2,)  # a (m) and b (1)
    applied = env.filter_action(jnp.array([-1.0, 0.5]), jnp.array([1.0]),
                                jnp.array([1.0]))  # -u >= 0.5
    np.testing.assert_allclose(applied, [-0.5], atol=1e-5)
    states = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(0), 64))
    u = np.asarray(states.info["u"][:, 0])
    assert u.min() >= -1 and u.max() <= 1 and u.std() > 0.3  # uniform on U, not a_ref = 1
    # The hyperplane sees the state, not the input it filters; the critic sees both.
    assert states.obs["actor"].shape == (64, 4)
    assert states.obs["critic"].shape == (64, 5)
    assert env.with_input_mode("reference").reset(jax.random.PRNGKey(0)).info["u"][0] == 1.0
    with pytest.raises(ConfigError, match="input_mode"):
        HyperplaneSafetyFilter(base, constant_policy(jnp.array([1.0])), input_mode="bogus")


def test_graded_plane_cuts_by_b_radius_min_a_1_and_is_continuous_through_a_0():
    """plane="graded": as "anchored", but a cut (b > 0) moves a_ref by b radius
    min(|a|, 1), so the cut vanishes as a -> 0 from either side (a plane of undecided
    direction cuts nothing); b <= 0 is the anchored plane's."""
    a_ref, r = 0.2, 0.5
    env = HyperplaneSafetyFilter(CartPole(), constant_policy(jnp.array([a_ref])),
                                 input_mode="local", plane="graded", radius=r)
    u = jnp.array([a_ref])
    for action, expected in (([1.0, 0.5], a_ref + 0.5 * r), ([-1.0, 0.5], a_ref - 0.5 * r),
                             ([0.4, 1.0], a_ref + 0.4 * r), ([-0.4, 1.0], a_ref - 0.4 * r),
                             ([1e-4, 1.0], a_ref), ([-1e-4, 1.0], a_ref),
                             ([0.3, -1.0], a_ref)):
        np.testing.assert_allclose(env.filter_action(jnp.array(action), u, u), [expected],
                                   atol=1e-4, err_msg=str(action))
    # Below a_ref the boundary still sits radius * |b| behind it, whatever |a|.
    np.testing.assert_allclose(env.filter_action(jnp.array([0.1, -0.5]), jnp.array([-0.9]),
                                                 u), [a_ref - 0.5 * r], atol=1e-5)


def test_anchored_plane_moves_a_ref_by_b_radius_and_probes_near_it():
    """plane="anchored": b_eff = a^T a_ref + b radius |a|. b <= 0 leaves a_ref alone,
    b > 0 moves it by b * radius along a / |a|; "local" inputs and the coverage
    inputs lie in the cube of half-width radius around a_ref."""
    a_ref, r = 0.2, 0.5
    env = HyperplaneSafetyFilter(CartPole(), constant_policy(jnp.array([a_ref])),
                                 {"coverage_weight": 1.0, "random_input_prob": 1.0},
                                 input_mode="local", plane="anchored", radius=r)
    u = jnp.array([a_ref])
    for action, expected in (([1.0, 0.0], a_ref), ([1.0, -1.0], a_ref),
                             ([1.0, 0.5], a_ref + 0.5 * r),  # v >= 0.45
                             ([-0.3, 0.5], a_ref - 0.5 * r),  # -0.3 v >= -0.06 + 0.075
                             ([1.0, 1.0], a_ref + r)):
        np.testing.assert_allclose(env.filter_action(jnp.array(action), u, u), [expected],
                                   atol=1e-5, err_msg=str(action))
    # Another input at the same state: the plane is still placed by a_ref, not by u.
    np.testing.assert_allclose(env.filter_action(jnp.array([1.0, 0.5]), jnp.array([-0.9]),
                                                 u), [a_ref + 0.5 * r], atol=1e-5)
    states = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(0), 256))
    inputs = np.asarray(states.info["u"][:, 0])
    assert inputs.min() >= a_ref - r - 1e-6 and inputs.max() <= a_ref + r + 1e-6
    assert inputs.std() > 0.2  # uniform on [a_ref - r, a_ref + r]: std r / sqrt(3)
    # Coverage: nothing of the cube excluded with the boundary r behind a_ref, half of it
    # (squared distances up to r) with the boundary through a_ref, all of it at b = 1.
    excluded = [float(env.excluded(*env.split(jnp.array([1.0, b]), u), center=u))
                for b in (-1.0, 0.0, 1.0)]
    assert excluded[0] == pytest.approx(0.0, abs=1e-9)
    assert 0 < excluded[1] < r ** 2 / 4 < excluded[2] <= (2 * r) ** 2
    step = env.step(env.reset(jax.random.PRNGKey(1)), jnp.array([1.0, 0.0]))
    assert float(step.metrics["filter/rew_coverage"]) == pytest.approx(-excluded[1], rel=1e-4)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ConfigError, match="radius"):
            HyperplaneSafetyFilter(CartPole(), constant_policy(u), plane="anchored", radius=bad)


def test_hyperplane_bound_bonus_needs_a_feasible_plane():
    env = HyperplaneSafetyFilter(CartPole(), constant_policy(jnp.array([0.0])),
                                 {"bound_bonus": 2.0})
    state = env.reset(jax.random.PRNGKey(0))
    ok = env.step(state, jnp.array([1.0, 0.5]))  # u >= 0.5: feasible in [-1, 1]
    assert float(ok.metrics["filter/rew_bound_bonus"]) == 2.0
    # a = 0.2, b = 1: a u >= 1 needs u >= 5, outside the box: no bonus.
    bad = env.step(state, jnp.array([0.2, 1.0]))
    assert float(bad.metrics["filter/rew_bound_bonus"]) == 0.0
    np.testing.assert_allclose(bad.info["last_applied"], [1.0], atol=1e-6)


def test_an_actor_obs_the_base_env_lacks_is_refused_by_name():
    """actor_obs="history" reads obs["safety_history"] (the G1's); the cart-pole gives
    none, so the filter names the option and the missing key; an unknown name too."""
    for cls in (ResidualSafetyFilter, HyperplaneSafetyFilter):
        env = cls(CartPole(), constant_policy(jnp.zeros(1)), actor_obs="history")
        with pytest.raises(ConfigError, match=r"actor_obs: 'history' .*safety_history.*CartPole"):
            env.observation_size
    with pytest.raises(ConfigError, match="actor_obs: must be one of"):
        ResidualSafetyFilter(CartPole(), constant_policy(jnp.zeros(1)), actor_obs="full")


def test_residual_reward_applied_action_and_termination():
    lam = 0.3
    base = CartPole()
    env = ResidualSafetyFilter(base, constant_policy(jnp.array([0.8])),
                               {"alive_bonus": 1.0, "min_norm_weight": lam})
    state = env.reset(jax.random.PRNGKey(0))
    assert state.obs["actor"].shape == (5,)
    np.testing.assert_allclose(state.obs["actor"][-1], 0.8)  # a_ref is observed
    delta = jnp.array([-0.5])
    nxt = env.step(state, delta)
    np.testing.assert_allclose(nxt.reward, 1.0 - lam * 0.25, rtol=1e-6)
    np.testing.assert_allclose(nxt.info["last_applied"], [0.3], rtol=1e-6)
    # The base env really received a_ref + Delta; the filter keeps its state apart.
    inner = innermost(state)
    expected = base.step(inner, jnp.array([0.3]))
    np.testing.assert_allclose(innermost(nxt).data, expected.data, rtol=1e-6)
    assert "a_ref" not in innermost(nxt).info and "a_ref" in nxt.info
    assert float(nxt.done) == 0.0
    # The min-norm term charges the applied correction (Table 4), after the clip:
    # a_ref + Delta = 0.8 + 2 -> 1, so ||a_applied - a_ref||^2 = 0.04, not 4.
    over = env.step(state, jnp.array([2.0]))
    np.testing.assert_allclose(over.info["last_applied"], [1.0])
    np.testing.assert_allclose(over.metrics["filter/delta_sq"], 0.04, rtol=1e-5)
    np.testing.assert_allclose(over.reward, 1.0 - lam * 0.04, rtol=1e-5)
    # Crossing p > 0.5 ends the episode.
    unsafe = state.replace(data=inner.replace(data=jnp.array([0.499, 0.0, 1.0, 0.0])))
    out = env.step(unsafe, jnp.zeros(1))
    assert bool(out.info["unsafe"]) and float(out.done) == 1.0


def test_min_norm_terms_vanish_without_a_correction_and_charge_one():
    """Delta = 0 costs nothing under either norm; the L1 weight charges |Delta| (its pull
    does not vanish at 0, unlike the squared norm's)."""
    env = ResidualSafetyFilter(CartPole(), constant_policy(jnp.array([0.2])),
                               {"min_norm_weight": 0.5, "min_norm_l1_weight": 0.3})
    state = env.reset(jax.random.PRNGKey(0))
    still = env.step(state, jnp.zeros(1))
    assert float(still.metrics["filter/rew_min_norm"]) == 0.0
    assert float(still.metrics["filter/rew_min_norm_l1"]) == 0.0
    moved = env.step(state, jnp.array([-0.4]))
    np.testing.assert_allclose(moved.metrics["filter/rew_min_norm"], -0.5 * 0.16, rtol=1e-6)
    np.testing.assert_allclose(moved.metrics["filter/rew_min_norm_l1"], -0.3 * 0.4, rtol=1e-6)
    np.testing.assert_allclose(still.reward - moved.reward, 0.5 * 0.16 + 0.3 * 0.4, rtol=1e-5)


def test_calm_price_charges_a_correction_only_where_no_disturbance_acts():
    """The calm price and the kernels' calm scale act on steps that the base env flags
    calm (disturbed = 0) only; Delta = 0 costs nothing; a base env that reports no
    flag (the cart-pole) is disturbed throughout, so its reward is the paper's."""
    weights = {"min_norm_weight": 0.1, "min_norm_calm_weight": 2.0, "calm_terms_scale": 0.25,
               "term/still": 4.0}
    u = jnp.array([0.2])
    env = ResidualSafetyFilter(CartPole(), constant_policy(u), weights)
    plain = ResidualSafetyFilter(CartPole(), constant_policy(u),
                                 {**weights, "calm_price_cap": 1e9})
    terms = lambda applied, disturbed, f=env: f.reward_terms(RewardInputs(
        applied - u, u, u, applied, u, jnp.zeros(()), {"still": jnp.asarray(0.5)},
        jnp.asarray(disturbed)))
    calm, disturbed = terms(u + 0.3, 0.0), terms(u + 0.3, 1.0)
    np.testing.assert_allclose(calm["min_norm"], -0.1 * 0.09, rtol=1e-5)
    assert float(disturbed["min_norm_calm"]) == 0.0
    assert float(terms(u, 0.0)["min_norm_calm"]) == 0.0
    np.testing.assert_allclose(calm["still"], 0.25 * 4.0 * 0.5, rtol=1e-6)
    np.testing.assert_allclose(disturbed["still"], 4.0 * 0.5, rtol=1e-6)
    # alive (1.0 here) x (1 - exp(-2 x 0.09 / 1)): near 2 x 0.09 for a small correction ...
    np.testing.assert_allclose(calm["min_norm_calm"], -(1 - np.exp(-0.18)), rtol=1e-5)
    np.testing.assert_allclose(terms(u + 0.01, 0.0)["min_norm_calm"], -2.0 * 1e-4, rtol=1e-3)
    # ... never more than the alive bonus, which survival still earns ...
    huge = terms(u + 30.0, 0.0)
    assert -1.0 <= float(huge["min_norm_calm"]) < -0.99
    assert float(huge["alive"] + huge["min_norm_calm"]) >= 0.0
    # ... and with a cap of 1e9 the plain quadratic, to float precision.
    np.testing.assert_allclose(terms(u + 3.0, 0.0, plain)["min_norm_calm"], -2.0 * 9.0,
                               rtol=1e-5)
    # Stepped on the cart-pole, which has no flag: no calm price, the flag logged as 1.
    state = env.reset(jax.random.PRNGKey(0))
    moved = env.step(state, jnp.array([-0.4]))
    assert float(moved.metrics["filter/rew_min_norm_calm"]) == 0.0
    assert float(moved.metrics["filter/disturbed"]) == 1.0
    with pytest.raises(ConfigError, match="filter.min_norm_calm_weight"):
        ResidualSafetyFilter(CartPole(), constant_policy(jnp.zeros(1)),
                             {"min_norm_calm_weight": -1.0})


class _FlaggedCartPole(CartPole):
    """A cart-pole that reports the G1's privileged disturbance flag, a constant."""

    def __init__(self, disturbed: float):
        super().__init__()
        self.disturbed = disturbed

    def reset(self, key):
        state = super().reset(key)
        return state.replace(info={**state.info, "disturbed": jnp.asarray(self.disturbed)})

    def step(self, state, action):
        nxt = super().step(state, action)
        return nxt.replace(info={**nxt.info, "disturbed": jnp.asarray(self.disturbed)})


def test_calm_pull_weight_is_set_on_calm_states_only():
    """info["pull_weight"], the trainer's pull-loss weight at a state: the residual's
    calm_pull_weight where the base env reports calm, 0 where it reports a disturbance
    or no flag at all, and 0 for a filter that does not know the weight (the DH). It
    leaves the reward alone."""
    ref = constant_policy(jnp.array([0.2]))
    weights = {"calm_pull_weight": 2.5, "min_norm_weight": 0.1}

    def pulls(base, filt=ResidualSafetyFilter, params=weights):
        env = filt(base, ref, params)
        state = env.reset(jax.random.PRNGKey(0))
        return (float(state.info["pull_weight"]),
                float(env.step(state, jnp.zeros(env.action_size)).info["pull_weight"]))

    assert pulls(_FlaggedCartPole(0.0)) == (2.5, 2.5)
    assert pulls(_FlaggedCartPole(1.0)) == (0.0, 0.0)
    assert pulls(CartPole()) == (0.0, 0.0)
    assert pulls(_FlaggedCartPole(0.0), params={"min_norm_weight": 0.1}) == (0.0, 0.0)
    assert pulls(_FlaggedCartPole(0.0), HyperplaneSafetyFilter, {}) == (0.0, 0.0)
    calm = ResidualSafetyFilter(_FlaggedCartPole(0.0), ref, weights)
    plain = ResidualSafetyFilter(_FlaggedCartPole(0.0), ref, {"min_norm_weight": 0.1})
    step = lambda env: env.step(env.reset(jax.random.PRNGKey(1)), jnp.array([0.3]))
    assert float(step(calm).reward) == float(step(plain).reward)
    with pytest.raises(ConfigError, match="filter.calm_pull_weight"):
        ResidualSafetyFilter(CartPole(), ref, {"calm_pull_weight": -1.0})


def test_a_residual_trained_with_the_calm_pull_keeps_its_mean_correction_small():
    """On a base env whose states are all calm, the pull keeps the trained residual's mean
    correction below 0.3 x that of the same residual without it; the weight is a traced
    hparam, so one compiled program trains both."""
    ref = constant_policy(jnp.array([0.0]))
    env_fn = lambda p: ResidualSafetyFilter(_FlaggedCartPole(0.0), ref, p["filter"], max_delta=3.0)
    cfg = PPOConfig(num_envs=32, rollout_length=16, num_minibatches=2, num_epochs=4,
                    hidden_sizes=(16,), updates_per_chunk=5, total_env_steps=32 * 16 * 20)
    ppo = make_ppo(env_fn, cfg, {"filter": {"calm_pull_weight": 0.0}}, episode_length=100)
    probe = policy_obs(jax.vmap(env_fn({"filter": {}}).reset)(
        jax.random.split(jax.random.PRNGKey(2), 64)).obs)
    mean_delta, runner = {}, Runner(ppo)
    for weight in (0.0, 30.0):
        hparams = default_hparams(cfg, {"filter": {"calm_pull_weight": weight}})
        state, history = runner.train(jax.random.PRNGKey(0), hparams, progress=False)
        pp = ppo.policy_params(state)
        mean_delta[weight] = float(jnp.mean(jnp.abs(ppo.policy(pp, probe))))
        assert (history[-1]["loss/pull"] > 0) == (weight > 0)
    assert mean_delta[30.0] < 0.3 * mean_delta[0.0], mean_delta
    assert runner._compiled_chunk._cache_size() == 1  # the weight is traced


def test_residual_episode_ends_on_violation_or_time_limit():
    base = CartPole()
    # Pushing right at full force: crosses 0.5 quickly and must terminate, not truncate.
    env = wrap_for_training(ResidualSafetyFilter(base, constant_policy(jnp.array([1.0]))), 250)
    state = env.reset(jax.random.split(jax.random.PRNGKey(1), 8))
    step = jax.jit(env.step)
    dones, truncs = [], []
    for _ in range(60):
        state = step(state, jnp.zeros((8, 1)))
        dones.append(np.asarray(state.done))
        truncs.append(np.asarray(state.info["truncation"]))
    assert np.all(np.asarray(dones).sum(0) >= 1)
    assert np.asarray(truncs).sum() == 0
    # A short time limit truncates instead.
    env = wrap_for_training(ResidualSafetyFilter(base, constant_policy(jnp.array([0.0]))), 5)
    state = env.reset(jax.random.split(jax.random.PRNGKey(2), 4))
    for _ in range(5):
        state = env.step(state, jnp.zeros((4, 1)))
    np.testing.assert_allclose(state.done, 1.0)
    np.testing.assert_allclose(state.info["truncation"], 1.0)
    np.testing.assert_allclose(state.info["steps"], 0.0)  # auto-reset started new episodes


def test_multi_checkpoint_reference_draws_per_episode_within_its_mask():
    """One checkpoint per episode, the right one applied, only those the mask allows."""
    values = [jnp.array([0.1 * (i + 1)]) for i in range(4)]
    reference = ReferencePolicy(lambda p, obs: p, values, names=list("abcd"))
    env = ResidualSafetyFilter(CartPole(), reference,
                               {"reference_mask": reference.mask([1, 3])})
    states = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(0), 256))
    idx = np.asarray(states.info["ref_index"])
    assert set(idx.tolist()) == {1, 3}
    np.testing.assert_allclose(np.asarray(states.info["a_ref"][:, 0]), 0.1 * (idx + 1), rtol=1e-6)
    assert reference.select([3, 1]).names == ["d", "b"]
    with pytest.raises(ValueError, match="indices"):
        reference.mask([4])
    with pytest.raises(ConfigError, match="reference_mask"):
        ResidualSafetyFilter(CartPole(), reference, {"reference_mask": jnp.ones(3)})
    # A given index (evaluation) is used as is.
    pinned = env.reset_to(jax.random.PRNGKey(0), ref_index=2)
    np.testing.assert_allclose(pinned.info["a_ref"], [0.3], rtol=1e-6)


def _gather_output_sizes(jaxpr):
    """Element counts of every gather's output in a jaxpr, nested calls included."""
    sizes = []
    for eqn in jaxpr.eqns:
        if eqn.primitive.name == "gather":
            sizes += [int(np.prod(v.aval.shape)) for v in eqn.outvars]
        for param in eqn.params.values():
            sub = getattr(param, "jaxpr", param)  # a ClosedJaxpr's, or a Jaxpr
            if hasattr(sub, "eqns"):
                sizes += _gather_output_sizes(sub)
    return sizes


@pytest.mark.parametrize("num_checkpoints", [1, 3])
def test_batched_reference_acts_per_env_without_a_per_env_copy_of_the_weights(num_checkpoints):
    """Under the envs' vmap each env gets its checkpoint's action, and no weights are
    gathered per env (that gather, [envs, 158, 512] on the G1, compiled for minutes on
    an H100); at most the K actions are indexed."""
    keys = jax.random.split(jax.random.PRNGKey(1), 2 * num_checkpoints)
    params = [{"w1": jax.random.normal(keys[2 * k], (8, 16)),
               "w2": jax.random.normal(keys[2 * k + 1], (16, 2))} for k in range(num_checkpoints)]
    apply = lambda p, obs: jnp.tanh(obs["x"] @ p["w1"]) @ p["w2"]
    reference = ReferencePolicy(apply, params)
    envs = 64
    index = jax.random.randint(jax.random.PRNGKey(2), (envs,), 0, num_checkpoints)
    obs = {"x": jax.random.normal(jax.random.PRNGKey(3), (envs, 8))}
    actions = jax.jit(jax.vmap(reference))(index, obs)
    expected = np.stack([apply(params[int(i)], {"x": obs["x"][e]})
                         for e, i in enumerate(np.asarray(index))])
    np.testing.assert_allclose(np.asarray(actions), expected, rtol=1e-5, atol=1e-5)
    jaxpr = jax.make_jaxpr(jax.vmap(reference))(index, obs).jaxpr
    assert all(size <= envs * 2 for size in _gather_output_sizes(jaxpr))


@pytest.mark.parametrize("name, value", list(itertools.product(
    ["min_norm_weight", "termination_penalty"], [-0.1, float("nan"), float("inf")])))
def test_bad_weights_are_rejected_by_name(name, value):
    with pytest.raises(ConfigError, match=f"filter.{name}"):
        ResidualSafetyFilter(CartPole(), constant_policy(jnp.zeros(1)), {name: value})


def test_unknown_weight_is_rejected_by_name():
    with pytest.raises(ConfigError, match="bogus_weight"):
        ResidualSafetyFilter(CartPole(), constant_policy(jnp.zeros(1)), {"bogus_weight": 1.0})


class _BrakeBonus(ResidualSafetyFilter):
    """A filter with one term more: the one-module way to add a reward term."""
    weights = {**ResidualSafetyFilter.weights, "brake_weight": 0.0}

    def reward_terms(self, r):
        return {**super().reward_terms(r), "brake": -self.params["brake_weight"] * r.u[0]}


def test_a_reward_term_is_one_entry_of_reward_terms_and_weights():
    """The reward is the sum of `reward_terms`, each logged; a new term needs its weight
    declared in `weights` (unknown weights stay refused) and nothing else."""
    env = _BrakeBonus(CartPole(), constant_policy(jnp.array([0.5])),
                      {"brake_weight": 2.0, "min_norm_weight": 0.1})
    state = env.reset(jax.random.PRNGKey(0))
    assert float(state.metrics["filter/rew_brake"]) == 0.0
    nxt = env.step(state, jnp.array([0.2]))
    terms = {k[len("filter/rew_"):]: float(v) for k, v in nxt.metrics.items()
             if k.startswith("filter/rew_")}
    assert set(terms) == {"alive", "min_norm", "smoothness", "termination", "min_norm_l1",
                          "min_norm_calm", "brake"}
    np.testing.assert_allclose(terms["brake"], -1.0, rtol=1e-6)
    np.testing.assert_allclose(float(nxt.reward), sum(terms.values()), atol=1e-6)
    with pytest.raises(ConfigError, match="filter.brake_weight"):
        ResidualSafetyFilter(CartPole(), constant_policy(jnp.zeros(1)), {"brake_weight": 1.0})
