"""`python -m ressafe_jax.sweep`: a grid of traced hyperparameters x seeds of any
registered task, trained as one compiled program.

    python -m ressafe_jax.sweep --task g1-residual \\
        --grid filter.min_norm_weight=0.01,0.07,0.3,1 --grid env.payload_max_mass=0,1.5,3 \\
        --seeds 0,1 --preset gpu --time-limit 450
    python -m ressafe_jax.sweep --task cartpole-residual --reference RUN/policies/s0 \\
        --grid filter.min_norm_weight=0.1,1,5

`--point "NAME ns.key=v ns.key=v ..."` (repeatable) names a point of its own instead
of a product, for a study of variants that differ in several hparams at once:

    python -m ressafe_jax.sweep --task g1-residual --seeds 0 \
        --point "paper" --point "motion filter.term/base_lin_vel=0 ..."

Every grid point x seed is one member: all members train as one vmapped
program (`jit(vmap(train_chunk))`, one compile) on an accelerator, in sequence
inside one program on the CPU, each with its own randomisation and curriculum.
Grid keys are `<namespace>.<name>` of the task's traced hparams (ppo.<numeric
PPOConfig field>, env.<traced env param>, filter.<reward weight>); any other key
is refused, naming it, before anything compiles. Every other option is the
trainers' (`python -m ressafe_jax.train --task NAME -h`), warm starts and
--time-limit included, so long grids chain across calls (--init-from the
previous sweep's folder: members keep their labels).

Writes <root>/<run>/: the pipeline's run folder (policies/, train/, config.json),
results.json (one row per member: its grid values, seed and evaluation),
results.md and, for G1 tasks, pareto.png (E_pos-l against fall rate under
payload, the Pareto front drawn, the single-policy points overlaid where
--overlay names their results: `evaluate`'s or a run's results.json, or a
reference's evaluation.json). `--replot` redraws pareto.png of an existing sweep
(<root>/<run>/results.json) with other overlays, without training. Without
--overlay, a G1 sweep overlays the committed Tables 1-2 points (DEFAULT_OVERLAY):

    python -m ressafe_jax.sweep --task g1-residual --root experiments/sweeps \\
        --run g1-lambda-payload-gpu-2.8M --replot
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from pathlib import Path

from ressafe_jax import cli
from ressafe_jax.config import ConfigError
from ressafe_jax.ppo import checkpoint
from ressafe_jax.tasks import get_task, task_names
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


def build_parser(spec) -> argparse.ArgumentParser:
    parser = cli.build_parser(spec, "python -m ressafe_jax.sweep")
    parser.description = __doc__
    parser.add_argument("--grid", action="append", default=[], metavar="NS.NAME=V1,V2",
                        help="a traced hparam and its values (repeatable; the product is "
                        "trained)")
    parser.add_argument("--point", action="append", default=[], metavar='"NAME NS.KEY=V ..."',
                        help="a named point of several hparams (repeatable; instead of "
                        "--grid)")
    parser.add_argument("--overlay", nargs="*", default=None, metavar="RESULTS_JSON",
                        help="results files whose policies pareto.png overlays (default: "
                        "those of DEFAULT_OVERLAY that exist: Baseline*, Safety(w), "
                        "ResSafe; `--overlay` alone: none)")
    parser.add_argument("--replot", action="store_true",
                        help="only redraw <root>/<run>/pareto.png from its results.json "
                        "(with --overlay), no training")
    return parser


def load_overlay(path: Path) -> list[dict]:
    """The policies of one results file as pareto rows ({"label", "payload",
    "no_payload"}): a run's or `evaluate`'s results.json ({"rows": [...]}; a trained
    member labelled by the folder, a reference alone by its row's label), or a
    reference's evaluation.json (flat `e_pos_l_mm_<condition>` /
    `fall_rate_pct_<condition>`, labelled by the folder)."""
    path = Path(path)
    data = json.loads(path.read_text())
    folder = path.parent.name
    if isinstance(data, dict) and isinstance(data.get("rows"), list):
        # A trained member is named by its folder; a reference alone by its own label.
        return [{**r, "label": folder if r.get("member") else r.get("label", folder)}
                for r in data["rows"] if "payload" in r]
    conditions = ("payload", "no_payload")
    if isinstance(data, dict) and all(f"fall_rate_pct_{c}" in data for c in conditions):
        return [{"label": folder, **{c: {"fall_rate_pct": data[f"fall_rate_pct_{c}"],
                                         "e_pos_l_mm_mean": data[f"e_pos_l_mm_{c}"]}
                                     for c in conditions}}]
    raise ConfigError(f"--overlay {path}: neither a results.json with 'rows' nor a "
                      "reference's evaluation.json (fall_rate_pct_payload, ...)")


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
    results = Path(run_dir) / "results.json"
    if not results.is_file():
        raise FileNotFoundError(f"--replot: no sweep results at {results}")
    rows = json.loads(results.read_text())["rows"]
    return _draw_pareto(Path(run_dir), rows, overlay_rows(overlay))


def _draw_pareto(run_dir: Path, rows: list[dict], overlays: list[dict]) -> Path:
    """<run_dir>/pareto.png of the sweep's members (rows with a member) and overlays."""
    from ressafe_jax.plots import pareto_figure
    pareto_figure([r for r in rows if r.get("member")], overlays, run_dir / "pareto.png")
    return run_dir / "pareto.png"


def main(argv: list[str] | None = None) -> dict:
    argv = list(sys.argv[1:] if argv is None else argv)
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--task", default="cartpole-residual")
    spec = get_task(pre.parse_known_args(argv)[0].task)
    parser = build_parser(spec)
    parser.set_defaults(root=Path("experiments/sweeps"), run="sweep")
    args = parser.parse_args(argv)
    if args.replot:
        print(f"[sweep] wrote {replot(Path(args.root) / args.run, args.overlay)}")
        return {"run_dir": Path(args.root) / args.run}
    grid, points = parse_grid(args.grid), parse_points(args.point)
    overlays = overlay_rows(args.overlay)  # read before anything compiles
    if bool(grid) == bool(points):
        raise ConfigError(f"--grid or --point: give one of them, e.g. --grid "
                          f"<namespace>.<name>=v1,v2 (task {spec.name}; `--task` one of "
                          f"{', '.join(task_names())})")
    seeds = cli.parse_seeds(args.seeds)
    members = grid_members(grid, seeds) if grid else point_members(points, seeds)
    out = cli.run(spec, args, members_fn=lambda a, task: members,
                  extra_config={"grid": grid} if grid else {"points": points})
    by_member = {m.label: m for m in out["members"]}
    rows = []
    for r in out["rows"]:  # the task's rows, with each member's grid values
        m = by_member.get(r.get("member", r["label"]))
        point = {k.partition(".")[2]: v for k, v in m.info["grid"].items()} if m else {}
        rows.append({**r, **point, "member": m.label if m else None,
                     "point": m.info["point"] if m else None})
    _write(out["run_dir"], rows, {"grid": grid} if grid else {"points": points}, overlays, out)
    return {**out, "rows": rows}


def _write(run_dir: Path, rows, design: dict, overlays: list[dict], out) -> None:
    from ressafe_jax.pipeline import write_json
    write_json(run_dir / "results.json", {**design, "rows": rows, "summary": out["summary"]})
    if rows and "payload" in rows[0]:
        print(f"[sweep] wrote {_draw_pareto(run_dir, rows, overlays)}")


if __name__ == "__main__":
    try:
        main()
    except (ConfigError, FileNotFoundError, FileExistsError, checkpoint.CheckpointError) as err:
        sys.exit(f"error: {err}")
