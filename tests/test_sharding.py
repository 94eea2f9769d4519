"""The env batch is sharded over all local devices (fake CPU devices here): the same
training on 1 and 2 devices, a checkpoint written on 2 devices resumed on 1, and
the G1 residual task sharded."""

import json
import math
import os
import subprocess
import sys
import textwrap

# Trains cart-pole runs one after the other in one process (its device count fixed at
# start): argv is RUN_DIR CHUNKS [RUN_DIR CHUNKS ...]; one JSON line per run.
CARTPOLE = textwrap.dedent("""
    import json, sys, jax, jax.numpy as jnp, numpy as np
    from ressafe_jax.envs.cartpole import CartPole
    from ressafe_jax.ppo import checkpoint
    from ressafe_jax.ppo.config import PPOConfig
    from ressafe_jax.ppo.runner import Runner
    from ressafe_jax.ppo.train import default_hparams, make_ppo
    cfg = PPOConfig(num_envs=16, rollout_length=8, num_minibatches=2, num_epochs=2,
                    hidden_sizes=(16, 16), updates_per_chunk=2, total_env_steps=16 * 8 * 2 * 2)
    runs = sys.argv[1:]
    for run_dir, chunks in zip(runs[::2], map(int, runs[1::2])):
        runner = Runner(make_ppo(lambda p: CartPole(), cfg, {}, 50))
        resume = checkpoint.latest_step(run_dir) is not None
        state, hist = runner.train(jax.random.PRNGKey(0), default_hparams(cfg), run_dir,
                                   num_chunks=chunks, resume=resume, progress=False)
        leaf = state.env_state.data
        print(json.dumps({
            "devices": len(jax.devices()),
            "env_shards": len(leaf.sharding.device_set),
            "shard_rows": [s.data.shape[0] for s in leaf.addressable_shards],
            "param_shards": len(state.params["log_std"].sharding.device_set),
            "reward": hist[-1]["reward/mean"],
            "log_std": np.asarray(state.params["log_std"]).tolist(),
        }), flush=True)
""")

G1 = textwrap.dedent("""
    import json, sys, jax, numpy as np
    from ressafe_jax import cli
    out = cli.main(["--preset", "cpu", "--envs", "12", "--steps", "432", "--eval-episodes",
                    "0", "--root", sys.argv[1], "--run", "r", "--no-progress",
                    "ppo.updates_per_chunk=1"], task_name="g1-residual")
    leaf = out["state"].env_state.data.data.qpos
    print(json.dumps({"devices": len(jax.devices()),
                      "env_shards": len(leaf.sharding.device_set),
                      "loss": out["history"][-1]["loss/value"]}))
""")


def _run(script, ndev, *args) -> list[dict]:
    """The script in a process of `ndev` fake CPU devices: the JSON line of each run."""
    # Keep conftest's XLA_FLAGS (the cheaper test compile) and add the device count.
    flags = f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count={ndev}"
    env = dict(os.environ, JAX_PLATFORMS="cpu", XLA_FLAGS=flags.strip())
    out = subprocess.run([sys.executable, "-c", script, *map(str, args)], env=env,
                         capture_output=True, text=True, timeout=900, cwd=os.getcwd())
    assert out.returncode == 0, out.stderr[-3000:]
    return [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]


def test_env_batch_sharded_over_two_devices_and_resumed_on_one(tmp_path):
    # One process per device count: the 2-device runs, then the 1-device ones.
    two, moved_first = _run(CARTPOLE, 2, tmp_path / "two", 2, tmp_path / "moved", 1)
    assert two["devices"] == 2
    assert two["env_shards"] == 2 and two["shard_rows"] == [8, 8]
    assert two["param_shards"] == 2  # replicated on both
    assert moved_first["env_shards"] == 2
    one, moved = _run(CARTPOLE, 1, tmp_path / "one", 2, tmp_path / "moved", 2)
    # Same training result up to float reduction order.
    assert abs(one["reward"] - two["reward"]) < 1e-3
    for a, b in zip(one["log_std"], two["log_std"]):
        assert abs(a - b) < 1e-3
    # The chunk-1 checkpoint of a 2-device run, resumed on 1 device for chunk 2, gives
    # the uninterrupted 1-device run's result (the restore reshards).
    assert moved["env_shards"] == 1
    assert abs(moved["reward"] - one["reward"]) < 1e-3
    for a, b in zip(moved["log_std"], one["log_std"]):
        assert abs(a - b) < 1e-3


def test_g1_residual_trains_sharded_over_two_devices(tmp_path):
    out, = _run(G1, 2, tmp_path)
    assert out["devices"] == 2 and out["env_shards"] == 2
    assert all(math.isfinite(x) for x in out["loss"])  # one per member
