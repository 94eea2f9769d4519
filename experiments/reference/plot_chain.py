"""Training curves of a chain of warm-started runs (each run's metrics.jsonl),
against total env steps (counted on from the first run's warm-start source,
read from its policies' meta), one line per member (its label); a member a run did not
train has a gap there.

    python experiments/reference/plot_chain.py experiments/reference/gpu-c \\
        experiments/reference/gpu-d experiments/reference/gpu-e experiments/reference/gpu-f \\
        --out experiments/reference/chain.png
"""

import argparse
import json
from pathlib import Path

import numpy as np

from ressafe_jax.plots import reference_training_figure

KEYS = ("episode/return", "env/e_pos_l_mm", "episode/termination_rate", "env_param/push_vmax")


def steps_before(run: Path) -> float:
    """Env steps the run's members had before it (0 for a run from scratch): from
    its policies' meta, or from results.json where the policies are not kept."""
    for meta in sorted(run.glob("policies/*/checkpoints/*/meta/metadata")):
        m = json.loads(meta.read_text())
        return float(m.get("total_env_steps", m["env_steps"])) - float(m["env_steps"])
    results = run / "results.json"
    if results.exists():
        summary = json.loads(results.read_text())["summary"]
        return float(summary["total_env_steps"][0]) - float(summary["env_steps_per_member"])
    return 0.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path, help="run folders, oldest first")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    runs = []
    for run in args.runs:
        config = json.loads((run / "config.json").read_text())
        members = [m["label"] for m in config["members"]]
        rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
        runs.append((members, rows))
    labels = list(dict.fromkeys(label for members, _ in runs for label in members))
    history, offset = [], steps_before(args.runs[0])
    for members, rows in runs:
        for r in rows:
            entry = {"env_steps": offset + r["env_steps"]}
            for key in KEYS:
                values = np.atleast_1d(r[key])
                entry[key] = [float(values[members.index(label)]) if label in members
                              else np.nan for label in labels]
            history.append(entry)
        offset += rows[-1]["env_steps"]
    reference_training_figure(history, labels, args.out)
    print(f"wrote {args.out}: {len(history)} chunks, {offset / 1e6:.1f} M env steps, "
          f"members {', '.join(labels)}")


if __name__ == "__main__":
    main()
