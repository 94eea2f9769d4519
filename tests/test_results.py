"""The one results schema: written atomically with its schema and version, read back by
every consumer; files without the schema, of other schemas, of newer versions and
without rows are refused naming the file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ressafe_jax import results
from ressafe_jax.config import ConfigError

ROW = {"label": "p", "kind": "g1-reference", "payload": {"fall_rate_pct": 1.0},
       "no_payload": {"fall_rate_pct": 0.0}}


def test_written_results_read_back_with_their_fields(tmp_path):
    path = results.write(tmp_path / "r" / "results.json", [ROW], seed=np.int64(3),
                         summary={"rate": np.float32(2.5), "steps": np.arange(2)})
    data = results.read(path)
    assert (data["schema"], data["version"]) == (results.SCHEMA, results.VERSION)
    assert data["rows"] == [ROW] and data["seed"] == 3
    assert data["summary"] == {"rate": 2.5, "steps": [0, 1]}
    assert not list(path.parent.glob("*.tmp"))


def test_lists_and_objects_of_numbers_take_one_line_and_read_back_the_same(tmp_path):
    """Per-episode values are written one list a line, and an object of numbers (a
    motion's statistics) one object a line (the files stay small enough to commit);
    everything else indented; what reads back is what was written."""
    data = {"episodes": {"fell": [True, False, None], "e_pos_l_mm": [12.5, -3e-05, 1e20]},
            "nested": [[1, 2], [3]], "labels": ["a", "b"], "empty": [],
            "odd": [float("inf"), -float("inf")],
            "per_motion": {"0": {"fall_rate_pct": 2.5, "steps_mean": -1e-07, "ok": True},
                           "1": {"fall_rate_pct": float("nan"), "term/base_lin_vel": None}},
            "mixed": {"a": 1, "b": "text"}, "odd keys": {'a "quoted", key': 1, "b": 2}}
    path = tmp_path / "x.json"
    results.write_json(path, data)
    text = path.read_text()
    assert '"fell": [true, false, null]' in text and '"e_pos_l_mm": [12.5, -3e-05, 1e+20]' in text
    assert '"labels": [\n' in text  # strings stay one a line
    assert '"0": {"fall_rate_pct": 2.5, "ok": true, "steps_mean": -1e-07}' in text
    assert '"1": {"fall_rate_pct": NaN, "term/base_lin_vel": null}' in text
    assert '"mixed": {\n' in text and '"odd keys": {\n' in text  # a string value, a key
    back = json.loads(text)
    assert np.isnan(back["per_motion"]["1"].pop("fall_rate_pct"))  # NaN != NaN: apart
    data["per_motion"]["1"].pop("fall_rate_pct")
    assert back == data


def test_files_without_the_schema_and_other_schemas_are_refused(tmp_path):
    for name, data in (("flat", {"fall_rate_pct_payload": 1.0}),
                       ("unversioned", {"rows": [ROW], "summary": {}}),
                       ("other", {"schema": "another", "rows": []}),
                       ("newer", {"schema": results.SCHEMA, "version": results.VERSION + 1,
                                  "rows": []})):
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps(data))
        with pytest.raises(ConfigError, match=f"{name}.json"):
            results.read(path)
    (tmp_path / "broken.json").write_text("{")
    with pytest.raises(ConfigError, match="broken.json: not a JSON"):
        results.read(tmp_path / "broken.json")


def test_every_committed_results_file_reads():
    """Every committed results.json and evaluation.json is a results file."""
    root = Path(__file__).resolve().parents[1] / "experiments"
    files = sorted(root.rglob("results.json")) + sorted(root.rglob("evaluation.json"))
    assert len(files) > 40
    for path in files:
        assert results.read(path)["rows"] is not None, path
