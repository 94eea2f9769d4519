"""Prints an evaluation's tables (falls, and by kick: `evaluate --by-kick`'s) from its
results.json and draws its falls after a kick, as `evaluate --by-kick --out` does,
without evaluating again:

    python scripts/plot_kicks.py experiments/ressafe/push-kicks-cpu-300/results.json \
        --out /tmp/kicks_push_no_payload.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ressafe_jax import results
from ressafe_jax.evaluation.g1 import kick_markdown, markdown_table, table_name
from ressafe_jax.plots import kick_figure
from ressafe_jax.workflows.evaluate import FILTER_KINDS


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("results", type=Path, help="an evaluate --out folder's results.json")
    parser.add_argument("--condition", default="push_no_payload")
    parser.add_argument("--out", type=Path, help="the figure (default: tables only)")
    args = parser.parse_args(argv)
    rows = results.read(args.results)["rows"]
    named = [(table_name(r), r) for r in rows]
    filters = any(r["kind"] in FILTER_KINDS for r in rows)  # as evaluate's own table
    print(markdown_table(named, filters) + "\n" + kick_markdown(named))
    if args.out is not None:
        if not kick_figure(named, args.condition, args.out):
            raise SystemExit(f"{args.results}: no row holds by_kick under {args.condition}")
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
