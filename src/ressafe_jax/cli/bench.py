"""`python -m ressafe_jax.bench g1-env [--envs 4096,8192,16384] [--steps N] [--out F]`:
the G1 env's throughput (`workflows.bench`: what is timed and how). An existing --out
file is kept (an error) unless --overwrite is given.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import jax

from ressafe_jax.cli import refuse_existing
from ressafe_jax.config import override
from ressafe_jax.envs.g1 import G1EnvConfig
from ressafe_jax.workflows.bench import bench_g1_env, print_table, write


def _positive_sizes(text: str) -> list[int]:
    """--envs "4096,8192" as [4096, 8192]; anything else is an error naming --envs."""
    try:
        sizes = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"--envs: expected comma-separated batch sizes, got {text!r}") from None
    if not sizes or min(sizes) <= 0:
        raise ValueError(f"--envs: batch sizes must be positive, got {text!r}")
    return sizes


def _check_args(args) -> list[int]:
    """The batch sizes, after checking every argument: counts positive, overrides
    known to G1EnvConfig, --out not an existing file (unless --overwrite)."""
    sizes = _positive_sizes(args.envs)
    for flag in ("steps", "repeats"):
        if getattr(args, flag) <= 0:
            raise ValueError(f"--{flag}: must be positive, got {getattr(args, flag)}")
    override(G1EnvConfig(), args.overrides)  # ConfigError naming an unknown/bad field
    refuse_existing(args.out, args.overwrite)
    return sizes


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ressafe_jax.bench", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="bench", required=True)
    g1 = sub.add_parser("g1-env", help="G1 tracking env throughput")
    g1.add_argument("--envs", default="4096,8192,16384", help="comma-separated batch sizes")
    g1.add_argument("--steps", type=int, default=100, help="env steps per timed rollout")
    g1.add_argument("--repeats", type=int, default=3, help="timed rollouts (median)")
    g1.add_argument("--motions", default="auto", choices=("auto", "default", "standing"))
    g1.add_argument("--no-raw", action="store_true", help="skip the raw mjx.step baseline")
    g1.add_argument("--out", type=Path, default=None, help="JSON file to write")
    g1.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    g1.add_argument("overrides", nargs="*", help="G1EnvConfig overrides key=value")
    args = parser.parse_args(argv)
    try:  # every argument checked before anything compiles (minutes on a GPU)
        sizes = _check_args(args)
    except (ValueError, FileExistsError) as err:  # ConfigError is a ValueError
        g1.error(str(err))  # "error: ...", exit status 2

    device = jax.devices()[0]
    print(f"[bench] g1-env on {device.platform}:{device.device_kind}, jax {jax.__version__}",
          flush=True)
    rows = []
    for n in sizes:
        row = bench_g1_env(n, args.steps, args.repeats, args.overrides, args.motions,
                           raw=not args.no_raw)
        rows.append(row)
        print(f"[bench] {n} envs: {row['env_steps_per_s']:.0f} env-steps/s, "
              f"compile {row['compile_s']:.1f} s"
              + (f", raw {row['raw_physics_steps_per_s']:.0f} physics steps/s, "
                 f"ratio {row['ratio']:.2f}" if "ratio" in row else ""), flush=True)
        if args.out is not None:  # after every size, so a cut-off run keeps its rows
            write(args.out, device, args.overrides, rows)
    print_table(rows)
    if args.out is not None:
        print(f"[bench] wrote {args.out}")
    return 0



def run() -> None:
    """Entry point (`ressafe-bench`): an error the user can fix prints one line."""
    sys.exit(main())


if __name__ == "__main__":
    run()
