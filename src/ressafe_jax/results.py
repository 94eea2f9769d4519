"""One results schema for training and evaluation, and the reader every consumer uses.

A results file (a run's results.json, `evaluate --out`'s results.json, a sweep's, a
reference's evaluation.json) is one JSON object:

  schema    "ressafe_jax.results"
  version   1
  rows      one row per evaluated policy: its "label", "kind" (the task that trained it),
            "policy" (its folder), "step", and per condition ("payload", "no_payload",
            "push_payload", "push_no_payload"; `evaluation.g1.summarize`) a dict with
            "episodes", "fall_rate_pct", "e_pos_l_mm_mean", ...
  ...       what made the rows: "summary" and "config" of a training run, "device",
            "episodes", "seed" ... of an evaluation, "grid" or "points" of a sweep

Every committed results file carries the schema; `read` refuses a file without it, of
another schema or of a newer version, naming the file. Writing is atomic (`write_json`).
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import jax
import numpy as np

from ressafe_jax.config import ConfigError

SCHEMA, VERSION = "ressafe_jax.results", 1


def write(path: str | Path, rows: list[dict], **fields) -> Path:
    """A results file of `rows` and the `fields` that made them, atomically."""
    write_json(Path(path), {"schema": SCHEMA, "version": VERSION, **fields, "rows": rows})
    return Path(path)


def read(path: str | Path) -> dict:
    """A results file, checked: this schema, a version up to VERSION and a list of rows.
    Anything else is a `ConfigError` naming the file."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except ValueError as err:
        raise ConfigError(f"{path}: not a JSON results file ({err})") from None
    if not isinstance(data, dict) or not isinstance(data.get("rows"), list):
        raise ConfigError(f"{path}: not a results file (no 'rows' list)")
    version = data.get("version")
    if data.get("schema") != SCHEMA or not isinstance(version, int) or version > VERSION:
        raise ConfigError(f"{path}: schema {data.get('schema')!r} version {version!r}, "
                          f"expected {SCHEMA!r} version <= {VERSION}")
    return data


def write_json(path: Path, data: Any) -> None:
    """Writes JSON atomically (a temp file, then a rename). NaN and inf are written as
    JSON's NaN / Infinity tokens (Python's json reads them back): a metric that is
    undefined, such as the rate of a run that trained no chunk, stays visible as such."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    text = json.dumps(data, indent=2, sort_keys=True, default=_json_default)
    text = _SCALAR_LIST.sub(_one_line, text)
    tmp.write_text(_SCALAR_DICT.sub(_one_line, text))
    tmp.replace(path)


# An indented JSON list of numbers, booleans or nulls (per-episode values), or an object
# of such values (a condition's statistics per motion): one line.
_SCALAR = r"(?:-?(?:\d[\d.eE+-]*|Infinity)|NaN|true|false|null)"
_SCALAR_LIST = re.compile(rf"\[\n\s*{_SCALAR}(?:,\n\s*{_SCALAR})*\n\s*\]")
_ITEM = rf'"[\w./ -]*": {_SCALAR}'  # a plain key (no escapes, quotes or commas)
_SCALAR_DICT = re.compile(rf"\{{\n\s*{_ITEM}(?:,\n\s*{_ITEM})*\n\s*\}}")


def _one_line(match: re.Match) -> str:
    text = match.group(0)
    items = ", ".join(item.strip() for item in text[1:-1].split(",\n"))
    return text[0] + items + text[-1]


def jsonable(data: Any) -> Any:
    """`data` as it reads back from JSON (arrays as lists, paths as strings)."""
    return json.loads(json.dumps(data, default=_json_default))


def _json_default(x):
    if isinstance(x, (np.ndarray, jax.Array)):
        return np.asarray(x).tolist()
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serialisable: {type(x)}")
