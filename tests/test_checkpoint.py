import dataclasses
import multiprocessing as mp
import os
import signal
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ressafe_jax.envs.cartpole import CartPole
from ressafe_jax.filters import ResidualSafetyFilter, constant_policy
from ressafe_jax.ppo import checkpoint
from ressafe_jax.ppo.config import PPOConfig
from ressafe_jax.ppo.runner import Runner
from ressafe_jax.ppo.train import default_hparams, make_ppo, warm_start

CFG = PPOConfig(num_envs=16, rollout_length=8, num_minibatches=2, num_epochs=2,
                hidden_sizes=(16, 16), updates_per_chunk=2, total_env_steps=16 * 8 * 2 * 4,
                lr_schedule="adaptive")
PARAMS = {"alive_bonus": 1.0, "min_norm_weight": 0.2}


def _ppo():
    env_fn = lambda p: ResidualSafetyFilter(CartPole(), constant_policy(jnp.array([0.7])), p)
    return make_ppo(env_fn, CFG, PARAMS, episode_length=50)


def _leaves_equal(a, b):
    la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
    assert len(la) == len(lb)
    for x, y in zip(la, lb):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_resume_continues_exactly(tmp_path):
    key, hp = jax.random.PRNGKey(3), default_hparams(CFG, PARAMS)
    runner = Runner(_ppo())  # one compile for the uninterrupted and the interrupted run
    full, full_hist = runner.train(key, hp, tmp_path / "full", progress=False,
                                   checkpoint_every=0)
    part_dir = tmp_path / "part"
    runner.train(key, hp, part_dir, num_chunks=2, progress=False)
    assert checkpoint.latest_step(part_dir) == 2
    with pytest.raises(FileExistsError, match="run_dir"):
        runner.train(key, hp, part_dir, progress=False)  # never overwritten silently
    # A fresh runner (as after a restart) resumes from the checkpoint alone.
    resumed, hist = Runner(_ppo()).train(key, hp, part_dir, resume=True, progress=False)
    assert checkpoint.latest_step(part_dir) == CFG.num_chunks == 4
    _leaves_equal(full, resumed)
    assert hist[-1]["episode/return"] == full_hist[-1]["episode/return"]
    # The optimizer state (incl. the adaptive learning rate) and RNG were restored too.
    _leaves_equal(full.opt_state, resumed.opt_state)


@pytest.fixture(scope="module")
def runner():
    """One compiled cart-pole runner shared by the tests that need no fresh one."""
    return Runner(_ppo())


def test_round_trip_and_policy_only_restore(tmp_path, runner):
    ppo = runner.ppo
    state = runner.init(jax.random.PRNGKey(0), default_hparams(CFG, PARAMS))
    state, _ = runner.chunk(state)
    checkpoint.save(tmp_path, 7, state, ppo.policy_params(state), {"note": "x"})
    restored, meta, step = checkpoint.restore_state(tmp_path, state)
    assert step == 7 and meta == {"note": "x"}
    _leaves_equal(state, restored)
    policy, _, _ = checkpoint.restore_policy(tmp_path)
    _leaves_equal(ppo.policy_params(state), policy)


def test_missing_checkpoint_path_is_named(tmp_path):
    missing = tmp_path / "no_such_run"
    with pytest.raises(checkpoint.CheckpointError, match="no_such_run"):
        checkpoint.restore_policy(missing)
    (tmp_path / "empty").mkdir()
    with pytest.raises(checkpoint.CheckpointError, match="empty"):
        checkpoint.restore_policy(tmp_path / "empty")
    with pytest.raises(checkpoint.CheckpointError, match="resume"):
        Runner(_ppo()).train(jax.random.PRNGKey(0), default_hparams(CFG, PARAMS),
                             tmp_path / "fresh", resume=True, progress=False)


def _slow_save(run_dir, started):
    """Child process: saves a large checkpoint at step 2; the parent kills it mid-write."""
    big = {"w": jnp.ones((64, 1024, 1024), jnp.float32)}  # 256 MB: takes a while
    started.set()
    checkpoint.save(run_dir, 2, big, {"w": jnp.zeros(1)}, {"step": 2})


def test_crash_during_save_keeps_previous_checkpoint(tmp_path):
    small = {"w": jnp.arange(4.0)}
    checkpoint.save(tmp_path, 1, small, {"w": jnp.zeros(1)}, {"step": 1})
    ctx = mp.get_context("spawn")
    started = ctx.Event()
    proc = ctx.Process(target=_slow_save, args=(tmp_path, started))
    proc.start()
    assert started.wait(120)
    deadline = time.time() + 60
    # Kill as soon as orbax has begun writing step 2 (its temporary folder appears).
    while time.time() < deadline:
        names = [p.name for p in (tmp_path / "checkpoints").iterdir()]
        if any(n != "1" for n in names):
            break
        time.sleep(0.005)
    os.kill(proc.pid, signal.SIGKILL)
    proc.join()
    step = checkpoint.latest_step(tmp_path)
    assert step in (1, 2)
    if step == 1:  # the usual case: the half-written step 2 is not taken as complete
        restored, meta, _ = checkpoint.restore_state(tmp_path, small)
        np.testing.assert_array_equal(restored["w"], np.arange(4.0))
        assert meta == {"step": 1}


def test_learner_export_warm_starts_a_fresh_run(tmp_path, runner):
    ppo = runner.ppo
    hp = default_hparams(CFG, PARAMS)
    trained, _ = runner.train(jax.random.PRNGKey(0), hp, None, num_chunks=2, progress=False)
    learner = ppo.learner_state(trained)
    checkpoint.save_learner(tmp_path / "learner", 2, learner, {"env_steps": 1.0})
    target = jax.eval_shape(lambda k: ppo.learner_state(ppo.init(k, hp)), jax.random.PRNGKey(1))
    restored, meta, step = checkpoint.restore_learner(tmp_path / "learner", target)
    assert step == 2 and meta == {"env_steps": 1.0}
    _leaves_equal(learner, restored)

    # A new run (other seed) starts from the trained networks, statistics and lr ...
    fresh = runner.init(jax.random.PRNGKey(1), hp)
    warm = warm_start(fresh, restored)
    _leaves_equal(ppo.policy_params(trained), ppo.policy_params(warm))
    _leaves_equal(trained.params, warm.params)
    assert float(ppo.learner_state(warm)["learning_rate"]) == float(learner["learning_rate"])
    # ... with its own envs and counters, and it trains on.
    assert int(warm.update_step) == 0
    state, hist = runner.train(jax.random.PRNGKey(1), hp, None, num_chunks=1, progress=False,
                               init_fn=lambda s: warm_start(s, restored))
    assert np.isfinite(hist[0]["loss/value"]) and int(state.update_step) == CFG.updates_per_chunk

    # A learner of other network sizes is refused with the path named.
    env_fn = lambda p: ResidualSafetyFilter(CartPole(), constant_policy(jnp.array([0.7])), p)
    small = make_ppo(env_fn, dataclasses.replace(CFG, hidden_sizes=(8,)), PARAMS,
                     episode_length=50)
    other = jax.eval_shape(lambda k: small.learner_state(small.init(k, hp)), jax.random.PRNGKey(1))
    with pytest.raises(checkpoint.CheckpointError, match="learner"):
        checkpoint.restore_learner(tmp_path / "learner", other)


def test_time_limit_ends_the_run_as_its_last_chunk(tmp_path, runner):
    seen = []
    state, hist = runner.train(jax.random.PRNGKey(0), default_hparams(CFG, PARAMS),
                               tmp_path / "run", progress=False, time_limit_s=1e-9,
                               on_chunk=lambda chunk, s, last: seen.append((chunk, last)))
    assert CFG.num_chunks > 1 and len(hist) == 1 and seen == [(1, True)]
    assert checkpoint.latest_step(tmp_path / "run") == 1  # the stop is checkpointed
    # ... and the run can be resumed to its planned end.
    _, hist = runner.train(jax.random.PRNGKey(0), default_hparams(CFG, PARAMS),
                           tmp_path / "run", progress=False, resume=True)
    assert len(hist) == CFG.num_chunks - 1
