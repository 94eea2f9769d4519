"""Training curves of a chain of warm-started runs (one device call each) as one figure,
against each member's total env steps (its warm starts' env steps included).

    python scripts/plot_training_chain.py RUN_DIR [RUN_DIR ...] --out FIG.png

Each RUN_DIR is a pipeline run folder (`train/metrics.jsonl`, `results.json`); the
runs are given in chain order and must have the same members. A run's offset is
its members' `total_env_steps - env_steps` from `results.json` (the env steps of
the learners it started from), which must be the same for every member.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from ressafe_jax.logs import METRICS_FILE, read_rows
from ressafe_jax.plots import training_figure


def chained_history(run_dirs: list[Path]) -> tuple[list[dict], list[str]]:
    history, labels = [], None
    for run_dir in run_dirs:
        summary = json.loads((run_dir / "results.json").read_text())["summary"]
        config = json.loads((run_dir / "config.json").read_text())
        run_labels = [m["label"] for m in config["members"]]
        if labels is not None and run_labels != labels:
            raise ValueError(f"{run_dir}: members {run_labels} differ from {labels}")
        labels = run_labels
        offsets = np.asarray(summary["total_env_steps"]) - np.asarray(summary["env_steps"])
        if not np.allclose(offsets, offsets[0]):
            raise ValueError(f"{run_dir}: members start from different env steps {offsets}")
        for row in read_rows(run_dir / "train" / METRICS_FILE):
            history.append({**row, "env_steps": row["env_steps"] + float(offsets[0])})
    return history, labels or []


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    if args.out.exists():
        raise SystemExit(f"--out {args.out} exists; remove it first")
    history, labels = chained_history(args.runs)
    training_figure(history, labels, args.out)
    print(f"wrote {args.out}: {len(history)} chunks from {len(args.runs)} runs")


if __name__ == "__main__":
    main()
