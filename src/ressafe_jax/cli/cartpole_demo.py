"""`make cartpole-demo` = `python -m ressafe_jax.cartpole_demo`: the paper's running
example (Fig. 3): the cart-pole reference, the DH and the residual filter for every seed,
compared on the same initial states (`ressafe_jax.workflows.cartpole_demo`).

    python -m ressafe_jax.cartpole_demo [--run default] [--resume|--overwrite] [key=value ...]
    python -m ressafe_jax.cartpole_demo seeds=3,4,5 min_norm_weight=1
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ressafe_jax import paths
from ressafe_jax.cli import exit_on_user_error
from ressafe_jax.config import override
from ressafe_jax.workflows.cartpole_demo import CartPoleDemoConfig, run_demo


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(prog="python -m ressafe_jax.cartpole_demo",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--run", default="default", help="run name under --root")
    parser.add_argument("--root", default=paths.output("cartpole-demo"), type=Path,
                        help="run folders go below it (default %(default)s)")
    parser.add_argument("--resume", action="store_true", help="continue an existing run")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing run")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("overrides", nargs="*",
                        help="config overrides, e.g. min_norm_weight=0.2 seeds=0,1")
    args = parser.parse_args(argv)
    cfg = override(CartPoleDemoConfig(), args.overrides)
    return run_demo(cfg, args.root, args.run, args.resume, args.overwrite,
                    not args.no_progress)


def run() -> None:
    """Entry point (`ressafe-cartpole-demo`): an error the user can fix prints one line."""
    exit_on_user_error(main)


if __name__ == "__main__":
    run()
