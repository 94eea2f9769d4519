import json
import shutil

import jax
import pytest

from ressafe_jax.envs.cartpole import CartPole
from ressafe_jax.logs import RunLog, read_rows, scalars
from ressafe_jax.ppo import checkpoint
from ressafe_jax.ppo.config import PPOConfig
from ressafe_jax.ppo.runner import Runner
from ressafe_jax.ppo.train import default_hparams, make_ppo


def _events(run_dir) -> dict[str, list[tuple[int, float]]]:
    """{tag: [(step, value), ...]} as TensorBoard itself reads the run folder
    (orphaned events of a restarted run purged, as the TensorBoard UI does)."""
    ea_mod = pytest.importorskip("tensorboard.backend.event_processing.event_accumulator")
    acc = ea_mod.EventAccumulator(str(run_dir), purge_orphaned_data=True)
    acc.Reload()
    return {tag: [(e.step, e.value) for e in acc.Scalars(tag)]
            for tag in acc.Tags()["scalars"]}


def _row(chunk: int, members: int | None = None) -> dict:
    """A synthetic runner row; per-member lists when `members` is given."""
    value = lambda v: v if members is None else [v + 0.5 * m for m in range(members)]
    return {"chunk": chunk, "env_steps": 100.0 * chunk, "steps_per_second": 10.0 * chunk,
            "loss/value": value(float(chunk)), "note": "text is not a scalar",
            "eval": {"return": value(2.0 * chunk)}}


def test_scalars_flatten_members_and_nested_dicts():
    out = scalars(_row(3, members=2), member_labels=["a", "b"])
    assert out["env_steps"] == 300.0 and out["steps_per_second"] == 30.0
    assert out["a/loss/value"] == 3.0 and out["b/loss/value"] == 3.5
    assert out["a/eval/return"] == 6.0 and out["b/eval/return"] == 6.5
    assert "note" not in out and "loss/value" not in out
    # Without labels the members are named by index; a member's vector adds indices.
    out = scalars({"x": [[1.0, 2.0], [3.0, 4.0]], "flag": True})
    assert out == {"0/x/0": 1.0, "0/x/1": 2.0, "1/x/0": 3.0, "1/x/1": 4.0, "flag": 1.0}


def test_resume_drops_the_redone_chunks(tmp_path):
    with RunLog(tmp_path, resume_chunk=0) as log:
        for c in range(1, 6):  # chunks 1..5 logged, then the run dies
            log.write(_row(c))
    # Resumed from the checkpoint of chunk 3: chunks 4, 5 are redone with new values.
    with RunLog(tmp_path, resume_chunk=3) as log:
        for c in range(4, 7):
            log.write({**_row(c), "loss/value": -float(c)})
    rows = read_rows(tmp_path / "metrics.jsonl")
    assert [r["chunk"] for r in rows] == [1, 2, 3, 4, 5, 6]
    assert [r["loss/value"] for r in rows] == [1.0, 2.0, 3.0, -4.0, -5.0, -6.0]
    assert not (tmp_path / "metrics.jsonl.tmp").exists()
    # TensorBoard, too, shows each step once, the redone chunks with their new values.
    assert _events(tmp_path)["loss/value"] == [(100, 1.0), (200, 2.0), (300, 3.0),
                                               (400, -4.0), (500, -5.0), (600, -6.0)]
    # None only appends; a fresh run (0) starts the file anew.
    with RunLog(tmp_path, resume_chunk=None) as log:
        log.write(_row(7))
    assert len(read_rows(tmp_path / "metrics.jsonl")) == 7
    RunLog(tmp_path, resume_chunk=0).close()
    assert read_rows(tmp_path / "metrics.jsonl") == []


def test_member_tags_in_event_files(tmp_path):
    with RunLog(tmp_path, 0, member_labels=["s0", "s1", "s2"]) as log:
        log.write(_row(1, members=3))
        log.write(_row(2, members=3))
    events = _events(tmp_path)
    assert events["s1/loss/value"] == [(100, 1.5), (200, 2.5)]
    assert events["s2/eval/return"] == [(100, 3.0), (200, 5.0)]
    assert events["steps_per_second"] == [(100, 10.0), (200, 20.0)]
    assert "loss/value" not in events and "note" not in events


def test_bad_rows_and_files_are_named(tmp_path):
    with RunLog(tmp_path, 0) as log, pytest.raises(ValueError, match="env_steps"):
        log.write({"chunk": 1})
    (tmp_path / "metrics.jsonl").write_text('{"chunk": 1, "env_steps": 1}\n{"chunk": 2, "en')
    with pytest.raises(ValueError, match=r"metrics.jsonl:2"):
        RunLog(tmp_path, resume_chunk=1)


def test_without_tensorboardx_the_log_warns_once_and_keeps_jsonl(tmp_path, monkeypatch):
    from ressafe_jax import logs  # as if `from tensorboardX import SummaryWriter` had failed
    monkeypatch.setattr(logs, "SummaryWriter", None)
    monkeypatch.setattr(logs, "_TENSORBOARD_ERROR", ImportError("no tensorboardX"))
    with pytest.warns(UserWarning, match="tensorboardX") as record:
        log = RunLog(tmp_path, 0)
    with log:
        log.write(_row(1))
        log.write(_row(2))
    assert len(record) == 1
    assert [r["chunk"] for r in read_rows(tmp_path / "metrics.jsonl")] == [1, 2]
    assert not list(tmp_path.glob("events.out.tfevents.*"))


CFG = PPOConfig(num_envs=16, rollout_length=8, num_minibatches=2, num_epochs=1,
                hidden_sizes=(8,), updates_per_chunk=1, total_env_steps=16 * 8 * 4)


def test_resumed_training_logs_each_chunk_once(tmp_path):
    """A real run of 4 chunks (checkpoint every 2) stopped after chunk 3, whose
    chunk-3 row is orphaned, then resumed from chunk 2's checkpoint."""
    env = CartPole()
    runner = Runner(make_ppo(lambda p: env, CFG, {}, episode_length=50))
    key, hp, run = jax.random.PRNGKey(0), default_hparams(CFG, {}), tmp_path / "run"
    runner.train(key, hp, run, num_chunks=3, checkpoint_every=2, progress=False)
    # The stop after chunk 3 lost its checkpoint, as a crash before the save would.
    for step in checkpoint.all_steps(run):
        if step > 2:
            shutil.rmtree(checkpoint.checkpoint_dir(run) / str(step))
    assert checkpoint.latest_step(run) == 2
    _, hist = runner.train(key, hp, run, resume=True, checkpoint_every=2, progress=False)
    rows = read_rows(run / "metrics.jsonl")
    assert [r["chunk"] for r in rows] == [1, 2, 3, 4]
    assert rows[2:] == json.loads(json.dumps(hist))  # the resumed run's own rows
    events = _events(run)
    steps = [int(r["env_steps"]) for r in rows]
    for tag in ("loss/value", "episode/return", "steps_per_second"):
        assert events[tag] == [(s, pytest.approx(r[tag], rel=1e-6))
                               for s, r in zip(steps, rows)], tag
    assert {"episode/termination_rate", "optim/learning_rate"} <= set(events)
