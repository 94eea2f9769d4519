"""`python -m ressafe_jax.sweep` on a G1 task: grid keys are checked by name before
anything compiles; results.json and pareto.png are written. (That a G1 grid trains as
one program and its member equals the run alone is tested in test_g1_filter.py, beside
the tiny run it compares with.)"""

from __future__ import annotations

import json

import pytest

from ressafe_jax import results
from ressafe_jax.cli import sweep
from ressafe_jax.config import ConfigError
from ressafe_jax.workflows import sweep as sweeps

TINY = ["--preset", "cpu", "--envs", "12", "--steps", "432", "--eval-episodes", "0",
        "--no-progress", "ppo.updates_per_chunk=1"]


def test_grid_keys_and_values_are_checked_by_name(tmp_path):
    root = ["--task", "g1-residual", "--root", str(tmp_path), *TINY]
    for grid, message in (("filter.bogus=1,2", "filter.bogus: not a traced"),
                          ("env.start_hazard=0", "env.start_hazard: not a traced"),
                          ("min_norm_weight=1", "namespace"),
                          ("filter.min_norm_weight=nan", "finite"),
                          ("filter.min_norm_weight=1,x", "numbers"),
                          ("filter.min_norm_weight=-1", "filter.min_norm_weight: must be >= 0"),
                          ("ppo.learning_rate=-1", "ppo.learning_rate"),
                          ("env.payload_max_mass=-3", "env.payload_max_mass")):
        with pytest.raises(ConfigError, match=message):
            sweep.main([*root, "--grid", grid])
    with pytest.raises(ConfigError, match="given twice"):
        sweep.main([*root, "--grid", "filter.min_norm_weight=1", "--grid",
                    "filter.min_norm_weight=2"])
    with pytest.raises(FileNotFoundError, match="missing.json"):  # overlays read first
        sweep.main([*root, "--grid", "filter.min_norm_weight=1", "--overlay",
                    str(tmp_path / "missing.json")])
    assert not any(tmp_path.iterdir())  # nothing compiled, nothing left behind


def test_pareto_and_results_are_written(tmp_path):
    cond = lambda fall, err: {"fall_rate_pct": fall, "e_pos_l_mm_mean": err}
    rows = [{"label": f"m{i} + ref", "member": f"m{i}", "payload": cond(f, e),
             "no_payload": cond(0.0, e)} for i, (f, e) in enumerate(((5, 40), (2, 50)))]
    rows.append({"label": "ref alone", "member": None, "payload": cond(80, 30),
                 "no_payload": cond(0, 20)})
    overlay = tmp_path / "overlay.json"
    results.write(overlay, [{"label": "Baseline*", "payload": cond(3, 85),
                             "no_payload": cond(44, 85)}])
    sweeps.write(tmp_path, rows, {"grid": {"filter.min_norm_weight": [0.1, 1.0]}},
                 sweeps.load_overlay(overlay),
                 {"summary": {}})
    assert json.loads((tmp_path / "results.json").read_text())["rows"] == rows
    assert (tmp_path / "pareto.png").stat().st_size > 10_000


def test_overlays_of_any_results_file_and_replot(tmp_path):
    """An overlay is any results file (a reference's evaluation.json, a run's results.json);
    a file without the schema is refused, naming it."""
    cond = lambda fall, err: {"fall_rate_pct": fall, "e_pos_l_mm_mean": err}
    run = tmp_path / "grid"
    run.mkdir()
    members = [{"label": "m0 + ref", "member": "m0", "payload": cond(5, 40),
                "no_payload": cond(0, 25)},
               {"label": "ref alone", "member": None, "payload": cond(80, 30),
                "no_payload": cond(0, 20)}]
    results.write(run / "results.json", members, grid={})
    star = tmp_path / "baseline_star-m0"
    star.mkdir()
    results.write(star / "evaluation.json", [{"label": "baseline_star-m0", "kind": "g1-reference",
                                             "payload": cond(3.3, 73.5),
                                             "no_payload": cond(56.4, 85.2)}])
    res = tmp_path / "residual-gpu"
    res.mkdir()
    results.write(res / "results.json", members)
    rows = sweeps.load_overlay(star / "evaluation.json") + sweeps.load_overlay(res / "results.json")
    assert [r["label"] for r in rows] == ["baseline_star-m0", "residual-gpu", "ref alone"]
    twice = sweeps.overlay_rows([str(res / "results.json"), str(res / "results.json")])
    assert [r["label"] for r in twice] == ["residual-gpu", "ref alone"]
    # No --overlay: the committed Tables 1-2 points; `--overlay` alone: none.
    assert [r["label"] for r in sweeps.overlay_rows(None)] == [
        "baseline_star-m0", "safety50-m0", "safety100-m0", "residual-gpu-53M",
        "baseline-m0@37 alone", "residual-gpu-51M-full-state"]
    assert sweeps.overlay_rows([]) == []
    assert rows[0]["payload"] == cond(3.3, 73.5)
    assert rows[0]["no_payload"] == cond(56.4, 85.2)
    for name, data in (("bad", {"e_pos_l_mm": 1}), ("unversioned", {"rows": members})):
        bad = tmp_path / f"{name}.json"
        bad.write_text(json.dumps(data))
        with pytest.raises(ConfigError, match=f"--overlay .*{name}.json"):
            sweeps.load_overlay(bad)
    # --replot redraws pareto.png from the folder's results.json, training nothing.
    sweep.main(["--task", "g1-residual", "--root", str(tmp_path), "--run", "grid",
                "--replot", "--overlay", str(star / "evaluation.json")])
    assert (run / "pareto.png").stat().st_size > 10_000
    assert sorted(p.name for p in run.iterdir()) == ["pareto.png", "results.json"]
    with pytest.raises(FileNotFoundError, match="no sweep results"):
        sweep.main(["--task", "g1-residual", "--root", str(tmp_path), "--run", "none",
                    "--replot"])


class _Reached(Exception):
    """Raised in place of training: every check before it has passed."""


@pytest.mark.parametrize("task, good, bad", [
    ("g1-reference", "env.safety_weight=0,50,100", "env.bogus=1"),
    ("g1-dh", "filter.min_norm_weight=0.07,1", "filter.bogus=1"),
])
def test_reference_and_dh_grids_are_accepted_and_checked(task, good, bad, tmp_path,
                                                         monkeypatch):
    """The sweep takes any registered G1 task: a grid of the task's own traced hparams
    reaches training (stubbed here), one of a name it does not trace is refused."""
    from ressafe_jax import pipeline

    def reached(task_, members, *args, **kwargs):
        raise _Reached([m.label for m in members])

    monkeypatch.setattr(pipeline, "train_members", reached)
    root = ["--task", task, "--root", str(tmp_path), *TINY]
    with pytest.raises(_Reached) as got:
        sweep.main([*root, "--grid", good])
    assert len(got.value.args[0]) == len(good.partition("=")[2].split(","))
    with pytest.raises(ConfigError, match=f"{bad.partition('=')[0]}: not a traced"):
        sweep.main([*root, "--run", "bad", "--grid", bad])


def test_named_points_are_members_of_their_own(tmp_path, monkeypatch):
    """--point trains named points of several hparams (not a product), one member per
    point and seed; a point of an untraced name, a repeated name or --grid beside
    --point is refused."""
    from ressafe_jax import pipeline

    def reached(task_, members, *args, **kwargs):
        raise _Reached([(m.label, m.hparams) for m in members])

    monkeypatch.setattr(pipeline, "train_members", reached)
    root = ["--task", "g1-residual", "--root", str(tmp_path), *TINY, "--seeds", "0,1"]
    with pytest.raises(_Reached) as got:
        sweep.main([*root, "--point", "paper", "--point",
                    "motion filter.term/base_lin_vel=0 filter.term/base_lin_vel_motion=2.5 "
                    "env.payload_prob=0.5"])
    assert got.value.args[0] == [
        ("paper-s0", {}), ("paper-s1", {}),
        ("motion-s0", {"filter": {"term/base_lin_vel": 0.0, "term/base_lin_vel_motion": 2.5},
                       "env": {"payload_prob": 0.5}}),
        ("motion-s1", {"filter": {"term/base_lin_vel": 0.0, "term/base_lin_vel_motion": 2.5},
                       "env": {"payload_prob": 0.5}})]
    with pytest.raises(ConfigError, match="env.payload_prob: must be in"):
        sweep.main([*root, "--run", "b1", "--point", "p env.payload_prob=1.5"])
    with pytest.raises(ConfigError, match="--point"):
        sweep.main([*root, "--run", "b2", "--point", "p", "--point", "p"])
    with pytest.raises(ConfigError, match="--grid or --point"):
        sweep.main([*root, "--run", "b3", "--point", "p", "--grid",
                    "filter.min_norm_weight=1"])
