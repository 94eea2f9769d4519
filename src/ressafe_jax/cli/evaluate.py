"""`python -m ressafe_jax.evaluate`: tracking error and fall rate of G1 policies,
tracking (reference) policies and safety filters alike.

    python -m ressafe_jax.evaluate experiments/reference/baseline-m0 --episodes 1000
    python -m ressafe_jax.evaluate experiments/ressafe/residual-gpu-53M --with-reference
    python -m ressafe_jax.evaluate FILTER --reference experiments/reference/general/*  # others
    python -m ressafe_jax.evaluate FILTER --reference-split test  # the general family's unseen

Each argument is a policy folder written by a trainer ("DIR@STEP" picks a
checkpoint). A tracking policy runs alone; a filter runs around the reference
checkpoints its meta names, or around those of `--reference`, one result row per
(filter, reference); `--with-reference` adds each reference alone on the same
episodes (`workflows.evaluate`). The conditions (`--conditions`, all four by
default) and the metrics are `evaluation.g1`'s: payload, no_payload, and both again
with pushes of U(0, --push-cap) m/s every 4 s; E_pos-l, the fall rate and, for
filters, the correction ||a_applied - a_ref|| and the share of steps above
--delta-threshold; in the pushed conditions also the falls by the kick's direction
and speed and the seconds from the kick to the fall (`by_kick`; printed with
--by-kick); and which fall tests fired at the falls (`fall_causes_pct`). The policy's
own dynamics randomisation is on (--dynamics trained) or off (nominal); --fall-tests
chooses which of the env's fall tests end an episode (for a filter, its constraint),
--push-interval when the kicks land (every 4 s by default: at 4 s in a 7 s clip).

Writes, with --out, results.json, results.md, for policies evaluated on several
motions per_motion.png, and with --by-kick kicks_<condition>.png.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import jax

from ressafe_jax import results
from ressafe_jax.cli import add_output_arguments, exit_on_user_error, refuse_existing
from ressafe_jax.config import ConfigError, parse_float
from ressafe_jax.evaluation.g1 import (
    CONDITIONS,
    DELTA_THRESHOLD,
    FALL_TESTS,
    PUSH_CAP,
    kick_markdown,
    markdown_table,
    parse_conditions,
    parse_fall_tests,
    pushed_conditions,
    table_name,
)
from ressafe_jax.plots import kick_figure, per_motion_figure
from ressafe_jax.policies import split_specs
from ressafe_jax.robot.constants import CONTROL_DT
from ressafe_jax.workflows.evaluate import DYNAMICS, FILTER_KINDS, evaluate_dirs
from ressafe_jax.workflows.generalisation import GENERAL


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m ressafe_jax.evaluate",
                                     description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("policies", nargs="+", help="policy folders, DIR or DIR@STEP")
    parser.add_argument("--episodes", type=int, default=1000, help="episodes per condition")
    parser.add_argument("--push-vmax", type=float, default=0.0,
                        help="pushes in the payload and no_payload conditions: kick speed "
                        "U(0, v) m/s every 4 s (default 0: none)")
    parser.add_argument("--push-cap", type=float, default=PUSH_CAP,
                        help="the push conditions' kick speed U(0, v) m/s every 4 s (default "
                        f"{PUSH_CAP:g}: the training curriculum's cap)")
    parser.add_argument("--conditions", default=",".join(CONDITIONS),
                        help=f"comma-separated, some of {', '.join(CONDITIONS)} (default all)")
    parser.add_argument("--payload-max", type=float, default=3.0,
                        help="kg per payload link (default 3)")
    parser.add_argument("--dynamics", default="trained", choices=DYNAMICS,
                        help="trained: the policy's dynamics randomisation; nominal: none")
    parser.add_argument("--reference", nargs="+", default=None, metavar="DIR[@STEP]",
                        help="filters: run around these tracking checkpoints instead of "
                        "their own")
    parser.add_argument("--reference-split", choices=("train", "test", "all"), default=None,
                        help="filters: run around the general family's train, unseen test or "
                        f"all checkpoints ({GENERAL}, the catalogue's split) instead of "
                        "listing them with --reference")
    parser.add_argument("--with-reference", action="store_true",
                        help="filters: also each reference alone, on the same episodes")
    parser.add_argument("--delta-threshold", type=float,
                        default=DELTA_THRESHOLD, help="||a_applied - a_ref|| above which a "
                        f"step is an intervention (default {DELTA_THRESHOLD:g})")
    parser.add_argument("--fall-tests", default=None,
                        help="comma-separated: the fall tests that end an episode, some of "
                             f"{', '.join(FALL_TESTS)} (envs.g1.config.TerminationConfig; "
                             "default: each policy's own, all four); the filters' "
                             "constraint is the same fall")
    parser.add_argument("--push-interval", type=float, default=None,
                        help="seconds between the pushed conditions' kicks, the first one "
                             "then (default: the env's, 4: one kick a clip, at 4 s; from "
                             "3.5 a 7 s clip takes one)")
    parser.add_argument("--by-kick", action="store_true",
                        help="also print, per pushed condition, the falls by the kick's "
                             "direction and speed, and draw them (--out: kicks_<condition>"
                             ".png); results.json holds them in any case")
    parser.add_argument("--seed", type=int, default=0)
    add_output_arguments(parser, "results.json and results.md")
    return parser


def reference_specs(reference: list[str] | None, split: str | None,
                    general: Path = GENERAL) -> list[str] | None:
    """--reference's checkpoints, or those of --reference-split in the general family
    (its catalogue split: train, test, or all of them, train first)."""
    if split is None:
        return reference
    if reference:
        raise ConfigError("--reference-split: names the checkpoints itself; give it or "
                          "--reference, not both")
    if not general.is_dir():
        raise ConfigError(f"--reference-split: no general checkpoints at {general}")
    parts = split_specs(general)
    return parts["train"] + parts["test"] if split == "all" else parts[split]


def main(argv: list[str] | None = None) -> list[dict]:
    args = _parser().parse_args(argv)
    if args.episodes <= 0:
        raise ConfigError(f"--episodes: must be positive, got {args.episodes}")
    for flag in ("--push-vmax", "--push-cap", "--payload-max", "--delta-threshold"):
        parse_float(getattr(args, flag[2:].replace("-", "_")), flag, low=0.0)
    conditions = parse_conditions(args.conditions)
    if args.fall_tests is not None:
        args.fall_tests = parse_fall_tests(args.fall_tests)
    if args.push_interval is not None:
        parse_float(args.push_interval, "--push-interval", low=CONTROL_DT)
    refuse_existing(None if args.out is None else args.out / "results.json", args.overwrite)
    device = jax.devices()[0]
    print(f"[evaluate] {len(args.policies)} policies x {len(conditions)} conditions x "
          f"{args.episodes} episodes, {args.dynamics} dynamics, on "
          f"{device.platform}:{device.device_kind}"
          + (f", falls: {', '.join(args.fall_tests)}" if args.fall_tests else "")
          + (f", kicks every {args.push_interval:g} s" if args.push_interval else ""), flush=True)
    references = reference_specs(args.reference, args.reference_split)
    rows = evaluate_dirs(args.policies, args.episodes, args.seed, args.push_vmax,
                         args.payload_max, args.dynamics, references,
                         args.with_reference, args.delta_threshold, args.push_cap, conditions,
                         fall_tests=args.fall_tests, push_interval=args.push_interval)
    filters = any(r["kind"] in FILTER_KINDS for r in rows)
    named = [(table_name(r), r) for r in rows]
    table = markdown_table(named, filters) + (
        "\n" + kick_markdown(named) if args.by_kick else "")
    print(table)
    if args.out is not None:
        write_results(args.out, named, table, args, device, conditions)
    return rows


def write_results(out: Path, named, table, args, device, conditions) -> None:
    """results.json, results.md and the figures of the rows, each (table name, row)."""
    rows = [r for _, r in named]
    results.write(out / "results.json", rows, device=f"{device.platform}:{device.device_kind}",
                  episodes=args.episodes, seed=args.seed, dynamics=args.dynamics,
                  push_vmax=args.push_vmax, push_cap=args.push_cap,
                  conditions=list(conditions), argv=sys.argv[1:],
                  **({"fall_tests": list(args.fall_tests)} if args.fall_tests else {}),
                  **({"push_interval_s": args.push_interval} if args.push_interval else {}))
    (out / "results.md").write_text(table)
    print(f"[evaluate] wrote {out}/results.json, results.md")
    try:
        held = next((r["motion_split"]["held_out"] for r in rows if r.get("motion_split")), None)
        if per_motion_figure(rows, out / "per_motion.png", held):
            print(f"[evaluate] wrote {out}/per_motion.png")
    except (ValueError, KeyError, OSError) as err:  # results are written
        print(f"[evaluate] per_motion.png not written: {err}", file=sys.stderr)
    if args.by_kick:
        for c in pushed_conditions(conditions):
            if kick_figure(named, c, out / f"kicks_{c}.png"):
                print(f"[evaluate] wrote {out}/kicks_{c}.png")


def run() -> None:
    """Entry point (`ressafe-evaluate`): an error the user can fix prints one line."""
    exit_on_user_error(main)


if __name__ == "__main__":
    run()
