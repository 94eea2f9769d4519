"""`python -m ressafe_jax.generalisation`: generalisation across reference checkpoints
(the paper's Fig. 4), on the 16 general tracking checkpoints of experiments/reference/
general (split 8 train / 8 test by `policies.split`).

    python -m ressafe_jax.generalisation --preset gpu --time-limit 420 --run fig4
    python -m ressafe_jax.generalisation --kinds residual --run fig4 --resume ...
    python -m ressafe_jax.generalisation --kinds dh --run fig4 ...   # beside a finished residual
    python -m ressafe_jax.generalisation --kinds residual --eval-episodes 1000 \
        --reevaluate experiments/generalisation/fig4-gpu-51M-train --run fig4-e1000  # no training
    python -m ressafe_jax.generalisation --reevaluate RUN_DIR --kinds residual \
        --eval-episodes 1000 --eval-conditions payload,no_payload --rows-from EVAL_DIR \
        --run fig4-e1000   # the rows of `evaluate RUN_DIR/residual/policies/* --out EVAL_DIR`

Per filter kind (the residual, `g1-residual`, and DH, `g1-dh`), one pipeline run
of two members around all 16 checkpoints stacked in one `ReferencePolicy`:

  single   trained with one checkpoint (--single: a train checkpoint's index)
  multi    trained with the 8 train checkpoints, one drawn per episode

(`filter.reference_mask`: which checkpoints a member's episodes draw). Both are
then evaluated around every one of the 16 checkpoints, with and without payload
(the pipeline's evaluation: full clips from frame 0, pushes off, --eval-episodes
per checkpoint and condition), beside each checkpoint alone on the same
episodes (same keys for every filter and checkpoint: the comparison is paired).
A kind not in --kinds whose run folder is already finished (its results.json, the
same checkpoints and evaluation episodes) joins fig4.json: the kinds can be trained in
separate calls. Writes <root>/<run>/{residual,dh}/ (the pipeline's run folders), fig4.json
(fall rate per checkpoint, filter and condition; the means the targets are
stated in) and fig4.png: (a) the single-checkpoint filters on all checkpoints,
the one they trained with marked; (b) the multi-checkpoint filters on the
train and the unseen test checkpoints.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import ressafe_jax.cli as cli
from ressafe_jax import paths
from ressafe_jax.config import ConfigError
from ressafe_jax.evaluation.g1 import parse_conditions
from ressafe_jax.tasks import get_task
from ressafe_jax.tasks.base import Member
from ressafe_jax.workflows.generalisation import (
    GENERAL,
    check_paired,
    finished_kind,
    members,
    reevaluate,
    references,
    write_summary,
)


def build_parser() -> argparse.ArgumentParser:
    # g1-dh's flags: the residual's, and the DH kind's plane
    parser = cli.build_parser(get_task("g1-dh"), "python -m ressafe_jax.generalisation")
    parser.description = __doc__
    parser.add_argument("--kinds", default="residual,dh", help="filters to train: residual,dh")
    parser.add_argument("--single", type=int, default=0,
                        help="the train checkpoint (index) the single-checkpoint filters use")
    parser.add_argument("--reevaluate", type=Path, default=None, metavar="RUN_DIR",
                        help="train nothing: evaluate the --kinds of a finished run folder "
                             "again (e.g. with more --eval-episodes) into --root/--run")
    parser.add_argument("--rows-from", type=Path, nargs="+", default=None, metavar="EVAL_DIR",
                        help="with --reevaluate: take the rows of `evaluate --out EVAL_DIR` "
                             "of the run's exports (around the 16 checkpoints, "
                             "--with-reference, --seed 12345) instead of evaluating again; "
                             "several folders may split them (the checkpoints alone from "
                             "another kind's evaluation)")
    parser.add_argument("--general", type=Path, default=GENERAL,
                        help="the folder of general tracking checkpoints")
    parser.set_defaults(root=paths.output("generalisation"), run="fig4")
    return parser


def main(argv: list[str] | None = None) -> dict:
    args = build_parser().parse_args(argv)
    if args.reference:
        raise ConfigError("--reference: the experiment uses the --general checkpoints")
    kinds = [k.strip() for k in args.kinds.split(",") if k.strip()]
    bad = [k for k in kinds if k not in ("residual", "dh")]
    if bad or not kinds:
        raise ConfigError(f"--kinds: residual and/or dh, got {args.kinds!r}")
    if args.rows_from is not None and args.reevaluate is None:
        raise ConfigError("--rows-from: only with --reevaluate RUN_DIR")
    specs, train, test = references(args.general)
    seed = cli.parse_seeds(args.seeds)[0]
    pair = members(len(specs), train, args.single, seed)  # checks --single up front
    folder = Path(args.root) / args.run
    finished = {k: finished_kind(folder / k, specs, args.eval_episodes)
                for k in ("residual", "dh") if k not in kinds}
    if args.reevaluate is not None:
        if not args.eval_episodes:
            raise ConfigError("--eval-episodes: --reevaluate needs a number of episodes")
        conditions = parse_conditions(args.eval_conditions, "--eval-conditions")
        rows = {kind: reevaluate(args.reevaluate, kind, specs, args.eval_episodes, folder,
                                 conditions, args.rows_from)
                for kind in kinds}
    else:
        rows = {kind: _train_kind(kind, args, specs, folder, pair, finished) for kind in kinds}
    rows.update({k: v["rows"] for k, v in finished.items() if v is not None})
    if all(rows.values()):
        summary = write_summary(folder, rows, specs, train, test)
        print(json.dumps(summary["mean_unseen_test_pct"], indent=1))
    return rows


def _train_kind(kind: str, args, specs: list[str], folder: Path, pair: list[Member],
                finished: dict) -> list[dict]:
    """One kind's pipeline run (folder/kind) around all `specs`; its evaluation rows."""
    sub = argparse.Namespace(**vars(args))
    sub.reference, sub.root, sub.run, sub.task = specs, folder, kind, f"g1-{kind}"
    out = cli.run_task(get_task(f"g1-{kind}"), sub, members_fn=lambda o, seeds, t: pair)
    if out["rows"]:
        episodes = json.loads((Path(out["run_dir"]) / "config.json").read_text())["eval_episodes"]
        for prior in filter(None, finished.values()):
            check_paired(prior, episodes)
    return out["rows"]



def run() -> None:
    """Entry point (`ressafe-generalisation`): an error the user can fix prints one line."""
    cli.exit_on_user_error(main)


if __name__ == "__main__":
    run()
