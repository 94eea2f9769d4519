import dataclasses
import json
import multiprocessing as mp
import os
import shutil
import signal
import time

import jax
import jax.numpy as jnp
import numpy as np
import orbax.checkpoint as ocp
import pytest
from flax import struct

from ressafe_jax.envs.cartpole import CartPole
from ressafe_jax.filters import ResidualSafetyFilter, constant_policy
from ressafe_jax.ppo import checkpoint
from ressafe_jax.ppo.config import PPOConfig
from ressafe_jax.ppo.runner import Runner
from ressafe_jax.ppo.train import default_hparams, make_ppo, warm_start

CFG = PPOConfig(num_envs=16, rollout_length=8, num_minibatches=2, num_epochs=2,
                hidden_sizes=(16, 16), updates_per_chunk=2, total_env_steps=16 * 8 * 2 * 4,
                lr_schedule="adaptive")
PARAMS = {"filter": {"alive_bonus": 1.0, "min_norm_weight": 0.2}}


def _ppo():
    env_fn = lambda p: ResidualSafetyFilter(CartPole(), constant_policy(jnp.array([0.7])),
                                            p["filter"])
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
    env_fn = lambda p: ResidualSafetyFilter(CartPole(), constant_policy(jnp.array([0.7])),
                                            p["filter"])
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


# --- checksums, corrupt files, pre-checksum checkpoints ------------------------------------
# Plain trees, no training: each kind of checkpoint (`save`, `save_policy`, `save_learner`)
# round trips, and damage to its files is a short CheckpointError naming the step folder.

@struct.dataclass
class _Stats:  # a pytree node other than a dict, as the learner's normaliser is
    mean: jax.Array
    std: jax.Array


def _trees(seed=0):
    """(state, policy, learner) of float32/int/uint leaves; one big random leaf, so that
    its data file is the largest of its item, and a zero-size leaf in the state."""
    rng = np.random.default_rng(seed)
    big = jnp.asarray(rng.normal(size=(128, 64)), jnp.float32)
    state = {"w": big, "act": jnp.zeros((0, 3)), "key": jax.random.PRNGKey(seed),
             "count": jnp.int32(5)}
    policy = {"actor": {"kernel": big, "bias": jnp.ones(64)}, "log_std": jnp.zeros(3)}
    learner = {"params": policy, "normalizer": _Stats(jnp.zeros(4), jnp.ones(4)),
               "learning_rate": jnp.float32(3e-4)}
    return state, policy, learner


KINDS = ("save", "save_policy", "save_learner")
ITEM = {"save": "state", "save_policy": "policy", "save_learner": "learner"}


def _write(kind, run_dir, step=7, seed=0, meta=None):
    state, policy, learner = _trees(seed)
    meta = {"note": "x", "step": step} if meta is None else meta
    if kind == "save":
        return checkpoint.save(run_dir, step, state, policy, meta)
    if kind == "save_policy":
        return checkpoint.save_policy(run_dir, step, policy, meta)
    return checkpoint.save_learner(run_dir, step, learner, meta)


def _restore(kind, run_dir):
    """Every restore path of a checkpoint of `kind`: ([restored trees], meta)."""
    state, policy, learner = _trees()
    if kind == "save":
        restored, meta, _ = checkpoint.restore_state(run_dir, state)
        return [restored, checkpoint.restore_policy(run_dir)[0]], meta
    if kind == "save_policy":
        restored, meta, _ = checkpoint.restore_policy(run_dir)
        return [restored], meta
    restored, meta, _ = checkpoint.restore_learner(run_dir, jax.eval_shape(lambda: learner))
    return [restored], meta


def _expected(kind):
    state, policy, learner = _trees()
    return {"save": [state, policy], "save_policy": [policy], "save_learner": [learner]}[kind]


def _data_files(item_dir):
    """The array data files orbax wrote for an item (ocdbt `d/` files), largest first."""
    files = [p for p in item_dir.rglob("*") if p.is_file() and p.parent.name == "d"]
    assert files, f"no data files under {item_dir}"
    return sorted(files, key=lambda p: -p.stat().st_size)


def _assert_short_error(err, folder, *words):
    """One CheckpointError naming the step folder, a few lines at most, no chain."""
    text = str(err.value)
    assert isinstance(err.value, checkpoint.CheckpointError)
    assert str(folder) in text and len(text.splitlines()) <= 3, text
    assert err.value.__cause__ is None
    assert err.value.__context__ is None or err.value.__suppress_context__
    for word in words:
        assert word in text, (word, text)


@pytest.mark.parametrize("kind", KINDS)
def test_round_trip_verifies_its_checksum(tmp_path, kind):
    folder = _write(kind, tmp_path)
    assert folder == tmp_path / "checkpoints" / "7" and (folder / "checksum").is_dir()
    restored, meta = _restore(kind, tmp_path)
    assert meta == {"note": "x", "step": 7} == checkpoint.read_meta(tmp_path)
    for got, want in zip(restored, _expected(kind)):
        _leaves_equal(got, want)
    if kind == "save":  # the zero-size leaf comes back from the target, not the files
        assert restored[0]["act"].shape == (0, 3)


# orbax leaves its other reads' coroutines unawaited when one read fails; harmless here.
_UNAWAITED = pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")


@_UNAWAITED
@pytest.mark.parametrize("kind", KINDS)
def test_truncated_array_file_is_a_short_error(tmp_path, kind):
    folder = _write(kind, tmp_path)
    data = _data_files(folder / ITEM[kind])[0]
    data.write_bytes(data.read_bytes()[: data.stat().st_size // 2])
    with pytest.raises(checkpoint.CorruptCheckpointError) as err:
        _restore(kind, tmp_path)
    _assert_short_error(err, folder, ITEM[kind])


@_UNAWAITED
@pytest.mark.parametrize("kind", KINDS)
def test_flipped_bytes_are_a_short_error(tmp_path, kind):
    folder = _write(kind, tmp_path)
    data = _data_files(folder / ITEM[kind])[0]
    raw = bytearray(data.read_bytes())
    middle = len(raw) // 2
    raw[middle:middle + 8] = bytes(b ^ 0xFF for b in raw[middle:middle + 8])
    data.write_bytes(bytes(raw))
    with pytest.raises(checkpoint.CorruptCheckpointError) as err:
        _restore(kind, tmp_path)
    _assert_short_error(err, folder, ITEM[kind])


@pytest.mark.parametrize("kind", KINDS)
def test_altered_data_fails_the_checksum(tmp_path, kind):
    """Files that decode fine but hold other values (another checkpoint's item of the
    same shapes): files.json names a changed file; without it (a step written before
    it existed) the items' checksum tells, and does."""
    folder = _write(kind, tmp_path / "a")
    other = _write(kind, tmp_path / "b", seed=1)
    shutil.rmtree(folder / ITEM[kind])
    shutil.copytree(other / ITEM[kind], folder / ITEM[kind])
    with pytest.raises(checkpoint.CorruptCheckpointError) as err:
        _restore(kind, tmp_path / "a")
    _assert_short_error(err, folder, str(folder / ITEM[kind]), "changed after the save")
    (folder / checkpoint.FILES).unlink()
    with pytest.raises(checkpoint.CorruptCheckpointError) as err:
        _restore(kind, tmp_path / "a")
    _assert_short_error(err, folder, ITEM[kind], "checksum")
    # A valid but edited meta fails the same way.
    folder = _write(kind, tmp_path / "c")
    (folder / checkpoint.FILES).unlink()
    (folder / "meta" / "metadata").write_text(json.dumps({"note": "y", "step": 7}))
    with pytest.raises(checkpoint.CorruptCheckpointError) as err:
        checkpoint.read_meta(tmp_path / "c")
    _assert_short_error(err, folder, "meta", "checksum")


@pytest.mark.parametrize("kind", KINDS)
def test_truncated_meta_is_a_short_error(tmp_path, kind):
    folder = _write(kind, tmp_path)
    meta = folder / "meta" / "metadata"
    meta.write_bytes(meta.read_bytes()[:5])
    for read in (lambda: checkpoint.read_meta(tmp_path), lambda: _restore(kind, tmp_path)):
        with pytest.raises(checkpoint.CorruptCheckpointError) as err:
            read()
        _assert_short_error(err, folder, str(folder / "meta"))


def test_missing_item_or_checksum_file_is_named(tmp_path):
    folder = _write("save_learner", tmp_path)
    with pytest.raises(checkpoint.CheckpointError) as err:
        checkpoint.restore_policy(tmp_path)  # a learner export holds no policy
    _assert_short_error(err, folder, "'policy'", "learner")
    (folder / checkpoint.FILES).unlink()  # the items' own checks, as for an older step
    (folder / "checksum" / "metadata").write_text("{")
    with pytest.raises(checkpoint.CorruptCheckpointError) as err:
        checkpoint.read_meta(tmp_path)
    _assert_short_error(err, folder, str(folder / "checksum"))
    policy = _write("save_policy", tmp_path / "p")
    (policy / checkpoint.FILES).unlink()
    (policy / "policy" / "_METADATA").write_text("{")  # orbax's tree of the arrays
    with pytest.raises(checkpoint.CorruptCheckpointError) as err:
        checkpoint.restore_policy(tmp_path / "p")
    _assert_short_error(err, policy, str(policy / "policy"), "metadata")


def _save_unstamped(kind, run_dir, step):
    """A checkpoint as the code before checksums wrote it: plain orbax, no checksum."""
    state, policy, learner = _trees()
    items = {"save": {"state": checkpoint._pack(state), "policy": policy},
             "save_policy": {"policy": policy}, "save_learner": {"learner": learner}}[kind]
    options = ocp.CheckpointManagerOptions(max_to_keep=None, create=True,
                                           enable_async_checkpointing=False)
    with ocp.CheckpointManager(checkpoint.checkpoint_dir(run_dir).resolve(),
                               options=options) as mngr:
        mngr.save(step, args=ocp.args.Composite(
            **{k: ocp.args.StandardSave(v) for k, v in items.items()},
            meta=ocp.args.JsonSave({"note": "x", "step": 7})), force=True)
        mngr.wait_until_finished()
    return checkpoint.checkpoint_dir(run_dir) / str(step)


@pytest.mark.parametrize("kind", KINDS)
def test_pre_checksum_checkpoint_is_refused(tmp_path, kind):
    later = _save_unstamped(kind, tmp_path, 9)
    for read in (lambda: checkpoint.read_meta(tmp_path, 9), lambda: _restore(kind, tmp_path)):
        with pytest.raises(checkpoint.MissingChecksumError) as err:
            read()
        assert "no checksum" in str(err.value)
    _assert_short_error(err, later, "no checksum")


def test_a_damaged_file_is_named_before_orbax_reads_it(tmp_path):
    """files.json holds every file's sha256: flipped bytes in the data file or in the
    manifest, or a deleted file, are one error naming that file."""
    folder = _write("save_policy", tmp_path)
    assert (folder / checkpoint.FILES).is_file()
    data = sorted((folder / "policy").rglob("*"), key=lambda f: f.stat().st_size)[-1]
    for victim in (data, folder / "policy" / "manifest.ocdbt"):
        original = victim.read_bytes()
        damaged = bytearray(original)
        damaged[len(damaged) // 2:len(damaged) // 2 + 8] = b"\xff" * 8
        victim.write_bytes(bytes(damaged))
        with pytest.raises(checkpoint.CorruptCheckpointError) as err:
            checkpoint.restore_policy(tmp_path)
        _assert_short_error(err, folder, str(victim), "changed after the save")
        victim.write_bytes(original)
    checkpoint.restore_policy(tmp_path)  # restored files verify again
    data.unlink()
    with pytest.raises(checkpoint.CorruptCheckpointError, match=f"{data}.* is missing"):
        checkpoint.restore_policy(tmp_path)


def test_relative_paths_save_and_restore(tmp_path, monkeypatch):
    """Run folders are usually given relative to the repository root."""
    monkeypatch.chdir(tmp_path)
    policy = {"w": np.arange(6, dtype=np.float32).reshape(2, 3)}
    checkpoint.save_policy("runs/p", 1, policy, {"kind": "test"})
    out, meta, step = checkpoint.restore_policy("runs/p")
    np.testing.assert_array_equal(np.asarray(out["w"]), policy["w"])
