"""The training pipeline's pieces that compile nothing: run folders and resume checks,
members' traced hparams, stage chunks, the registry's errors."""

import dataclasses
import json

import numpy as np
import pytest

from ressafe_jax import pipeline
from ressafe_jax.config import ConfigError
from ressafe_jax.ppo.config import PPOConfig
from ressafe_jax.tasks import get_task, task_names
from ressafe_jax.tasks.base import Member, Task, member_hparams, traced_names


def test_run_folders_are_never_reused_silently(tmp_path):
    config = {"task": "t", "ppo": {"learning_rate": 1e-3}, "device": "cpu:cpu"}
    run, created = pipeline.prepare_run_dir(tmp_path, "r", config, resume=False,
                                            overwrite=False)
    assert created and json.loads((run / "config.json").read_text()) == config
    (run / "results.json").write_text("{}")
    # A taken name is never reused: the run goes to the first free suffix.
    other, _ = pipeline.prepare_run_dir(tmp_path, "r", config, resume=False, overwrite=False)
    assert other == tmp_path / "r-1" and (run / "results.json").exists()
    with pytest.raises(ConfigError, match="--resume and --overwrite"):
        pipeline.prepare_run_dir(tmp_path, "r", config, resume=True, overwrite=True)
    # A resume must match the config, naming what differs; the machine may change.
    changed = {**config, "ppo": {"learning_rate": 3e-4}, "overrides": ["x=1"]}
    with pytest.raises(ConfigError, match="overrides, ppo.learning_rate"):
        pipeline.prepare_run_dir(tmp_path, "r", changed, resume=True, overwrite=False)
    moved = {**config, "device": "gpu:NVIDIA H100"}
    assert pipeline.prepare_run_dir(tmp_path, "r", moved, resume=True, overwrite=False) == (
        run, False)
    assert (run / "results.json").exists()  # nothing the user made is lost
    with pytest.raises(FileNotFoundError, match="no run to resume"):
        pipeline.prepare_run_dir(tmp_path, "other", config, resume=True, overwrite=False)
    pipeline.prepare_run_dir(tmp_path, "r", config, resume=False, overwrite=True)
    assert not (run / "results.json").exists()  # --overwrite replaced it, on request


def _nonnegative_w(hparams: dict) -> None:
    if hparams["filter"]["w"] < 0:
        raise ConfigError("filter.w: must be >= 0")


def _task() -> Task:
    return Task(name="t", env_fn=lambda p: None, ppo=PPOConfig(), episode_length=10,
                hparams={"env": {"mass": 1.0}, "filter": {"w": 0.5, "mask": np.ones(3)}},
                check_hparams=_nonnegative_w)


def test_member_hparams_override_only_traced_names():
    task = _task()
    hp = member_hparams(task, Member("a", 0, hparams={"filter": {"w": 2.0}}))
    assert hp["filter"]["w"] == 2.0 and hp["env"]["mass"] == 1.0
    assert hp["ppo"]["learning_rate"] == PPOConfig().learning_rate
    assert "ppo.learning_rate" in traced_names(task)
    for hparams, message in (({"filter": {"bogus": 1.0}}, "filter.bogus: not a traced"),
                             ({"env": {"mass": float("nan")}}, "env.mass: must be finite"),
                             ({"ppo": {"learning_rate": -1.0}}, "ppo.learning_rate"),
                             ({"ppo": {"gamma": 2.0}}, "ppo.gamma"),
                             ({"filter": {"w": -1.0}}, "filter.w: must be >= 0")):
        with pytest.raises(ConfigError, match=message):
            member_hparams(task, Member("a", 0, hparams=hparams))
    with pytest.raises(ConfigError, match="repeated label"):
        pipeline.check_members([Member("a", 0), Member("a", 1)])


def test_stage_chunks_are_evenly_spaced_and_end_with_the_last():
    assert pipeline.stage_chunks(10, 1) == [10]
    assert pipeline.stage_chunks(10, 4) == [2, 5, 8, 10]
    assert pipeline.stage_chunks(3, 5) == [1, 2, 3]
    with pytest.raises(ConfigError, match="--stages"):
        pipeline.RunOptions(stages=0)
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ConfigError, match="--time-limit"):
            pipeline.RunOptions(time_limit=bad)


def test_registry_names_every_task_and_refuses_unknown_ones():
    assert task_names() == ["cartpole-reference", "cartpole-residual", "cartpole-dh",
                            "g1-reference", "g1-residual", "g1-residual-general",
                            "g1-residual-minimal", "g1-dh"]
    for name in task_names():
        spec = get_task(name)
        assert spec.name == name and {"cpu", "gpu"} <= set(spec.presets)
    with pytest.raises(ConfigError, match="unknown task 'nope' .*g1-residual"):
        get_task("nope")


def test_pipeline_trains_exports_and_evaluates_the_initial_policies_too(tmp_path):
    """A tiny cart-pole reference run through the pipeline: stage exports with meta,
    the evaluation of the policies it started from and of the trained ones."""
    from ressafe_jax.envs.cartpole import CartPoleConfig
    from ressafe_jax.ppo import checkpoint
    from ressafe_jax.tasks import cartpole

    ppo = PPOConfig(**{**cartpole.SMALL, "num_envs": 16, "hidden_sizes": (8,),
                       "updates_per_chunk": 1, "total_env_steps": 16 * 32 * 2})
    task = cartpole.reference_task(CartPoleConfig(episode_length=20), ppo)
    members = [Member("s0", 0), Member("s1", 1)]
    out = pipeline.train_members(task, members, tmp_path, pipeline.RunOptions(
        stages=2, eval_episodes=8, eval_initial=True, progress=False))
    for m in members:
        assert checkpoint.all_steps(tmp_path / "policies" / m.label) == [1, 2]
        meta = checkpoint.read_meta(tmp_path / "policies" / m.label)
        assert meta["kind"] == "cartpole-reference" and meta["seed"] == m.seed
        assert meta["env_steps"] == meta["total_env_steps"] == 16 * 32 * 2
    initial, final = out["summary"]["initial_rows"], out["rows"]
    assert [r["label"] for r in initial] == [r["label"] for r in final] == ["s0", "s1"]
    assert all(r["episodes"] == 8 for r in initial + final)
    assert initial != final  # two updates changed the policies


def test_checkpoint_selection_exports_and_evaluates_each_members_best(tmp_path):
    """With select_every, a member's policy is exported only when its validation score
    is within the task's tolerance of its best so far, so its newest export is the
    latest of its best; the evaluation and the returned policies are those, also
    after a resume; learners are the last."""
    import jax

    from ressafe_jax.envs.cartpole import CartPoleConfig
    from ressafe_jax.ppo import checkpoint
    from ressafe_jax.tasks import cartpole

    ppo = PPOConfig(**{**cartpole.SMALL, "num_envs": 16, "hidden_sizes": (8,),
                       "updates_per_chunk": 1, "total_env_steps": 16 * 32 * 4})
    task = cartpole.reference_task(CartPoleConfig(episode_length=20), ppo)
    members = [Member("s0", 0), Member("s1", 1)]
    scripted = {"s0": [0.1, 0.9, 0.5, 0.2], "s1": [0.3, 0.3, 0.8, 0.76]}
    seen = []  # the policies each validation saw

    def validate(ppo, policies, members):
        seen.append(jax.tree_util.tree_map(np.array, policies))
        return [scripted[m.label][len(seen) - 1] for m in members]

    with pytest.raises(ConfigError, match="--select-every: task cartpole-reference"):
        pipeline.train_members(task, members, tmp_path / "x",
                               pipeline.RunOptions(select_every=1, progress=False))
    task.validate, task.select_tolerance = validate, 0.05
    options = pipeline.RunOptions(select_every=1, eval_episodes=4, progress=False)
    out = pipeline.train_members(task, members, tmp_path, options)
    best = {"s0": 2, "s1": 4}  # s1: 0.76 is within 0.05 of 0.8, a tie the later wins
    assert checkpoint.all_steps(tmp_path / "policies" / "s0") == [1, 2]
    assert checkpoint.all_steps(tmp_path / "policies" / "s1") == [1, 2, 3, 4]
    for i, m in enumerate(members):
        folder = tmp_path / "policies" / m.label
        restored, meta, step = checkpoint.restore_policy(folder)
        expected = jax.tree_util.tree_map(lambda x: x[i], seen[best[m.label] - 1])
        assert step == best[m.label]
        assert meta["selection"]["score"] == scripted[m.label][best[m.label] - 1]
        for got, want in zip(jax.tree_util.tree_leaves(restored),
                             jax.tree_util.tree_leaves(expected)):
            np.testing.assert_array_equal(np.asarray(got), want)
        for got, want in zip(jax.tree_util.tree_leaves(out["policies"]),
                             jax.tree_util.tree_leaves(seen[best[m.label] - 1])):
            np.testing.assert_array_equal(np.asarray(got)[i], want[i])
        assert checkpoint.latest_step(folder / "learner") == 4
        saved = json.loads((folder / "selection.json").read_text())
        assert [h["score"] for h in saved["history"]] == scripted[m.label]
    assert out["summary"]["selection"] == [
        {"label": "s0", "best_chunk": 2, "best_score": 0.9},
        {"label": "s1", "best_chunk": 4, "best_score": 0.76}]
    # The evaluation is the selected policies': the last ones (seen[-1]) differ.
    assert out["rows"] == task.evaluate(out["ppo"], out["policies"], members, 4)
    assert out["rows"] != task.evaluate(out["ppo"], seen[-1], members, 4)
    again = pipeline.train_members(task, members, tmp_path,
                                   dataclasses.replace(options, resume=True))
    assert len(seen) == 4  # nothing was validated again
    assert again["summary"]["selection"] == out["summary"]["selection"]
    for got, want in zip(jax.tree_util.tree_leaves(again["policies"]),
                         jax.tree_util.tree_leaves(out["policies"])):
        np.testing.assert_array_equal(np.asarray(got), np.asarray(want))


def test_cli_refuses_checkpoint_selection_without_a_validation_before_any_folder(tmp_path):
    from ressafe_jax import cli

    for bad, message in ((["--select-every", "2"], "--select-every: task cartpole-reference "
                                                    "has no validation"),
                         (["--select-every", "-1"], "--select-every: must be >= 0")):
        with pytest.raises(ConfigError, match=message):
            cli.main(["--task", "cartpole-reference", "--root", str(tmp_path), "--run", "r",
                      "--no-progress", *bad])
    assert not any(tmp_path.iterdir())


def test_a_resumed_runs_training_figure_draws_the_chunks_of_every_call(tmp_path,
                                                                      monkeypatch):
    """A run stopped by its time limit and resumed: the second call's history holds
    only its own chunks, and training.png is drawn from the whole metrics.jsonl."""
    from ressafe_jax.envs.cartpole import CartPoleConfig
    from ressafe_jax.tasks import cartpole

    ppo = PPOConfig(**{**cartpole.SMALL, "num_envs": 16, "hidden_sizes": (8,),
                       "updates_per_chunk": 1, "total_env_steps": 16 * 32 * 3})
    task = cartpole.reference_task(CartPoleConfig(episode_length=20), ppo)
    members = [Member("s0", 0)]
    options = pipeline.RunOptions(time_limit=1e-6, checkpoint_every=1, progress=False)
    first = pipeline.train_members(task, members, tmp_path, options)
    assert [r["chunk"] for r in first["history"]] == [1]
    again = pipeline.train_members(task, members, tmp_path, dataclasses.replace(
        options, time_limit=None, resume=True))
    assert [r["chunk"] for r in again["history"]] == [2, 3]
    drawn = []
    monkeypatch.setattr(pipeline, "training_figure",
                        lambda history, *args: drawn.append([r["chunk"] for r in history]))
    pipeline.write_results(tmp_path, task, again, {})
    assert drawn == [[1, 2, 3]]


def test_resume_may_change_the_time_limit_and_a_finished_run_keeps_its_results(tmp_path):
    """A run cut by --time-limit resumes without it; resuming the finished run trains
    nothing, writes no event file and keeps its results.json."""
    from ressafe_jax import cli

    base = ["--task", "cartpole-reference", "--root", str(tmp_path), "--run", "r",
            "--no-progress", "--envs", "16", "--steps", str(16 * 32 * 2),
            "--eval-episodes", "0", "--checkpoint-every", "1", "ppo.hidden_sizes=(8,)",
            "ppo.updates_per_chunk=1"]
    first = cli.main([*base, "--time-limit", "1e-6"])
    assert [r["chunk"] for r in first["history"]] == [1]
    second = cli.main([*base, "--resume"])
    assert [r["chunk"] for r in second["history"]] == [2]
    results = (tmp_path / "r" / "results.json").read_text()
    events = sorted((tmp_path / "r" / "train").glob("events.out.tfevents*"))
    third = cli.main([*base, "--resume"])
    assert third["history"] == []
    assert (tmp_path / "r" / "results.json").read_text() == results
    assert sorted((tmp_path / "r" / "train").glob("events.out.tfevents*")) == events
