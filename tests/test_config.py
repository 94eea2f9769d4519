"""config: typed coercion of dict/CLI values, and finite-number checks for floats."""

from __future__ import annotations

import argparse
import dataclasses

import pytest

from ressafe_jax.config import (
    ConfigError,
    check_finite,
    float_arg,
    from_dict,
    override,
    parse_float,
)


@dataclasses.dataclass(frozen=True)
class Inner:
    learning_rate: float = 1e-3
    steps: int = 10


@dataclasses.dataclass(frozen=True)
class Outer:
    alive_bonus: float = 1.0
    limits: tuple[float, ...] = (0.1, 0.6)
    inner: Inner = Inner()
    scale: float | None = None


NON_FINITE = ("nan", "inf", "-inf", "NaN", "Infinity")


@pytest.mark.parametrize("text", NON_FINITE)
@pytest.mark.parametrize("key", ["alive_bonus", "inner.learning_rate", "limits", "scale"])
def test_non_finite_floats_are_refused_by_name(key, text):
    with pytest.raises(ConfigError, match=rf"^{key}: must be a finite number, got "):
        override(Outer(), [f"{key}={text}"])


def test_non_finite_tuple_item_and_python_floats_are_refused():
    with pytest.raises(ConfigError, match="^limits: must be a finite number, got inf"):
        override(Outer(), ["limits=0.1,inf"])
    with pytest.raises(ConfigError, match="^inner.learning_rate: must be a finite number, got nan"):
        from_dict(Outer, {"inner": {"learning_rate": float("nan")}})
    with pytest.raises(ConfigError, match="^alive_bonus: must be a finite number, got -inf"):
        override(Outer(), {"alive_bonus": float("-inf")})


def test_project_config_refuses_the_reported_values():
    from ressafe_jax.workflows.cartpole_demo import CartPoleDemoConfig
    for item, message in [("alive_bonus=nan", "alive_bonus: must be a finite number, got nan"),
                          ("min_norm_weight=inf", "min_norm_weight: must be a finite number"),
                          ("reference.learning_rate=inf",
                           "reference.learning_rate: must be a finite number, got inf")]:
        with pytest.raises(ConfigError, match=message):
            override(CartPoleDemoConfig(), [item])
    assert override(CartPoleDemoConfig(), ["reference.learning_rate=3e-4"]).reference \
        .learning_rate == 3e-4


def test_normal_values_still_parse():
    cfg = override(Outer(), ["alive_bonus=-2.5", "limits=(0.2, 1e-3)", "inner.learning_rate=3e-4",
                             "inner.steps=7", "scale=0"])
    assert cfg == Outer(alive_bonus=-2.5, limits=(0.2, 1e-3), inner=Inner(3e-4, 7), scale=0.0)
    assert from_dict(Outer, {"inner": {"steps": 4.0}}).inner.steps == 4


@pytest.mark.parametrize("value", ["1.5", 2.5, "x", "inf", "nan", float("inf")])
def test_ints_refuse_fractional_and_non_finite_values(value):
    with pytest.raises(ConfigError, match="^inner.steps: expected"):
        override(Outer(), {"inner.steps": value})


def test_check_finite_and_parse_float():
    assert check_finite(3, "x") == 3.0 and check_finite("1e-3", "x") == 1e-3
    for bad in (float("nan"), "inf", "-inf"):
        with pytest.raises(ConfigError, match="^--push-vmax: must be a finite number"):
            check_finite(bad, "--push-vmax")
    with pytest.raises(ConfigError, match="^--push-vmax: expected a number, got 'fast'"):
        check_finite("fast", "--push-vmax")
    assert parse_float(" 0.5 ", "--time-limit", low=0) == 0.5
    assert parse_float("1", "--time-limit", low=0, high=1) == 1.0
    with pytest.raises(ConfigError, match="^--time-limit: must be >= 0, got -1"):
        parse_float("-1", "--time-limit", low=0)
    with pytest.raises(ConfigError, match="^--time-limit: must be <= 10, got 11"):
        parse_float("11", "--time-limit", high=10)
    with pytest.raises(ConfigError, match="^--time-limit: must be a finite number, got inf"):
        parse_float("inf", "--time-limit", low=0)


def test_float_arg_reports_through_argparse(capsys):
    parser = argparse.ArgumentParser(prog="p", exit_on_error=True)
    parser.add_argument("--time-limit", type=float_arg("--time-limit", low=0))
    assert parser.parse_args(["--time-limit", "2.5"]).time_limit == 2.5
    with pytest.raises(SystemExit):
        parser.parse_args(["--time-limit", "nan"])
    assert "argument --time-limit: must be a finite number, got nan" in capsys.readouterr().err
