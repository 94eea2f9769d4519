"""Adds checksums to checkpoints written before checkpoints carried one.

    python scripts/stamp_checkpoints.py RUN_DIR [RUN_DIR ...] [--step N] [--recursive]

A RUN_DIR holds `checkpoints/<step>/` (a run's stage, a policy export, or a
learner export such as `<policy>/learner`). `--recursive` stamps every folder
below each RUN_DIR that holds a `checkpoints/` folder. Each step is re-saved
atomically with its checksum (`ressafe_jax.ppo.checkpoint.stamp`); steps that
already verify are left alone, and one whose checksum does not verify is refused
(exit status 1).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ressafe_jax.ppo.checkpoint import CheckpointError, stamp


def run_dirs(paths: list[str], recursive: bool) -> list[Path]:
    """The run folders to stamp: the paths themselves, or with `recursive` every folder
    below them (themselves included) that holds checkpoints/, leaving out the work
    folders of an interrupted stamp (`.stamp-<step>`, which `stamp` cleans up)."""
    if not recursive:
        return [Path(p) for p in paths]
    found = []
    for p in map(Path, paths):
        found += sorted(c.parent for c in p.glob("**/checkpoints")
                        if c.is_dir() and not any(s.startswith(".stamp-") for s in c.parts))
    return found


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dirs", nargs="+", metavar="RUN_DIR")
    ap.add_argument("--step", type=int, default=None, help="only this step (default: all)")
    ap.add_argument("--recursive", action="store_true",
                    help="every folder below RUN_DIR that holds checkpoints/")
    args = ap.parse_args(argv)
    failed = 0
    for run_dir in run_dirs(args.run_dirs, args.recursive):
        try:
            stamped = stamp(run_dir, args.step)
        except CheckpointError as err:
            print(f"error: {err}", file=sys.stderr)
            failed += 1
            continue
        print(f"{run_dir}: stamped {len(stamped)} step(s)"
              + (f" ({', '.join(f.name for f in stamped)})" if stamped else ", all verify"))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
