"""`python -m ressafe_jax.catalogue ROOT`: an index of the exported tracking policies
under ROOT (every folder with a `checkpoints/`), and the train/test split of the
general family for the generalisation experiment (the paper's Fig. 4).

    python -m ressafe_jax.catalogue experiments/reference [--out FOLDER]

One row per export and checkpoint step: its label, family, seed, env steps
(`total_env_steps`: counted over the whole chain it was warm-started along),
and the evaluation kept beside it (`evaluation.json`: fall rates and E_pos-l
with and without payload, episodes, card). The split: each seed's general
checkpoints in order of env steps alternate train, test, train, ... (seed 0
starting with train, seed 1 with test), so both halves span the same range of
training and both seeds (`split`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ressafe_jax.cli import exit_on_user_error
from ressafe_jax.policies import index
from ressafe_jax.results import write_json


def markdown(rows: list[dict]) -> str:
    lines = ["| policy | step | env steps (M) | split | falls w/o payload (%) | "
             "falls w. payload (%) | E_pos-l w/o payload (mm) | evaluated |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        e = r["evaluation"] or {}
        cell = lambda c, k: f"{e[c][k]:.1f}" if c in e else ""
        lines.append(f"| {r['policy']} | {r['step']} | {r['total_env_steps'] / 1e6:.1f} | "
                     f"{r.get('split', '')} | {cell('no_payload', 'fall_rate_pct')} | "
                     f"{cell('payload', 'fall_rate_pct')} | "
                     f"{cell('no_payload', 'e_pos_l_mm_mean')} | "
                     f"{e.get('device', '')}, {e.get('episodes', '')} episodes |"
                     if e else f"| {r['policy']} | {r['step']} | "
                     f"{r['total_env_steps'] / 1e6:.1f} | {r.get('split', '')} | | | | |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(prog="python -m ressafe_jax.catalogue",
                                     description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("root", type=Path, help="a folder of policy exports")
    parser.add_argument("--out", type=Path, default=None,
                        help="folder for checkpoints.json and checkpoints.md")
    args = parser.parse_args(argv)
    rows = index(args.root)
    table = markdown(rows)
    print(table)
    if args.out is not None:
        if (args.out / "checkpoints.json").exists():
            raise FileExistsError(f"--out: {args.out}/checkpoints.json exists")
        write_json(args.out / "checkpoints.json", {"root": str(args.root), "checkpoints": rows})
        (args.out / "checkpoints.md").write_text(table)
    return rows


def run() -> None:
    """Entry point (`ressafe-catalogue`): an error the user can fix prints one line."""
    exit_on_user_error(main)


if __name__ == "__main__":
    run()
