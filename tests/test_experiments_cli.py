"""Smoke tests of the experiment CLIs with tiny budgets (outputs, not quality)."""

import json

import pytest

from ressafe_jax import cartpole_demo, sweep
from ressafe_jax.config import ConfigError
from ressafe_jax.experiment import choose_run_dir

TINY = ["reference.total_env_steps=8192", "dh.total_env_steps=8192",
        "residual.total_env_steps=8192", "eval_episodes=32", "cartpole.episode_length=40"]


def test_cartpole_demo_writes_metrics_figure_and_checkpoints(tmp_path):
    metrics = cartpole_demo.main(["--root", str(tmp_path), "--run", "tiny", "--no-progress",
                                  *TINY])
    run = tmp_path / "tiny"
    saved = json.loads((run / "metrics.json").read_text())
    for name in ("reference", "dh", "residual"):
        assert 0.0 <= saved[name]["safety_rate"] <= 1.0
        assert {"final_position_mean", "task_cost_mean"} <= set(saved[name])
        assert (run / name / "checkpoints").is_dir()
        assert saved["stages"][name]["env_steps_per_second"] > 0
    assert "residual_vs_dh_abs_action_gap" in saved
    assert (run / "figure.png").stat().st_size > 10_000
    assert metrics["reference"]["episodes"] == 32
    # Resuming a finished run reuses its stages.
    again = cartpole_demo.main(["--root", str(tmp_path), "--run", "tiny", "--resume",
                                "--no-progress", *TINY])
    assert again["residual"] == saved["residual"]


def test_existing_runs_are_never_overwritten(tmp_path):
    (tmp_path / "tiny").mkdir()
    (tmp_path / "tiny" / "metrics.json").write_text("{}")
    assert choose_run_dir(tmp_path, "tiny", resume=False, overwrite=False) == tmp_path / "tiny-1"
    assert (tmp_path / "tiny" / "metrics.json").read_text() == "{}"
    assert choose_run_dir(tmp_path, "tiny", resume=True, overwrite=False) == tmp_path / "tiny"
    with pytest.raises(FileNotFoundError, match="other"):
        choose_run_dir(tmp_path, "other", resume=True, overwrite=False)
    assert choose_run_dir(tmp_path, "tiny", resume=False, overwrite=True) == tmp_path / "tiny"
    assert not (tmp_path / "tiny").exists()  # --overwrite replaced it, on request only


def test_demo_rejects_bad_config(tmp_path):
    with pytest.raises(ConfigError, match="min_norm_weight"):
        cartpole_demo.main(["--root", str(tmp_path), "min_norm_weight=-1"])
    with pytest.raises(ConfigError, match="not_a_key"):
        cartpole_demo.main(["--root", str(tmp_path), "not_a_key=3"])


def test_sweep_trains_a_lambda_grid_in_one_run(tmp_path):
    res = sweep.main(["--root", str(tmp_path), "--run", "grid", "--no-progress",
                      "--grid", "min_norm_weight=0.0,1.0", "--seeds", "0,1",
                      "--eval-episodes", "16", *TINY])
    assert len(res["rows"]) == 4
    assert {r["min_norm_weight"] for r in res["rows"]} == {0.0, 1.0}
    assert (tmp_path / "grid" / "sweep.png").exists()
    assert json.loads((tmp_path / "grid" / "results.json").read_text())["rows"] == res["rows"]
    with pytest.raises(ConfigError, match="bogus"):
        sweep.main(["--root", str(tmp_path), "--grid", "bogus=1,2", *TINY])
