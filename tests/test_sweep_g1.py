"""`python -m ressafe_jax.sweep` on a G1 task: grid keys are checked by name before
anything compiles; results.json and pareto.png are written. (That a G1 grid trains as
one program and its member equals the run alone is tested in test_g1_filter.py, beside
the tiny run it compares with.)"""

from __future__ import annotations

import json

import pytest

from ressafe_jax import sweep
from ressafe_jax.config import ConfigError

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
    assert not any(tmp_path.iterdir())  # nothing compiled, nothing left behind


def test_pareto_and_results_are_written(tmp_path):
    cond = lambda fall, err: {"fall_rate_pct": fall, "e_pos_l_mm_mean": err}
    rows = [{"label": f"m{i} + ref", "member": f"m{i}", "payload": cond(f, e),
             "no_payload": cond(0.0, e)} for i, (f, e) in enumerate(((5, 40), (2, 50)))]
    rows.append({"label": "ref alone", "member": None, "payload": cond(80, 30),
                 "no_payload": cond(0, 20)})
    overlay = tmp_path / "overlay.json"
    overlay.write_text(json.dumps({"rows": [{"label": "Baseline*", "payload": cond(3, 85)}]}))
    sweep._write(tmp_path, rows, {"filter.min_norm_weight": [0.1, 1.0]}, [str(overlay)],
                 {"summary": {}})
    assert json.loads((tmp_path / "results.json").read_text())["rows"] == rows
    assert (tmp_path / "pareto.png").stat().st_size > 10_000
