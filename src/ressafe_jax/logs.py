"""A run's training log: `metrics.jsonl` plus TensorBoard event files beside it.

`RunLog` takes one row (a dict) per training chunk, as `ppo.runner.Runner.train`
builds them, and

  - appends it to `<run_dir>/metrics.jsonl`, always. A run resumed from the
    checkpoint of chunk S redoes the chunks after S, so their old rows are
    dropped first (the file is rewritten atomically): every chunk appears once.
  - writes every numeric scalar of the row to TensorBoard (tensorboardX) at
    global step = the row's env steps: `loss/value`, ...; a nested dict flattens
    to `eval/<key>`; a per-member list (M vmapped runs) becomes one tag per
    member, `<label>/<metric>`. Without tensorboardX the run still trains and
    logs metrics.jsonl, after one warning.

View the curves with `tensorboard --logdir <run_dir or a folder above it>`.
"""

from __future__ import annotations

import json
import math
import os
import time
import warnings
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np

_TENSORBOARD_ERROR = None
try:  # TensorBoard is a convenience: a missing or broken tensorboardX (e.g. a protobuf it
    from tensorboardX import SummaryWriter  # cannot use) must not stop a training run
except Exception as err:  # noqa: BLE001
    SummaryWriter, _TENSORBOARD_ERROR = None, err

METRICS_FILE = "metrics.jsonl"


def read_rows(path: str | Path) -> list[dict]:
    """The rows of a metrics.jsonl file (missing file: none). A line that does not
    parse (a run killed mid-write) is an error naming the file and line."""
    path = Path(path)
    if not path.exists():
        return []
    rows = []
    for n, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError as err:
            raise ValueError(f"{path}:{n}: not a JSON row ({err})") from None
    return rows


def _rewrite(path: Path, rows: list[dict]) -> None:
    """Replaces the file by `rows` atomically: a crash leaves the old or the new file."""
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w") as f:
        f.writelines(json.dumps(r) + "\n" for r in rows)
        f.flush()
        os.fsync(f.fileno())
    tmp.replace(path)


def scalars(row: dict, member_labels: Sequence[str] | None = None) -> dict[str, float]:
    """The TensorBoard scalars of one row: {tag: value}. Numbers keep their key
    (nested dicts joined with "/"); a list holds one value per member and becomes
    `<member label>/<key>` (labels default to the member indices); a member's own
    vector adds `/<index>`. Strings, None and other non-numbers are left out."""
    out: dict[str, float] = {}
    for key, value in _flatten(row):
        arr = _numeric(value)
        if arr is None:
            continue
        if arr.ndim == 0:
            out[key] = float(arr)
            continue
        for i, member in enumerate(arr):
            name = f"{_label(member_labels, i)}/{key}"
            if member.ndim == 0:
                out[name] = float(member)
            else:
                out.update({f"{name}/{j}": float(x) for j, x in enumerate(member.ravel())})
    return out


def _flatten(tree: dict, prefix: str = "") -> Iterator[tuple[str, object]]:
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            yield from _flatten(value, name + "/")
        else:
            yield name, value


def _numeric(value) -> np.ndarray | None:
    """`value` as a float array, or None when it is not (lists of) numbers."""
    try:
        arr = np.asarray(value)
    except ValueError:  # ragged lists
        return None
    if arr.dtype.kind not in "biuf" or arr.size == 0:
        return None
    return arr.astype(np.float64)


def _label(member_labels: Sequence[str] | None, i: int) -> str:
    if member_labels is not None and i < len(member_labels):
        return str(member_labels[i])
    return str(i)


def _summary_writer(run_dir: Path, purge_step: int | None):
    """A tensorboardX writer, or None (with one warning) when it cannot be imported."""
    if SummaryWriter is None:
        warnings.warn(f"TensorBoard logging off for {run_dir}: tensorboardX is not "
                      f"importable ({_TENSORBOARD_ERROR}); metrics.jsonl is still written",
                      stacklevel=3)
        return None
    # tensorboardX names the file by the second it opens; a nanosecond suffix keeps a
    # writer opened in the same second (a quick resume) from truncating the last one's
    # file, and keeps the files in order (TensorBoard reads them sorted by name).
    return SummaryWriter(logdir=str(run_dir), purge_step=purge_step, flush_secs=30,
                         filename_suffix=f".{time.time_ns()}")


class RunLog:
    """metrics.jsonl and TensorBoard events of one run (see the module docstring).

    resume_chunk: the chunk the run continues from, whose checkpoint it restored
      (0: a fresh run). Rows with a larger "chunk" are dropped from metrics.jsonl,
      and TensorBoard hides the old events after that chunk's env steps. None
      keeps the file as it is and only appends.
    member_labels: names of the vmapped members, for the per-member tags.
    """

    def __init__(self, run_dir: str | Path, resume_chunk: int | None = None,
                 member_labels: Sequence[str] | None = None):
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.path = self.run_dir / METRICS_FILE
        self.member_labels = list(member_labels) if member_labels is not None else None
        purge_step = None
        if resume_chunk is not None:
            kept = self._truncate(resume_chunk)
            # Events at or after this step are the redone chunks' old ones.
            purge_step = int(math.floor(kept[-1]["env_steps"])) + 1 if kept else 0
        self._file = self.path.open("a")
        self._writer = _summary_writer(self.run_dir, purge_step)

    def _truncate(self, resume_chunk: int) -> list[dict]:
        """Drops the rows after `resume_chunk` (rewriting only when some go)."""
        rows = read_rows(self.path)
        for n, r in enumerate(rows, start=1):
            if "chunk" not in r:
                raise ValueError(f"{self.path}: row {n} has no 'chunk' field")
        kept = [r for r in rows if r["chunk"] <= resume_chunk]
        if len(kept) < len(rows):
            _rewrite(self.path, kept)
        return kept

    def write(self, row: dict) -> None:
        """Appends the row to metrics.jsonl and its scalars to TensorBoard, flushed:
        a run cut off after this chunk keeps it."""
        for field in ("chunk", "env_steps"):  # what resume and TensorBoard go by
            if field not in row:
                raise ValueError(f"{self.path}: row has no {field!r} field")
        self._file.write(json.dumps(row) + "\n")
        self._file.flush()
        if self._writer is not None:
            step = int(row["env_steps"])
            for tag, value in scalars(row, self.member_labels).items():
                self._writer.add_scalar(tag, value, global_step=step)
            self._writer.flush()

    def close(self) -> None:
        self._file.close()
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self) -> RunLog:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
