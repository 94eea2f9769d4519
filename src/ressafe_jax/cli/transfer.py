"""`python -m ressafe_jax.transfer POLICY [POLICY ...] [--model MJCF ...]`: sim-to-sim
transfer of tracking policies and safety filters, native MuJoCo on other models of the
G1 against MJX on the project's own (`workflows.transfer`).

    python -m ressafe_jax.transfer experiments/ressafe/residual-gpu-53M --episodes 100
    python -m ressafe_jax.transfer experiments/reference/baseline-m0 --model my_g1.xml

Each policy is evaluated as `evaluate` does (a filter around its references, each
reference alone beside it with --with-reference, on by default) in MJX on the project's
model, then in native MuJoCo on each --model (default: the project's model, which must
reproduce MJX episode by episode, and the shipped variant g1_mjcf/scene_variant.xml), on
the same episodes. Prints a table; --out writes transfer.json (a results file: one row per
policy, model and simulator, each native row with its pairing to MJX) and transfer.md.
"""

from __future__ import annotations

import argparse
import sys

from ressafe_jax import paths, results
from ressafe_jax.cli import add_output_arguments, exit_on_user_error, refuse_existing
from ressafe_jax.config import ConfigError
from ressafe_jax.evaluation.g1 import parse_conditions
from ressafe_jax.workflows.transfer import table, transfer


def _parser() -> argparse.ArgumentParser:
    shipped = [str(paths.g1_mjcf() / "scene.xml"), str(paths.g1_mjcf() / "scene_variant.xml")]
    parser = argparse.ArgumentParser(prog="python -m ressafe_jax.transfer", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("policies", nargs="+", help="policy folders, DIR or DIR@STEP")
    parser.add_argument("--model", nargs="+", default=shipped, metavar="MJCF",
                        help="G1 models for native MuJoCo (default: the project's and the "
                        "shipped variant)")
    parser.add_argument("--episodes", type=int, default=100, help="episodes per condition")
    parser.add_argument("--seed", type=int, default=12345)
    parser.add_argument("--conditions", default="payload,no_payload",
                        help="comma-separated evaluation conditions (evaluate's)")
    parser.add_argument("--reference", nargs="+", default=None, metavar="DIR[@STEP]",
                        help="filters: run around these tracking checkpoints")
    parser.add_argument("--without-reference", action="store_true",
                        help="filters: do not add each reference alone")
    add_output_arguments(parser, "transfer.json and transfer.md")
    return parser


def main(argv: list[str] | None = None) -> list[dict]:
    args = _parser().parse_args(argv)
    if args.episodes <= 0:
        raise ConfigError(f"--episodes: must be positive, got {args.episodes}")
    conditions = parse_conditions(args.conditions)
    refuse_existing(None if args.out is None else args.out / "transfer.json", args.overwrite)
    rows = transfer(args.policies, args.model, args.episodes, args.seed, conditions,
                    args.reference, not args.without_reference)
    text = table(rows, conditions)
    print(text)
    if args.out is not None:
        results.write(args.out / "transfer.json", rows, episodes=args.episodes,
                      seed=args.seed, models=args.model, argv=sys.argv[1:])
        (args.out / "transfer.md").write_text(text)
        print(f"[transfer] wrote {args.out}/transfer.json, transfer.md")
    return rows


def run() -> None:
    """Entry point (`ressafe-transfer`): an error the user can fix prints one line."""
    exit_on_user_error(main)


if __name__ == "__main__":
    run()
