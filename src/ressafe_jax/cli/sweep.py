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
reference's evaluation.json) and points.md (results.json's `seed_summary`): each
point over its seeds, mean ± spread and the targets every seed met beside the
reference alone, and the default picked from the front of the seed means (the
fewest loaded falls among the points that do no harm without payload:
`workflows.sweep.DEFAULT_RULE`), and whether that pick is adoptable as a task's
default (it does no harm and falls in <= 5 % of the loaded episodes on every seed).
`--replot` makes pareto.png (with other overlays) and points.md of an existing sweep
again from its results.json, without training. Without
--overlay, a G1 sweep overlays the committed Tables 1-2 points (DEFAULT_OVERLAY):

    python -m ressafe_jax.sweep --task g1-residual --root experiments/sweeps \\
        --run g1-lambda-payload-gpu-2.8M --replot
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import ressafe_jax.cli as cli
from ressafe_jax import paths
from ressafe_jax.config import ConfigError
from ressafe_jax.tasks import get_task, task_names
from ressafe_jax.workflows.sweep import (
    grid_members,
    member_rows,
    overlay_rows,
    parse_grid,
    parse_points,
    point_members,
    replot,
    write,
)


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
                        help="only make <root>/<run>/pareto.png (with --overlay) and "
                        "points.md again from its results.json, no training")
    return parser


def main(argv: list[str] | None = None) -> dict:
    argv = list(sys.argv[1:] if argv is None else argv)
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--task", default="cartpole-residual")
    spec = get_task(pre.parse_known_args(argv)[0].task)
    parser = build_parser(spec)
    parser.set_defaults(root=paths.output("sweeps"), run="sweep")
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
    design = {"grid": grid} if grid else {"points": points}
    out = cli.run_task(spec, args, members_fn=lambda o, seeds, task: members,
                       extra_config=design)
    rows = member_rows(out["rows"], out["members"])
    write(out["run_dir"], rows, design, overlays, out)
    return {**out, "rows": rows}


def run() -> None:
    """Entry point (`ressafe-sweep`): an error the user can fix prints one line."""
    cli.exit_on_user_error(main)


if __name__ == "__main__":
    run()
