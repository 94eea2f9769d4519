import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ressafe_jax.envs.cartpole import CartPole
from ressafe_jax.filters import ResidualSafetyFilter, constant_policy
from ressafe_jax.ppo.config import PPOConfig
from ressafe_jax.ppo.runner import Runner, stack_hparams
from ressafe_jax.ppo.train import default_hparams, make_ppo

CFG = PPOConfig(num_envs=16, rollout_length=8, num_minibatches=2, num_epochs=2,
                hidden_sizes=(16, 16), updates_per_chunk=2, total_env_steps=16 * 8 * 2 * 2)


def _ppo():
    env_fn = lambda p: ResidualSafetyFilter(CartPole(), constant_policy(jnp.array([0.9])),
                                            p["filter"])
    return make_ppo(env_fn, CFG, {"filter": {"min_norm_weight": 0.0}}, episode_length=40)


@pytest.mark.parametrize("member_mode", ["vmap", "map"])
def test_vmapped_lambdas_match_separate_runs(member_mode):
    """Both ways of training members together (batched, or in sequence inside one
    program; the CPU default is map) reproduce the separate runs."""
    lambdas = [0.05, 2.0]
    hps = [default_hparams(CFG, {"filter": {"min_norm_weight": lam}}) for lam in lambdas]
    keys = [jax.random.PRNGKey(11), jax.random.PRNGKey(12)]
    single = Runner(_ppo())
    separate = [single.train(k, hp, progress=False) for k, hp in zip(keys, hps)]
    runner = Runner(_ppo(), num_members=2, member_mode=member_mode)
    assert runner.member_mode == member_mode
    joint, history = runner.train(jnp.stack(keys), stack_hparams(hps), progress=False)
    for m, (state, hist) in enumerate(separate):
        member = jax.tree_util.tree_map(lambda x: x[m], joint)
        for a, b in zip(jax.tree_util.tree_leaves(state.params),
                        jax.tree_util.tree_leaves(member.params)):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=2e-4, atol=2e-5)
        np.testing.assert_allclose(hist[-1]["reward/mean"], history[-1]["reward/mean"][m],
                                   rtol=1e-4)
    # The two lambdas really are different runs.
    r0, r1 = history[-1]["reward/mean"]
    assert abs(r0 - r1) > 1e-3
