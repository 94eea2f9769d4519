import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ressafe_jax.config import ConfigError
from ressafe_jax.envs.cartpole import CartPole
from ressafe_jax.envs.wrappers import wrap_for_training
from ressafe_jax.filters import (HyperplaneSafetyFilter, ResidualSafetyFilter, constant_policy,
                                 project_to_halfspace)

LOW, HIGH = -jnp.ones(2), jnp.ones(2)


def test_projection_leaves_safe_action_unchanged():
    u = jnp.array([0.3, -0.2])
    a, b = jnp.array([1.0, 0.5]), jnp.array(-0.5)  # a.u = 0.2 >= -0.5
    np.testing.assert_allclose(project_to_halfspace(u, a, b, LOW, HIGH), u)


def test_projection_lands_on_hyperplane_with_min_norm():
    u = jnp.array([0.1, 0.0])
    a, b = jnp.array([0.6, 0.8]), jnp.array(0.5)  # a.u = 0.06 < 0.5
    out = project_to_halfspace(u, a, b, LOW, HIGH)
    np.testing.assert_allclose(jnp.dot(a, out), b, atol=1e-5)
    # The correction is along a (the min-norm direction).
    delta = out - u
    np.testing.assert_allclose(delta / jnp.linalg.norm(delta), a / jnp.linalg.norm(a), atol=1e-5)


def test_projection_is_clipped_to_bounds():
    u = jnp.array([0.9, 0.0])
    a, b = jnp.array([1.0, 0.0]), jnp.array(3.0)  # hyperplane outside the box
    out = project_to_halfspace(u, a, b, LOW, HIGH)
    np.testing.assert_allclose(out, [1.0, 0.0])


def test_hyperplane_filter_action_and_random_input_mode():
    base = CartPole()
    env = HyperplaneSafetyFilter(base, constant_policy(jnp.array([1.0])), input_mode="random")
    assert env.action_size == 2
    applied = env.filter_action(jnp.array([-1.0, 0.5]), jnp.array([1.0]))  # -u >= 0.5 -> u <= -0.5
    np.testing.assert_allclose(applied, [-0.5], atol=1e-5)
    states = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(0), 64))
    u = np.asarray(states.info["u"][:, 0])
    assert u.min() >= -1 and u.max() <= 1 and u.std() > 0.3  # uniform on U, not a_ref = 1
    with pytest.raises(ConfigError, match="input_mode"):
        HyperplaneSafetyFilter(base, constant_policy(jnp.array([1.0])), input_mode="bogus")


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
    # The base env really received a_ref + Delta.
    expected = base.step(base.reset(jax.random.PRNGKey(0)).replace(data=state.data),
                         jnp.array([0.3]))
    np.testing.assert_allclose(nxt.data, expected.data, rtol=1e-6)
    assert float(nxt.done) == 0.0
    # Applied action is clipped to U: a_ref + Delta = 0.8 + 2 -> 1.
    np.testing.assert_allclose(env.step(state, jnp.array([2.0])).info["last_applied"], [1.0])
    # Crossing p > 0.5 ends the episode.
    unsafe = state.replace(data=jnp.array([0.499, 0.0, 1.0, 0.0]))
    out = env.step(unsafe, jnp.zeros(1))
    assert bool(out.info["unsafe"]) and float(out.done) == 1.0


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


def test_negative_lambda_is_rejected_by_name():
    with pytest.raises(ConfigError, match="min_norm_weight"):
        ResidualSafetyFilter(CartPole(), constant_policy(jnp.zeros(1)), {"min_norm_weight": -0.1})
    with pytest.raises(ConfigError, match="bogus_weight"):
        ResidualSafetyFilter(CartPole(), constant_policy(jnp.zeros(1)), {"bogus_weight": 1.0})
