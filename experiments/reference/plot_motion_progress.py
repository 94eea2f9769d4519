"""Per-motion fall rate (without payload) along a chain of general runs: one
heatmap row per (run, member), one column per motion, read from each run's
results.json; shows which clips the general family has learned, and when.

    python experiments/reference/plot_motion_progress.py \\
        experiments/reference/gpu-{j,k,n,o,p,q,r,s} \\
        --out experiments/reference/motions-general-gpu-j-to-s.png
"""

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def fall_table(runs: list[Path], condition: str) -> tuple[list[str], list[int], np.ndarray]:
    """Row labels ("run: member (M env steps)"), motion ids and fall rates [rows, motions]."""
    labels, tables = [], []
    for run in runs:
        results = json.loads((run / "results.json").read_text())
        totals = results.get("summary", {}).get("total_env_steps", [])
        for i, row in enumerate(results["rows"]):
            per = row[condition]["per_motion"]
            if len(per) < 2:
                continue  # single-motion members have no per-motion story to tell
            steps = f" ({totals[i] / 1e6:.0f} M)" if i < len(totals) else ""
            labels.append(f"{run.name}: {row['label']}{steps}")
            tables.append({int(m): v["fall_rate_pct"] for m, v in per.items()})
    if not tables:
        raise SystemExit("error: runs: no member was evaluated on more than one motion")
    motions = sorted(set().union(*tables))
    return labels, motions, np.array([[t.get(m, np.nan) for m in motions] for t in tables])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path, help="run folders, oldest first")
    parser.add_argument("--condition", default="no_payload", choices=("no_payload", "payload"))
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    labels, motions, falls = fall_table(args.runs, args.condition)
    fig, ax = plt.subplots(figsize=(0.3 * len(motions) + 4.5, 0.32 * len(labels) + 1.6))
    image = ax.imshow(falls, vmin=0, vmax=100, cmap="RdYlGn_r", aspect="auto")
    ax.set_xticks(range(len(motions)), [str(m) for m in motions], fontsize=7)
    ax.set_yticks(range(len(labels)), labels, fontsize=7)
    ax.set_xlabel("motion")
    ax.set_title(f"fall rate (%) per motion, {args.condition.replace('_', ' ')}", fontsize=9)
    for r in range(falls.shape[0]):
        for c in range(falls.shape[1]):
            if np.isfinite(falls[r, c]):
                ax.text(c, r, f"{falls[r, c]:.0f}", ha="center", va="center", fontsize=5)
    fig.colorbar(image, ax=ax, fraction=0.03)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}: {len(labels)} rows x {len(motions)} motions")


if __name__ == "__main__":
    main()
