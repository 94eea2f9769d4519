import json

import pytest

from ressafe_jax.cli import bench


@pytest.fixture
def no_benchmark(monkeypatch):
    """Fails a test whose arguments get as far as compiling a benchmark."""
    def refuse(*args, **kwargs):
        raise AssertionError("a benchmark ran: the arguments were not checked first")
    monkeypatch.setattr(bench, "bench_g1_env", refuse)


def _error(capsys, argv) -> str:
    with pytest.raises(SystemExit) as exc:
        bench.main(argv)
    assert exc.value.code not in (0, None)
    err = capsys.readouterr().err
    assert "error:" in err and "Traceback" not in err
    return err


@pytest.mark.parametrize("argv, named", [
    (["g1-env", "--envs", "abc"], "--envs"),
    (["g1-env", "--envs", "64,0"], "--envs"),
    (["g1-env", "--envs", "-8"], "--envs"),
    (["g1-env", "--envs", ","], "--envs"),
    (["g1-env", "--steps", "0"], "--steps"),
    (["g1-env", "--repeats", "0"], "--repeats"),
    (["g1-env", "not_a_field=3"], "not_a_field"),
    (["g1-env", "substeps=many"], "substeps"),
    (["g1-env", "no_equals_sign"], "no_equals_sign"),
])
def test_bad_arguments_are_errors_naming_the_flag(capsys, no_benchmark, argv, named):
    assert named in _error(capsys, argv)


def test_existing_out_is_refused_unless_overwrite(tmp_path, capsys, monkeypatch):
    out = tmp_path / "bench.json"
    out.write_text("earlier results")
    monkeypatch.setattr(bench, "bench_g1_env", lambda *a, **k: pytest.fail("benchmark ran"))
    assert str(out) in _error(capsys, ["g1-env", "--envs", "8", "--out", str(out)])
    assert out.read_text() == "earlier results"

    row = {"num_envs": 8, "steps": 2, "env_steps_per_s": 123.0, "compile_s": 1.0,
           "done_rate": 0.0}
    monkeypatch.setattr(bench, "bench_g1_env", lambda n, *a, **k: {**row, "num_envs": n})
    assert bench.main(["g1-env", "--envs", "8,16", "--steps", "2", "--no-raw",
                       "--out", str(out), "--overwrite"]) == 0
    written = json.loads(out.read_text())
    assert [r["num_envs"] for r in written["rows"]] == [8, 16]
