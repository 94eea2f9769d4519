"""Typed configuration: frozen dataclasses, built from dicts and `key=value` overrides.

Every config in the project is a frozen dataclass with the paper's defaults in
one place. `from_dict` rejects unknown keys and `override` parses command-line
`a.b=value` strings; both raise `ConfigError` naming the offending field. Float
fields (and float items of tuples) must be finite: a `nan` or `inf` typed on the
command line would otherwise train for hours on NaN rewards. `check_finite`,
`parse_float` and `float_arg` apply the same rule to numbers read outside a
dataclass (argparse options, sweep grids).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import types
import typing
from typing import Any, TypeVar

T = TypeVar("T")


class ConfigError(ValueError):
    """A config value or key is invalid; the message names the field."""


def check(condition: bool, field: str, message: str) -> None:
    """Raise `ConfigError` for `field` unless `condition` holds."""
    if not condition:
        raise ConfigError(f"{field}: {message}")


def check_finite(value: Any, field: str) -> float:
    """`value` as a float; `ConfigError` naming `field` for nan, inf, -inf or a non-number
    (a NaN weight or learning rate fails only much later, as a diverged run)."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{field}: expected a number, got {value!r}") from None
    if not math.isfinite(out):
        raise ConfigError(f"{field}: must be a finite number, got {out!r}")
    return out


def parse_float(text: Any, field: str, low: float | None = None,
                high: float | None = None) -> float:
    """A finite float from command-line text (or a number), within [low, high] where
    given; errors are `ConfigError`s naming `field` (e.g. "--time-limit")."""
    value = check_finite(text.strip() if isinstance(text, str) else text, field)
    if low is not None and value < low:
        raise ConfigError(f"{field}: must be >= {low:g}, got {value:g}")
    if high is not None and value > high:
        raise ConfigError(f"{field}: must be <= {high:g}, got {value:g}")
    return value


def float_arg(field: str, low: float | None = None, high: float | None = None):
    """`parse_float` as an argparse `type=`: argparse prints its message (after the
    option's name, which it adds itself) instead of a generic "invalid value"."""
    def parse(text: str) -> float:
        try:
            return parse_float(text, field, low, high)
        except ConfigError as err:
            raise argparse.ArgumentTypeError(str(err).removeprefix(f"{field}: ")) from None
    return parse


def _field_types(cls) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _is_dataclass_type(tp) -> bool:
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def _coerce(value: Any, tp: Any, field: str) -> Any:
    """Converts JSON/CLI values to the annotated type (tuples, nested dataclasses)."""
    origin = typing.get_origin(tp)
    if _is_dataclass_type(tp):
        if isinstance(value, tp):
            return value
        if not isinstance(value, dict):
            raise ConfigError(f"{field}: expected a mapping for {tp.__name__}, got {value!r}")
        return from_dict(tp, value, prefix=field + ".")
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return _coerce(value, args[0], field)
    if origin is tuple:
        if isinstance(value, str):
            value = [v for v in value.strip().strip("()[]").split(",") if v.strip()]
        args = typing.get_args(tp)
        item_tp = args[0] if args else Any
        return tuple(_coerce(v, item_tp, field) for v in value)
    if origin is dict or tp is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{field}: expected a mapping, got {value!r}")
        return dict(value)
    if tp is bool:
        if isinstance(value, str):
            low = value.lower()
            if low in ("1", "true", "yes", "on"):
                return True
            if low in ("0", "false", "no", "off"):
                return False
            raise ConfigError(f"{field}: expected a boolean, got {value!r}")
        return bool(value)
    if tp in (int, float):
        try:
            out = tp(value)
        except (TypeError, ValueError, OverflowError):  # int(inf): OverflowError
            raise ConfigError(f"{field}: expected {tp.__name__}, got {value!r}") from None
        if tp is int and isinstance(value, float) and out != value:
            raise ConfigError(f"{field}: expected an integer, got {value!r}")
        return check_finite(out, field) if tp is float else out
    if tp is str:
        return str(value)
    return value


def from_dict(cls: type[T], values: dict[str, Any], prefix: str = "") -> T:
    """Builds dataclass `cls` from `values`, rejecting unknown keys by name."""
    types_ = _field_types(cls)
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(values) - names)
    if unknown:
        raise ConfigError(
            f"{prefix}{unknown[0]}: unknown config key for {cls.__name__} "
            f"(known: {', '.join(sorted(names))})"
        )
    kwargs = {k: _coerce(v, types_[k], prefix + k) for k, v in values.items()}
    return cls(**kwargs)


def to_dict(cfg: Any) -> dict[str, Any]:
    """A JSON-ready dict of a (nested) config dataclass."""
    out = dataclasses.asdict(cfg)
    return json.loads(json.dumps(out))


def replace(cfg: T, **changes) -> T:
    """`dataclasses.replace` that re-runs validation and names unknown fields."""
    return override(cfg, {k: v for k, v in changes.items()})


def override(cfg: T, changes: dict[str, Any] | list[str]) -> T:
    """Applies `{"a.b": v}` or `["a.b=v", ...]` to a config, returning a new one."""
    if isinstance(changes, (list, tuple)):
        parsed = {}
        for item in changes:
            if "=" not in item:
                raise ConfigError(f"{item}: expected key=value")
            key, val = item.split("=", 1)
            parsed[key.strip()] = val.strip()
        changes = parsed
    values = to_dict(cfg)
    for dotted, val in changes.items():
        node = values
        parts = dotted.split(".")
        for i, part in enumerate(parts[:-1]):
            if part not in node or not isinstance(node[part], dict):
                raise ConfigError(f"{'.'.join(parts[: i + 1])}: unknown config key")
            node = node[part]
        if parts[-1] not in node:
            raise ConfigError(f"{dotted}: unknown config key for {type(cfg).__name__}")
        node[parts[-1]] = val
    return from_dict(type(cfg), values)


def override_in(namespace: str, cfg: T, changes: dict[str, Any] | list[str]) -> T:
    """`override` of the config behind a CLI namespace (`ppo.`, `env.`): its errors name
    the field as the user wrote it (`ppo.learning_rate: ...`)."""
    try:
        return override(cfg, changes)
    except ConfigError as err:
        text = str(err)
        raise ConfigError(text if text.startswith(f"{namespace}.")
                          else f"{namespace}.{text}") from None
