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

import numpy as np

from ressafe_jax import results
from ressafe_jax.config import ConfigError
from ressafe_jax.plots import pareto_figure, pareto_front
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
    """pareto.png and points.md of an existing sweep folder, made again from its
    results.json's rows (which stay as they are)."""
    path = Path(run_dir) / "results.json"
    if not path.is_file():
        raise FileNotFoundError(f"--replot: no sweep results at {path}")
    rows = results.read(path)["rows"]
    over_seeds = seed_summary(rows)
    if over_seeds:
        _write_points(Path(run_dir), over_seeds)
    return _draw_pareto(Path(run_dir), rows, overlay_rows(overlay))


def _write_points(run_dir: Path, over_seeds: dict) -> Path:
    """<run_dir>/points.md of the points over their seeds (`points_markdown`)."""
    (run_dir / "points.md").write_text(points_markdown(over_seeds))
    return run_dir / "points.md"


def _draw_pareto(run_dir: Path, rows: list[dict], overlays: list[dict]) -> Path:
    """<run_dir>/pareto.png of the sweep's members (rows with a member) and overlays, with
    the target region beside the first reference alone evaluated with them
    (`pareto_target`)."""
    pareto_figure([r for r in rows if r.get("member")], overlays, run_dir / "pareto.png",
                  target=pareto_target(rows))
    return run_dir / "pareto.png"


# Issue 50's targets on the two axes of pareto.png (`seed_targets` holds them all).
PAYLOAD_FALLS_MAX_PCT, TRACKING_MAX_RATIO = 5.0, 1.25


def pareto_target(rows: list[dict]) -> tuple[float, float] | None:
    """(the most loaded falls, the most unloaded E_pos-l) a point may have to meet both
    axes' targets, beside the first reference-alone row; None without one."""
    alone = [r for r in rows if r.get("member") is None and "no_payload" in r]
    if not alone:
        return None
    return PAYLOAD_FALLS_MAX_PCT, TRACKING_MAX_RATIO * alone[0]["no_payload"]["e_pos_l_mm_mean"]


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
    """results.json (the grid or points, the rows, the run's summary and, for G1 rows,
    the points over seeds with the default picked from them) and, for G1 rows,
    pareto.png and points.md."""
    g1 = bool(rows) and "payload" in rows[0]
    over_seeds = seed_summary(rows) if g1 else None
    extra = {"seed_summary": over_seeds} if over_seeds else {}
    results.write(run_dir / "results.json", rows, **design, summary=out["summary"], **extra)
    if g1:
        print(f"[sweep] wrote {_draw_pareto(run_dir, rows, overlays)}")
    if over_seeds:
        print(f"[sweep] wrote {_write_points(run_dir, over_seeds)}")


# What a point is summarised by over its seeds: (condition, metric) of evaluate's rows.
SEED_METRICS = (("payload", "fall_rate_pct"), ("no_payload", "fall_rate_pct"),
                ("push_payload", "fall_rate_pct"), ("push_no_payload", "fall_rate_pct"),
                ("payload", "e_pos_l_mm_mean"), ("no_payload", "e_pos_l_mm_mean"),
                ("payload", "delta_norm_mean"), ("no_payload", "delta_norm_mean"))


def seed_targets(row: dict, alone: dict | None) -> dict[str, bool]:
    """Issue 50's targets for one seed's row, beside the reference alone on the same
    episodes (`alone`; None: only the targets that need no reference)."""
    falls = lambda r, c: r[c]["fall_rate_pct"]
    targets = {"payload_falls_le_5pct": falls(row, "payload") <= PAYLOAD_FALLS_MAX_PCT}
    norms = [row[c].get("delta_norm_mean") for c in ("payload", "no_payload")]
    if None not in norms:
        targets["minimal_intervention"] = norms[1] <= 0.5 * norms[0]
    if alone is not None:
        targets["no_new_falls_no_payload"] = (falls(row, "no_payload")
                                              <= falls(alone, "no_payload") + 0.5)
        targets["tracking_kept_no_payload"] = (row["no_payload"]["e_pos_l_mm_mean"]
                                               <= TRACKING_MAX_RATIO
                                               * alone["no_payload"]["e_pos_l_mm_mean"])
        if "push_no_payload" in row and "push_no_payload" in alone:
            targets["pushed_no_payload_half"] = (falls(row, "push_no_payload")
                                                 <= 0.5 * falls(alone, "push_no_payload"))
    return targets


def _alone_for(row: dict, rows: list[dict]) -> dict | None:
    """The reference-alone row evaluated beside `row` (the same reference), if any."""
    alone = [r for r in rows if r.get("member") is None
             and r.get("reference_index") == row.get("reference_index")]
    return alone[0] if alone else None


def seed_summary(rows: list[dict]) -> dict | None:
    """The sweep's points over their seeds (`point_over_seeds`), then the default picked
    from them (`pick_default`). None when no row is a member's."""
    by_point: dict[str, list[dict]] = {}
    for r in rows:
        if r.get("member"):
            by_point.setdefault(r.get("point") or r["member"], []).append(r)
    if not by_point:
        return None
    points = [point_over_seeds(name, members, rows) for name, members in by_point.items()]
    return {"points": points, "default": pick_default(points)}


def point_over_seeds(name: str, members: list[dict], rows: list[dict]) -> dict:
    """One point's seeds: every SEED_METRICS value per seed, its mean and spread
    (population std), and each target met by every seed (and the loaded falls' mean
    <= 3 %), each seed beside the reference alone evaluated with it."""
    members = sorted(members, key=lambda r: r.get("seed", 0))
    entry = {"point": name, "grid": members[0].get("grid"),
             "seeds": [r.get("seed") for r in members]}
    for condition, metric in SEED_METRICS:
        if all(metric in r.get(condition, {}) for r in members):
            values = [float(r[condition][metric]) for r in members]
            entry[f"{condition}.{metric}"] = {"per_seed": values, "mean": float(np.mean(values)),
                                              "std": float(np.std(values))}
    each = [seed_targets(r, _alone_for(r, rows)) for r in members]
    entry["targets"] = {k: all(t.get(k, False) for t in each) for k in each[0]}
    entry["targets"]["payload_falls_mean_le_3pct"] = entry["payload.fall_rate_pct"]["mean"] <= 3
    return entry


# Where the reference alone is safe, the filter must do no harm; under it, save the most.
NO_HARM = ("no_new_falls_no_payload", "tracking_kept_no_payload")
DEFAULT_RULE = ("the point on the front of the seed means (falls with payload against E_pos-l "
                "without payload) with the fewest mean falls with payload among those that do "
                "no harm without payload on every seed (no new falls, tracking within 1.25 x "
                "the reference's); if none does, the front's point with the fewest")
# A pick is adoptable as a task's default only if it does no harm and keeps the loaded
# falls within the paper's 5 % on every seed: a front of unsafe points yields none.
ADOPTABLE = NO_HARM + ("payload_falls_le_5pct",)


def pick_default(points: list[dict]) -> dict:
    """The default point by DEFAULT_RULE, with the targets it meets and misses."""
    xy = np.array([[p["payload.fall_rate_pct"]["mean"], p["no_payload.e_pos_l_mm_mean"]["mean"]]
                   for p in points], float)
    front = [points[i] for i in pareto_front(xy)]
    harmless = [p for p in front if all(p["targets"].get(k, False) for k in NO_HARM)]
    best = min(harmless or front, key=lambda p: p["payload.fall_rate_pct"]["mean"])
    return {"point": best["point"], "rule": DEFAULT_RULE, "does_no_harm": bool(harmless),
            "adoptable": all(best["targets"].get(k, False) for k in ADOPTABLE),
            "front": [p["point"] for p in front],
            "met": sorted(k for k, v in best["targets"].items() if v),
            "missed": sorted(k for k, v in best["targets"].items() if not v)}


def points_markdown(over_seeds: dict) -> str:
    """points.md: one row per point, the seed mean ± spread of each metric and the
    targets every seed met, then the default and why."""
    points = over_seeds["points"]
    metrics = [m for m in (f"{c}.{k}" for c, k in SEED_METRICS) if all(m in p for p in points)]
    lines = ["| point | seeds | " + " | ".join(metrics) + " | targets met |",
             "| --- " * (len(metrics) + 3) + "|"]
    for p in points:
        cells = [f"{p[m]['mean']:.2f} ± {p[m]['std']:.2f}" for m in metrics]
        met = sum(p["targets"].values())
        lines.append(f"| {p['point']} | {','.join(map(str, p['seeds']))} | "
                     + " | ".join(cells) + f" | {met} of {len(p['targets'])} |")
    default = over_seeds["default"]
    lines += ["", f"Default: **{default['point']}** ({default['rule']}); the front: "
              f"{', '.join(default['front'])}. Met: {', '.join(default['met']) or 'none'}; "
              f"missed: {', '.join(default['missed']) or 'none'}.", "",
              "Adoptable as a task's default: " + ("yes." if default.get("adoptable") else
              "no, some seed misses " + ", ".join(k for k in ADOPTABLE
                                                   if k not in default["met"]) + "."), ""]
    return "\n".join(lines)
