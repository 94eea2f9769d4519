"""Sweeps: a grid of traced hyperparameters (or named points of several) x seeds as the
members of one pipeline run, their rows, and the Pareto figure with the committed
single-policy points overlaid. `python -m ressafe_jax.sweep` (`cli/sweep.py`) is the
command line.

Grid keys are `<namespace>.<name>` of the task's traced hparams (ppo.<numeric PPOConfig
field>, env.<traced env param>, filter.<reward weight>); the pipeline refuses any other
key, naming it, before anything compiles.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

from ressafe_jax import results
from ressafe_jax.config import ConfigError
from ressafe_jax.plots import pareto_figure
from ressafe_jax.tasks.base import Member


def parse_grid(items: list[str]) -> dict[str, list[float]]:
    """["ns.name=v1,v2", ...] -> {"ns.name": [v1, v2]}; values finite numbers."""
    grid: dict[str, list[float]] = {}
    for item in items:
        key, sep, values = (x.strip() for x in item.partition("="))
        if not sep or "." not in key:
            raise ConfigError(f"--grid {item}: expected <namespace>.<name>=v1,v2,...")
        if key in grid:
            raise ConfigError(f"--grid {key}: given twice")
        try:
            grid[key] = [float(v) for v in values.split(",") if v.strip()]
        except ValueError:
            raise ConfigError(f"--grid {key}: values must be numbers, got {values!r}") from None
        if not grid[key]:
            raise ConfigError(f"--grid {key}: no values")
        bad = [v for v in grid[key] if not math.isfinite(v)]
        if bad:
            raise ConfigError(f"--grid {key}: values must be finite numbers, got {bad[0]}")
    return grid


def parse_points(items: list[str]) -> dict[str, dict[str, float]]:
    """["NAME ns.key=v ...", ...] -> {NAME: {"ns.key": v}}; names unique, values finite."""
    points: dict[str, dict[str, float]] = {}
    for item in items:
        name, *pairs = item.split()
        if name in points or "=" in name:
            raise ConfigError(f"--point {item!r}: starts with a new point's name, then "
                              "ns.key=value pairs")
        values = parse_grid(pairs) if pairs else {}
        if any(len(v) != 1 for v in values.values()):
            raise ConfigError(f"--point {name}: one value per key")
        points[name] = {k: v[0] for k, v in values.items()}
    return points


def grid_members(grid: dict[str, list[float]], seeds: list[int]) -> list[Member]:
    """Every grid point x seed; labels name the point, e.g. 'min_norm_weight=0.07-s0'."""
    names = list(grid)
    points = {}
    for values in itertools.product(*(grid[n] for n in names)):
        point = dict(zip(names, values))
        points[",".join(f"{k.partition('.')[2]}={v:g}" for k, v in point.items())] = point
    return point_members(points, seeds)


def point_members(points: dict[str, dict[str, float]], seeds: list[int]) -> list[Member]:
    """Every named point x seed, labelled '<name>-s<seed>'."""
    members = []
    for tag, point in points.items():
        hparams: dict[str, dict] = {}
        for key, value in point.items():
            ns, _, name = key.partition(".")
            hparams.setdefault(ns, {})[name] = value
        for seed in seeds:
            members.append(Member(label=f"{tag}-s{seed}", seed=seed, hparams=hparams,
                                  info={"grid": point, "point": tag}))
    return members


def load_overlay(path: Path) -> list[dict]:
    """The policies of one results file (`results.read`: a run's, `evaluate`'s, or a
    reference's evaluation.json) as pareto rows: a trained member labelled by its
    file's folder, a policy alone by its row's label."""
    path = Path(path)
    try:
        rows = results.read(path)["rows"]
    except ConfigError as err:
        raise ConfigError(f"--overlay {err}") from None
    folder = path.parent.name
    return [{**r, "label": folder if r.get("member") else r.get("label", folder)}
            for r in rows if "payload" in r and "no_payload" in r]


# The single-policy and ResSafe points of experiments/RESULTS.md (Tables 1-2), drawn on a G1
# sweep's pareto.png when --overlay is not given and the files exist (a clone has them).
DEFAULT_OVERLAY = ("experiments/reference/baseline_star-m0/evaluation.json",
                   "experiments/reference/safety50-m0/evaluation.json",
                   "experiments/reference/safety100-m0/evaluation.json",
                   "experiments/ressafe/residual-gpu-53M/results.json",
                   "experiments/ressafe/residual-gpu-51M-full-state/results.json")


def overlay_rows(paths: list[str] | None) -> list[dict]:
    """The rows of every --overlay file (None: the DEFAULT_OVERLAY files that exist), a
    label seen before dropped (the same reference alone beside several filters is
    drawn once)."""
    if paths is None:
        paths = [p for p in DEFAULT_OVERLAY if Path(p).is_file()]
    rows, seen = [], set()
    for path in paths:
        for row in load_overlay(path):
            if row["label"] not in seen:
                seen.add(row["label"])
                rows.append(row)
    return rows


def replot(run_dir: Path, overlay: list[str]) -> Path:
    """pareto.png of an existing sweep folder, redrawn from its results.json."""
    path = Path(run_dir) / "results.json"
    if not path.is_file():
        raise FileNotFoundError(f"--replot: no sweep results at {path}")
    rows = results.read(path)["rows"]
    return _draw_pareto(Path(run_dir), rows, overlay_rows(overlay))


def _draw_pareto(run_dir: Path, rows: list[dict], overlays: list[dict]) -> Path:
    """<run_dir>/pareto.png of the sweep's members (rows with a member) and overlays."""
    pareto_figure([r for r in rows if r.get("member")], overlays, run_dir / "pareto.png")
    return run_dir / "pareto.png"


def member_rows(rows: list[dict], members: list[Member]) -> list[dict]:
    """The task's rows, each with its member's grid values, label and point name."""
    by_member = {m.label: m for m in members}
    out = []
    for r in rows:
        m = by_member.get(r.get("member", r["label"]))
        point = {k.partition(".")[2]: v for k, v in m.info["grid"].items()} if m else {}
        out.append({**r, **point, "member": m.label if m else None,
                    "point": m.info["point"] if m else None})
    return out


def write(run_dir: Path, rows, design: dict, overlays: list[dict], out) -> None:
    """results.json (the grid or points, the rows and the run's summary) and, for G1
    rows, pareto.png."""
    results.write(run_dir / "results.json", rows, **design, summary=out["summary"])
    if rows and "payload" in rows[0]:
        print(f"[sweep] wrote {_draw_pareto(run_dir, rows, overlays)}")
