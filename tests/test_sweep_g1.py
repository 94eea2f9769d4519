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
                          ("env.randomization.payload_prob=0",  # a static key: the way to set it
                           r"not a traced.*positional override.*env.randomization.payload_prob=0$"),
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


def _sweep_row(point, seed, falls, err, norms=(1.0, 0.4), unloaded_falls=0.0, pushed=None):
    """A member's evaluation row: falls and E_pos-l (mm) with payload, E_pos-l without."""
    cond = lambda f, e, n: {"fall_rate_pct": f, "e_pos_l_mm_mean": e, "delta_norm_mean": n}
    row = {"label": f"{point}-s{seed} + ref", "member": f"{point}-s{seed}", "point": point,
           "seed": seed, "reference_index": 0, "payload": cond(falls, 40.0, norms[0]),
           "no_payload": cond(unloaded_falls, err, norms[1])}
    if pushed is not None:
        row["push_payload"], row["push_no_payload"] = cond(90, 40, 1), cond(pushed, 30, 1)
    return row


def test_points_over_seeds_and_the_default_picked_from_their_front():
    """Each point's seeds: mean, spread and the targets every seed meets beside the
    reference alone; the default is the front's point with the fewest loaded falls among
    those that do no harm unloaded, else the front's point with the fewest."""
    alone = {"label": "ref alone", "member": None, "reference_index": 0,
             "payload": {"fall_rate_pct": 90.0, "e_pos_l_mm_mean": 37.0},
             "no_payload": {"fall_rate_pct": 0.2, "e_pos_l_mm_mean": 18.0},
             "push_no_payload": {"fall_rate_pct": 48.0, "e_pos_l_mm_mean": 30.0}}
    rows = [_sweep_row("safe", 0, 2.0, 28.0), _sweep_row("safe", 1, 4.0, 30.0),  # tracks badly
            _sweep_row("kind", 0, 6.0, 21.0, pushed=20.0),  # no harm, the fewest such falls
            _sweep_row("kind", 1, 8.0, 22.0, pushed=30.0),
            _sweep_row("lazy", 0, 20.0, 19.0), _sweep_row("lazy", 1, 30.0, 19.5),
            _sweep_row("worse", 0, 9.0, 23.0), _sweep_row("worse", 1, 9.0, 23.0), alone]
    over = sweeps.seed_summary(rows)
    points = {p["point"]: p for p in over["points"]}
    assert points["safe"]["seeds"] == [0, 1]
    assert points["safe"]["payload.fall_rate_pct"] == {"per_seed": [2.0, 4.0], "mean": 3.0,
                                                       "std": 1.0}
    assert points["safe"]["targets"] == {
        "payload_falls_le_5pct": True, "payload_falls_mean_le_3pct": True,
        "minimal_intervention": True, "no_new_falls_no_payload": True,
        "tracking_kept_no_payload": False}  # 30 mm > 1.25 x 18 mm on seed 1
    kind = points["kind"]["targets"]
    assert kind["tracking_kept_no_payload"] and kind["no_new_falls_no_payload"]
    assert not kind["pushed_no_payload_half"]  # seed 1: 30 > 48 / 2
    assert not kind["payload_falls_le_5pct"] and "pushed_no_payload_half" not in points["lazy"][
        "targets"]
    default = over["default"]
    assert default["front"] == ["safe", "kind", "lazy"]  # "worse" is dominated by "kind"
    assert default["point"] == "kind" and default["does_no_harm"]
    assert not default["adoptable"]  # 7 % loaded falls: harmless but not safe enough
    assert "payload_falls_le_5pct" in default["missed"]
    unloaded = [dict(r, no_payload={**r["no_payload"], "fall_rate_pct": 5.0})
                if r["member"] else r for r in rows]  # every point topples unloaded robots
    fallback = sweeps.seed_summary(unloaded)["default"]
    assert fallback["point"] == "safe" and not fallback["does_no_harm"]
    assert not fallback["adoptable"]  # safe under payload, but it topples unloaded robots
    table = sweeps.points_markdown(over)
    assert "| kind | 0,1 | 7.00 ± 1.00 |" in table and "Default: **kind**" in table
    assert "Adoptable as a task's default: no, some seed misses payload_falls_le_5pct." in table
    safe_only = [r for r in rows if r["member"] is None or r["point"] == "safe"]
    tracked = [dict(r, no_payload={**r["no_payload"], "e_pos_l_mm_mean": 19.0})
               if r["member"] else r for r in safe_only]  # now within 1.25 x on both seeds
    assert sweeps.seed_summary(tracked)["default"]["adoptable"]
    assert sweeps.seed_summary([alone]) is None


def test_a_g1_sweep_writes_its_points_over_seeds(tmp_path):
    rows = [_sweep_row("a", 0, 2.0, 20.0), _sweep_row("a", 1, 3.0, 21.0)]
    sweeps.write(tmp_path, rows, {"grid": {}}, [], {"summary": {}})
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["seed_summary"]["default"]["point"] == "a"
    assert "| a | 0,1 | 2.50 ± 0.50 |" in (tmp_path / "points.md").read_text()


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
    # --replot makes pareto.png and points.md again from the folder's results.json,
    # training nothing and leaving results.json as it was.
    assert sweeps.pareto_target(members) == (5.0, 25.0)  # 1.25 x the reference's 20 mm
    assert sweeps.pareto_target(members[:1]) is None
    before = (run / "results.json").read_bytes()
    sweep.main(["--task", "g1-residual", "--root", str(tmp_path), "--run", "grid",
                "--replot", "--overlay", str(star / "evaluation.json")])
    assert (run / "pareto.png").stat().st_size > 10_000
    assert sorted(p.name for p in run.iterdir()) == ["pareto.png", "points.md", "results.json"]
    assert "Default: **m0**" in (run / "points.md").read_text()
    assert (run / "results.json").read_bytes() == before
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


def test_a_loaded_share_that_the_static_config_would_ignore_is_refused(tmp_path, monkeypatch):
    """Episodes draw the loaded share only where the static env.randomization.payload_prob
    is below 1: a traced env.payload_prob below 1 beside a static share of 1 would train
    every episode loaded, so it is refused before anything compiles, naming the field and
    the fix (2026-12-25: `--point 'push-only env.payload_prob=0'` trained with payloads),
    as is a payload mass with the payloads off; with the static share below 1, any traced
    share in [0, 1] trains."""
    from ressafe_jax import pipeline

    def reached(task_, members, *args, **kwargs):
        raise _Reached([(m.label, m.hparams) for m in members])

    monkeypatch.setattr(pipeline, "train_members", reached)
    argv = lambda run, *opts, env=(): ["--task", "g1-residual", "--root", str(tmp_path), *TINY,
                                       *env, "--seeds", "0", "--run", run, *opts]
    for args, env in ((["--point", "push-only env.payload_prob=0"], ()),
                      (["--grid", "env.payload_prob=0.5,1"], ()),
                      (["--grid", "filter.alive_bonus=1"], ["env.payload_prob=0.5"])):
        with pytest.raises(ConfigError, match=r"env.payload_prob: (0|0\.5) would be ignored"
                                              r".*env.randomization.payload_prob="):
            sweep.main(argv("refused", *args, env=env))
    with pytest.raises(ConfigError, match="env.payload_max_mass: 1 would be ignored: "
                                          "env.randomization.payload is off"):
        sweep.main(argv("unloaded", "--grid", "env.payload_max_mass=1,3",
                        env=["env.randomization.payload=false"]))
    with pytest.raises(_Reached) as got:
        sweep.main(argv("drawn", "--point", "push-only env.payload_prob=0", "--point",
                        "loaded env.payload_prob=1", env=["env.randomization.payload_prob=0.5"]))
    assert [h for _, h in got.value.args[0]] == [{"env": {"payload_prob": 0.0}},
                                                 {"env": {"payload_prob": 1.0}}]


def test_named_points_are_members_of_their_own(tmp_path, monkeypatch):
    """--point trains named points of several hparams (not a product), one member per
    point and seed; a point of an untraced name, a repeated name or --grid beside
    --point is refused."""
    from ressafe_jax import pipeline

    def reached(task_, members, *args, **kwargs):
        raise _Reached([(m.label, m.hparams) for m in members])

    monkeypatch.setattr(pipeline, "train_members", reached)
    root = ["--task", "g1-residual", "--root", str(tmp_path), *TINY,
            "env.randomization.payload_prob=0.5", "--seeds", "0,1"]  # the share drawn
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
