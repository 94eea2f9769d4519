"""Command line: python -m ressafe_jax.motions {generate, info, bench}.

  generate --num 10000 --seed 0 --out PATH [--batch 1024] [--overwrite] [--set k=v ...]
  info PATH [--check [--set k=v ...]]
  bench --num 256 [--batch 256] [--seed 0] [--set k=v ...]

`--set` overrides config fields by dotted name, e.g. `--set solver.iterations=200
sampling.float_z=0.1,0.6`. Errors name the offending field and are printed as
`error: motions: <message>` (exit status 2), never as a traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import jax
import numpy as np

from ressafe_jax.motions import dataset
from ressafe_jax.motions.checks import check_motions, reason_names
from ressafe_jax.motions.config import GeneratorConfig
from ressafe_jax.motions.generator import Generator, default_batch, generate
from ressafe_jax.motions.timeline import PHASES


class CliError(Exception):
    """A user error: printed as `error: motions: <message>` with exit status 2."""


def _positive_int(name: str):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: expected an integer, got '{text}'") from None
        if v < 1:
            raise argparse.ArgumentTypeError(f"{name}: must be a positive integer, got {v}")
        return v
    return parse


def _seed(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seed: expected an integer, got '{text}'") from None
    if not 0 <= v < 2 ** 32:
        raise argparse.ArgumentTypeError(f"--seed: must be in [0, 2^32), got {v}")
    return v


def _check_out(path: Path, overwrite: bool) -> Path:
    """Fail fast (before any compute) on an --out that cannot be written."""
    if path.suffix != ".npz":
        raise CliError(f"--out: {path} must end in .npz")
    if path.is_dir():
        raise CliError(f"--out: {path} is a directory")
    if path.exists() and not overwrite:
        raise CliError(f"--out: {path} exists; pass --overwrite to replace it")
    parent = path.parent if str(path.parent) else Path(".")
    probe = parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
        raise CliError(f"--out: cannot write to {parent} (no write permission on {probe})")
    if path.exists() and not os.access(path, os.W_OK):
        raise CliError(f"--out: {path} is not writable")
    return path


def _config(assignments):
    try:
        return GeneratorConfig().override(*(assignments or []))
    except ValueError as e:
        raise CliError(f"--set: {e}") from None


def cmd_generate(args) -> int:
    out = _check_out(Path(args.out), args.overwrite)
    config = _config(args.set)

    stats = {}
    try:
        motions = generate(args.num, seed=args.seed, config=config, batch=args.batch,
                           progress=not args.no_progress, stats=stats)
    except RuntimeError as e:  # too few candidates passed the checks
        raise CliError(str(e)) from None
    try:
        dataset.save(out, motions)
    except OSError as e:
        raise CliError(f"--out: cannot write {out}: {e}") from None
    rej = ", ".join(f"{k} {v}" for k, v in stats["rejected"].items() if v)
    print(f"wrote {motions.num_motions} motions x {motions.num_frames} frames to {out} "
          f"({out.stat().st_size / 1e6:.1f} MB); {stats['candidates']} candidates, "
          f"acceptance {stats['acceptance']:.1%}; rejected: {rej or 'none'}; "
          f"compile {stats['compile_s']:.1f} s, run {stats['run_s']:.1f} s")
    return 0


def _summary(name: str, v: np.ndarray) -> str:
    v = np.asarray(v, np.float64)
    if v.ndim > 1:
        v = v.reshape(len(v), -1)
        return (f"  {name:22s} [{v.shape[1]}]  mean " +
                " ".join(f"{x:+.3f}" for x in v.mean(0)[:6]) + (" ..." if v.shape[1] > 6 else ""))
    q = np.percentile(v, [0, 5, 50, 95, 100])
    return (f"  {name:22s} min {q[0]:9.4f}  p5 {q[1]:9.4f}  median {q[2]:9.4f}  "
            f"p95 {q[3]:9.4f}  max {q[4]:9.4f}")


def cmd_info(args) -> int:
    path = Path(args.path)
    try:
        m = dataset.load(path, as_jax=False)
    except (FileNotFoundError, ValueError) as e:
        raise CliError(str(e)) from None
    except Exception as e:  # a file that is no npz at all
        raise CliError(f"motions: cannot read {path}: {e}") from None
    length = np.asarray(m.length)
    print(f"{path}: {m.num_motions} motions, {m.num_frames} frames at {m.fps:g} Hz "
          f"({m.num_frames / m.fps:.2f} s), length min {length.min()} max {length.max()}")
    meta = m.meta
    if "support_foot" in meta:
        sf = np.asarray(meta["support_foot"])
        print(f"  support foot: left {int((sf == 0).sum())}, right {int((sf == 1).sum())}")
    if "phase_start" in meta:
        ps = np.asarray(meta["phase_start"])[0]
        print("  phases (first frame): " + ", ".join(f"{n} {int(s)}" for n, s in zip(PHASES, ps)))
    print("descriptors (m, rad, rad/s):")
    for k in ("com_margin", "com_margin_single", "float_height", "pelvis_height",
              "peak_joint_speed", "torso_tilt"):
        if k in meta:
            print(_summary(k, meta[k]))
    print("targets and residuals:")
    skip = {"support_foot", "phase_start", "seed", "index", "com_margin", "com_margin_single",
            "float_height", "pelvis_height", "peak_joint_speed", "torso_tilt"}
    for k in sorted(meta):
        if k not in skip and np.issubdtype(np.asarray(meta[k]).dtype, np.number):
            print(_summary(k, meta[k]))
    if "seed" in meta and "index" in meta:
        seeds = np.unique(np.asarray(meta["seed"]))
        print(f"  seed {', '.join(str(s) for s in seeds[:4])}; candidate index "
              f"{int(np.min(meta['index']))}..{int(np.max(meta['index']))}")
    if args.check:
        res = check_motions(m, config=_config(args.set))
        bad = np.flatnonzero(~res["ok"])
        print(f"replay through mjx.kinematics: {len(bad)} of {m.num_motions} fail the checks")
        for i in bad[:10]:
            print(f"  motion {i}: {', '.join(reason_names(res['reasons'][i]))}")
        print(_summary("support_drift (m)", res["support_drift"]))
        print(_summary("com_outside (m)", res["com_outside"]))
        print(_summary("min_height (m)", res["min_height"]))
        print(_summary("target_error (m)", res["target_error"]))
        return 1 if len(bad) else 0
    return 0


def cmd_bench(args) -> int:
    config = _config(args.set)

    gen = Generator(config)
    print(f"device: {jax.devices()[0]} ({jax.default_backend()}), jax {jax.__version__}; batch "
          f"{args.batch}, {config.solver.iterations} IK iterations, "
          f"{len(gen.timeline.solved_knots)} knots, {gen.timeline.num_frames} frames per clip")
    compile_s = gen.compile(args.batch, args.seed)
    print(f"compile: {compile_s:.1f} s")
    n_batches = max(1, -(-args.num // args.batch))
    accepted = 0
    t0 = time.perf_counter()
    for b in range(n_batches):
        out = gen.run_batch(args.seed, b * args.batch, args.batch)
        accepted += int(np.asarray(jax.device_get(out["ok"])).sum())
    dt = time.perf_counter() - t0
    cand = n_batches * args.batch
    rate_c, rate_a = cand / dt, accepted / dt
    print(f"run: {cand} candidates in {dt:.2f} s = {rate_c:.1f} candidates/s; "
          f"accepted {accepted} ({accepted / cand:.1%}) = {rate_a:.1f} motions/s")
    if rate_a > 0:
        est = 10000 / rate_a
        print(f"estimate for 10,000 motions: {est:.0f} s run + {compile_s:.0f} s compile "
              f"= {est + compile_s:.0f} s")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m ressafe_jax.motions",
                                 description="Balance-motion generator (issue 3, after AMS).")
    sub = ap.add_subparsers(dest="command", required=True)
    g = sub.add_parser("generate", help="generate a motion set and write it (.npz)")
    g.add_argument("--num", type=_positive_int("--num"), required=True, help="motions to deliver")
    g.add_argument("--seed", type=_seed, default=0)
    g.add_argument("--out", required=True, help="output .npz path")
    g.add_argument("--batch", type=_positive_int("--batch"), default=None,
                   help="candidates per compiled batch (default: 2 x num rounded up to 8, "
                        "at most 1024; part of what makes a run reproducible)")
    g.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    g.add_argument("--no-progress", action="store_true")
    g.add_argument("--set", nargs="*", metavar="KEY=VALUE", help="config overrides")
    g.set_defaults(func=cmd_generate)
    i = sub.add_parser("info", help="summary of a motion set's descriptors")
    i.add_argument("path")
    i.add_argument("--check", action="store_true",
                   help="also replay every clip through mjx.kinematics and rerun the checks")
    i.add_argument("--set", nargs="*", metavar="KEY=VALUE",
                   help="config overrides for --check (the thresholds the set was made with)")
    i.set_defaults(func=cmd_info)
    b = sub.add_parser("bench", help="compile time and motions/s of the generator")
    b.add_argument("--num", type=_positive_int("--num"), default=1024, help="candidates to run")
    b.add_argument("--batch", type=_positive_int("--batch"), default=None)
    b.add_argument("--seed", type=_seed, default=0)
    b.add_argument("--set", nargs="*", metavar="KEY=VALUE", help="config overrides")
    b.set_defaults(func=cmd_bench)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if getattr(args, "batch", 0) is None:
        args.batch = default_batch(args.num, oversample=1.0 if args.command == "bench" else 2.0)
    try:
        return args.func(args)
    except CliError as e:
        msg = str(e)
        print(f"error: {msg if msg.startswith('motions:') else f'motions: {msg}'}",
              file=sys.stderr)
        return 2


def run() -> None:
    """Entry point (`ressafe-motions`): an error the user can fix prints one line."""
    sys.exit(main())


if __name__ == "__main__":
    run()
