"""`python -m ressafe_jax.render`: a video of one G1 episode, headless.

    python -m ressafe_jax.render POLICY [--filter FILTER_DIR] [--side-by-side]
        [--payload KG] [--seed S] [--episode I] --out video.mp4

See `workflows.render` for what is rolled out and drawn; the committed videos and their
commands are in experiments/videos/README.md.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ressafe_jax.cli import exit_on_user_error
from ressafe_jax.config import ConfigError, float_arg
from ressafe_jax.workflows.render import (
    CONTROL_HZ,
    VIDEO_SUFFIXES,
    RenderError,
    Scene,
    check_backends,
    filter_episodes,
    tracking_episode,
    write_video,
)


def _positive_even(field: str):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value <= 0 or value % 2 or value > 4096:
            raise argparse.ArgumentTypeError(f"must be an even number in [2, 4096] (H.264 "
                                             f"in yuv420p), got {value}")
        return value
    return parse


def _check_args(args) -> None:
    if args.side_by_side and args.filter is None:
        raise ConfigError("--side-by-side: needs --filter (the reference alone vs. "
                          "reference + filter)")
    if args.episode < 0:
        raise ConfigError(f"--episode: must be >= 0, got {args.episode}")
    if args.max_steps is not None and args.max_steps <= 0:
        raise ConfigError(f"--max-steps: must be positive, got {args.max_steps}")
    if args.fps <= 0 or CONTROL_HZ % args.fps:
        raise ConfigError(f"--fps: must divide the control rate {CONTROL_HZ} "
                          f"(50, 25, 10, ...), got {args.fps}")
    out = Path(args.out)
    if out.suffix.lower() not in VIDEO_SUFFIXES:
        raise ConfigError(f"--out: {out} must end in one of {', '.join(VIDEO_SUFFIXES)}")
    if out.is_dir():
        raise ConfigError(f"--out: {out} is a folder")
    if out.exists() and not args.overwrite:
        raise ConfigError(f"--out: {out} exists; pass --overwrite or choose another path")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m ressafe_jax.render", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("policy", help="tracking policy folder (g1-reference), DIR[@STEP]")
    parser.add_argument("--filter", default=None, metavar="FILTER_DIR[@STEP]",
                        help="safety filter folder (g1-residual, g1-dh) around POLICY")
    parser.add_argument("--side-by-side", action="store_true",
                        help="with --filter: POLICY alone (left) and + filter (right), "
                        "same episode")
    parser.add_argument("--payload", type=float_arg("--payload", low=0.0), default=3.0,
                        metavar="KG",
                        help="payloads U(0, KG) kg on each of the six arm links (default 3)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episode", type=int, default=0,
                        help="which episode of `evaluate --seed S` (default 0)")
    parser.add_argument("--dynamics", default="trained", choices=("trained", "nominal"))
    parser.add_argument("--out", required=True, help="video file (.mp4)")
    parser.add_argument("--overwrite", action="store_true")
    parser.add_argument("--width", type=_positive_even("--width"), default=640,
                        help="pixels per panel")
    parser.add_argument("--height", type=_positive_even("--height"), default=480)
    parser.add_argument("--fps", type=int, default=CONTROL_HZ,
                        help="50 (every control step) or a divisor of it")
    parser.add_argument("--max-steps", type=int, default=None,
                        help="stop after this many control steps")
    parser.add_argument("--after-fall", type=float_arg("--after-fall", 0.0, 10.0), default=1.0,
                        help="seconds kept after a fall (default 1)")
    parser.add_argument("--azimuth", type=float_arg("--azimuth", -360.0, 360.0), default=135.0,
                        help="camera azimuth in degrees")
    return parser


def main(argv: list[str] | None = None) -> dict:
    args = _parser().parse_args(argv)
    _check_args(args)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tail = int(round(args.after_fall * CONTROL_HZ))
    common = dict(payload=args.payload, seed=args.seed, episode=args.episode,
                  dynamics=args.dynamics, max_steps=args.max_steps, tail_steps=tail)

    check_backends()  # before the minute of compiling
    t0 = time.perf_counter()
    if args.filter is None:
        episodes, cfg = tracking_episode(args.policy, **common)
    else:
        episodes, cfg = filter_episodes(args.policy, args.filter,
                                        side_by_side=args.side_by_side, **common)
    t_rollout = time.perf_counter() - t0
    for ep in episodes:
        print(f"[render] {ep.label}: {ep.steps} steps ({ep.steps / CONTROL_HZ:.2f} s), "
              f"{ep.end} at step {ep.end_step}; payload {ep.payload_kg.sum():.2f} kg "
              f"[{', '.join(f'{m:.2f}' for m in ep.payload_kg)}]", flush=True)
    t1 = time.perf_counter()
    with Scene(cfg.scene_xml, args.width, args.height, args.azimuth,
               cfg.randomization.payload_bodies) as scene:
        frames = write_video(episodes, scene, out, args.fps)
    t_render = time.perf_counter() - t1
    print(f"[render] wrote {out}: {frames} frames at {args.fps} fps, "
          f"{args.width * len(episodes)}x{args.height}; rollout (with compile) "
          f"{t_rollout:.1f} s, render + encode {t_render:.1f} s", flush=True)
    return {"out": str(out), "frames": frames, "episodes": episodes,
            "rollout_seconds": t_rollout, "render_seconds": t_render}



def run() -> None:
    """Entry point (`ressafe-render`): an error the user can fix prints one line."""
    exit_on_user_error(main, (RenderError,))


if __name__ == "__main__":
    run()
