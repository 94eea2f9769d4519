"""The env batch is sharded over all local devices (2 fake CPU devices here)."""

import json
import os
import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent("""
    import json, jax, jax.numpy as jnp, numpy as np
    from ressafe_jax.envs.cartpole import CartPole
    from ressafe_jax.ppo.config import PPOConfig
    from ressafe_jax.ppo.runner import Runner
    from ressafe_jax.ppo.train import default_hparams, make_ppo
    cfg = PPOConfig(num_envs=16, rollout_length=8, num_minibatches=2, num_epochs=2,
                    hidden_sizes=(16, 16), updates_per_chunk=2, total_env_steps=16 * 8 * 2)
    runner = Runner(make_ppo(lambda p: CartPole(), cfg, {}, 50))
    state, hist = runner.train(jax.random.PRNGKey(0), default_hparams(cfg, {}), progress=False)
    leaf = state.env_state.data
    print(json.dumps({
        "devices": len(jax.devices()),
        "env_shards": len(leaf.sharding.device_set),
        "shard_rows": [s.data.shape[0] for s in leaf.addressable_shards],
        "param_shards": len(state.params["log_std"].sharding.device_set),
        "reward": hist[-1]["reward/mean"],
        "log_std": np.asarray(state.params["log_std"]).tolist(),
    }))
""")


def _run(ndev):
    env = dict(os.environ, JAX_PLATFORMS="cpu",
               XLA_FLAGS=f"--xla_force_host_platform_device_count={ndev}")
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_env_batch_sharded_over_two_devices():
    two = _run(2)
    assert two["devices"] == 2
    assert two["env_shards"] == 2 and two["shard_rows"] == [8, 8]
    assert two["param_shards"] == 2  # replicated on both
    one = _run(1)
    # Same training result up to float reduction order.
    assert abs(one["reward"] - two["reward"]) < 1e-3
    for a, b in zip(one["log_std"], two["log_std"]):
        assert abs(a - b) < 1e-3
