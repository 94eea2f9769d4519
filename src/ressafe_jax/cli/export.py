"""`python -m ressafe_jax.export POLICY_DIR [--step N] --out policy.onnx|policy.npz`

Exports a trained policy for deployment (`deploy.export`: the formats and the
computation they hold). With `--pair` a residual filter is exported together with its
reference as one graph from the two observations to the applied action:

    python -m ressafe_jax.export experiments/ressafe/residual-gpu-53M --pair --out filter.onnx

An existing --out file is never replaced unless --overwrite is given.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ressafe_jax.cli import exit_on_user_error
from ressafe_jax.deploy.export import ExportError, export


def main(argv: list[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(prog="python -m ressafe_jax.export", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("policy_dir", type=Path, help="policy folder (holds checkpoints/)")
    parser.add_argument("--step", type=int, default=None, help="checkpoint step (default newest)")
    parser.add_argument("--out", type=Path, required=True, help="policy.onnx or policy.npz")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    parser.add_argument("--pair", action="store_true",
                        help="a residual filter with its reference: a_applied from both "
                        "observations")
    parser.add_argument("--reference", default=None, metavar="DIR[@STEP]",
                        help="with --pair: the reference (default: the filter's own)")
    args = parser.parse_args(argv)
    if args.reference and not args.pair:
        parser.error("--reference: only with --pair")
    out = export(args.policy_dir, args.out, args.step, args.overwrite, args.pair,
                 args.reference)
    print(f"[export] wrote {out}")
    return out


def run() -> None:
    """Entry point (`ressafe-export`): an error the user can fix prints one line."""
    exit_on_user_error(main, (ExportError,))


if __name__ == "__main__":
    run()
