import jax.numpy as jnp
import numpy as np

from ressafe_jax.ppo.losses import compute_gae


def gae_reference(rewards, values, bootstrap, dones, truncs, gamma, lam):
    """Plain Python loop over time and envs, straight from the GAE definition."""
    T, N = rewards.shape
    adv = np.zeros((T, N))
    for n in range(N):
        acc = 0.0
        for t in reversed(range(T)):
            next_v = bootstrap[n] if t == T - 1 else values[t + 1, n]
            if truncs[t, n]:
                # Time-limit end: no advantage, and the recursion restarts here.
                acc = 0.0
                adv[t, n] = 0.0
                continue
            nonterminal = 1.0 - dones[t, n]
            delta = rewards[t, n] + gamma * nonterminal * next_v - values[t, n]
            acc = delta + gamma * lam * nonterminal * acc
            adv[t, n] = acc
    return adv, adv + values


def test_gae_matches_python_loop():
    rng = np.random.default_rng(0)
    T, N = 17, 5
    rewards = rng.normal(size=(T, N))
    values = rng.normal(size=(T, N))
    bootstrap = rng.normal(size=N)
    dones = (rng.random((T, N)) < 0.15).astype(float)
    truncs = dones * (rng.random((T, N)) < 0.4)
    for gamma, lam in [(0.99, 0.95), (0.9, 1.0), (1.0, 0.0)]:
        adv, tgt = compute_gae(*(jnp.asarray(x, jnp.float32) for x in
                                 (rewards, values, bootstrap, dones, truncs)), gamma, lam)
        ref_adv, ref_tgt = gae_reference(rewards, values, bootstrap, dones, truncs, gamma, lam)
        np.testing.assert_allclose(adv, ref_adv, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(tgt, ref_tgt, rtol=1e-5, atol=1e-5)


def test_gae_hand_computed():
    # One env, three steps, terminal at the last step: A_2 = r_2 - V_2, etc.
    r = jnp.array([[1.0], [1.0], [1.0]])
    v = jnp.array([[0.5], [0.5], [0.5]])
    d = jnp.array([[0.0], [0.0], [1.0]])
    adv, _ = compute_gae(r, v, jnp.array([10.0]), d, jnp.zeros_like(d), 0.5, 1.0)
    a2 = 1.0 - 0.5
    a1 = (1.0 + 0.5 * 0.5 - 0.5) + 0.5 * a2
    a0 = (1.0 + 0.5 * 0.5 - 0.5) + 0.5 * a1
    np.testing.assert_allclose(np.asarray(adv)[:, 0], [a0, a1, a2], rtol=1e-6)
