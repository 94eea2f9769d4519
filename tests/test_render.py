"""`python -m ressafe_jax.render`: a video of one G1 episode, rendered headless.

One compile in all: the end-to-end test runs the CLI in a subprocess (so that
MUJOCO_GL is set before mujoco is first imported there, whatever this pytest
process imported first) on the committed Baseline (experiments/reference/
baseline-m0) with a tiny residual export built in memory, side by side, a few
steps at 160x120; it reads the video back. POLICY alone (no --filter) shares
everything but the env construction and is not compiled here. The rest is
host-side: argument errors, the episode cut, the panel text, the keys.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ressafe_jax.cli import render as render_cli
from ressafe_jax.config import ConfigError, to_dict
from ressafe_jax.workflows import render

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = "experiments/reference/baseline-m0"
WIDTH, HEIGHT, STEPS = 160, 120, 8


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ressafe_jax.render", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=900,
                          env={**os.environ, "JAX_PLATFORMS": "cpu"})


def _tiny_residual(folder: Path) -> Path:
    """A g1-residual export around baseline-m0: one hidden layer of 8, and a last-layer
    bias of 3 on every joint, so the filtered robot visibly leaves the reference's
    motion within a few steps."""
    from ressafe_jax.ppo import checkpoint
    from ressafe_jax.ppo.config import PPOConfig
    from ressafe_jax.ppo.networks import ActorCritic
    from ressafe_jax.tasks import g1_filter as T

    setup = T.filter_setup([REFERENCE], [])
    env = T.make_filter("residual", setup, {}, "safety", evaluation=True)
    sizes = env.observation_size
    low, high = env.action_bounds
    ppo = PPOConfig(**{**T.FILTER_PPO, "hidden_sizes": (8,)})
    net = ActorCritic(sizes, env.action_size, ppo.hidden_sizes, ppo.activation, ppo.init_std)
    params = net.init(jax.random.PRNGKey(0))
    actor = jax.tree_util.tree_map(np.asarray, params["actor"])
    last = sorted(actor["params"])[-1]
    actor["params"][last]["bias"] = np.full(env.action_size, 3.0, np.float32)
    policy = {"actor": actor, "log_std": np.asarray(params["log_std"]),
              "normalizer": {"mean": np.zeros(sizes["actor"], np.float32),
                             "std": np.ones(sizes["actor"], np.float32)}}
    meta = {"kind": "g1-residual", "label": "tiny", "ppo": to_dict(ppo),
            "obs_size": {k: list(sizes[k]) for k in ("actor", "critic")},
            "action_size": env.action_size, "action_low": np.asarray(low).tolist(),
            "action_high": np.asarray(high).tolist(),
            "task_meta": {"references": [{"path": REFERENCE, "step": 37}],
                          "filter_env_overrides": [], "actor_obs": "safety",
                          "filter": "residual", "motion_id": 0}}
    checkpoint.save_policy(folder, 1, policy, meta)
    return folder


def _read_video(path: Path) -> np.ndarray:
    import imageio_ffmpeg
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    w, h = meta["size"]
    frames = [np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in reader]
    return np.stack(frames).astype(np.float32)


# The subprocesses fork from a process that imported JAX (and exec at once).
no_fork_warning = pytest.mark.filterwarnings("ignore:os.fork:RuntimeWarning")


@no_fork_warning
def test_side_by_side_video_of_reference_and_filter_on_one_episode(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    filt = _tiny_residual(tmp_path / "tiny")
    out = tmp_path / "video.mp4"
    proc = _run(REFERENCE, "--filter", str(filt), "--side-by-side", "--payload", "3",
                "--episode", "2", "--max-steps", str(STEPS), "--width", str(WIDTH),
                "--height", str(HEIGHT), "--out", str(out))
    if proc.returncode and "cannot create an offscreen GL context" in proc.stderr:
        pytest.skip(f"no headless GL here: {proc.stderr.strip()[-300:]}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert out.exists() and not list(tmp_path.glob(".*partial*"))

    # Both panels played the same episode draw: one payload per link, 0..3 kg.
    panels = re.findall(r"\[render\] (.+?): (\d+) steps .*?payload ([\d.]+) kg \[(.*?)\]",
                        proc.stdout)
    assert [p[0] for p in panels] == ["baseline-m0@37 alone", "baseline-m0@37 + tiny@1"]
    assert panels[0][3] == panels[1][3] and float(panels[0][2]) > 0
    assert all(0 <= float(m) <= 3 for m in panels[0][3].split(", "))

    frames = _read_video(out)
    assert frames.shape == (STEPS + 1, HEIGHT, 2 * WIDTH, 3)
    assert all(f.std() > 10 for f in frames)  # not blank
    assert np.abs(frames[-1] - frames[0]).mean() > 1.0  # the frames change
    # Below the text, the panels start on one pose and part as the filter corrects.
    # (columns 0 and WIDTH - 1 of each panel: the line between them)
    left = frames[:, HEIGHT // 2:, 1:WIDTH - 1]
    right = frames[:, HEIGHT // 2:, WIDTH + 1:2 * WIDTH - 1]
    # (the share of pixels off by > 25 levels: H.264 noise stays below that; measured
    # 0 at the start, 5 % after the 8 steps)
    start, end = ((np.abs(left[i] - right[i]) > 25).mean() for i in (0, -1))
    assert start < 0.002 and end > 0.02, (start, end)

    again = _run(REFERENCE, "--max-steps", "2", "--out", str(out))
    assert again.returncode != 0 and "--overwrite" in again.stderr


def test_a_filter_argument_of_another_task_is_an_error_naming_it(tmp_path, monkeypatch):
    """The command line's one-line error (`run`, as `python -m` calls it; here in this
    process: the policies are checked before anything renders)."""
    argv = ["ressafe-render", REFERENCE, "--filter", REFERENCE, "--out", str(tmp_path / "v.mp4")]
    monkeypatch.setattr(sys, "argv", argv)
    with pytest.raises(SystemExit) as exit_:
        render_cli.run()
    message = exit_.value.code  # a message: the interpreter prints it and exits with 1
    assert isinstance(message, str) and message.startswith("error: policy: ")
    assert "\n" not in message and "g1-reference" in message and "g1-residual" in message
    assert not (tmp_path / "v.mp4").exists()


@pytest.mark.parametrize("args, field", [
    (["--side-by-side"], "--side-by-side"),
    (["--fps", "30"], "--fps"),
    (["--episode", "-1"], "--episode"),
    (["--max-steps", "0"], "--max-steps"),
])
def test_bad_arguments_name_the_flag(tmp_path, args, field):
    with pytest.raises(ConfigError, match=f"^{field}:"):
        render_cli.main([REFERENCE, "--out", str(tmp_path / "v.mp4"), *args])


def test_out_is_refused_when_it_exists_or_is_no_video(tmp_path):
    existing = tmp_path / "v.mp4"
    existing.write_bytes(b"")
    with pytest.raises(ConfigError, match=r"^--out: .*v\.mp4 exists; pass --overwrite"):
        render_cli.main([REFERENCE, "--out", str(existing)])
    with pytest.raises(ConfigError, match=r"^--out: .*must end in"):
        render_cli.main([REFERENCE, "--out", str(tmp_path / "v.txt")])
    for size in (["--width", "63"], ["--height", "0"]):
        with pytest.raises(SystemExit):  # argparse: "--width: must be an even number"
            render_cli.main([REFERENCE, "--out", str(tmp_path / "w.mp4"), *size])


def _traj(fall_at=None, nan_at=None, timeout_at=None, steps=20):
    flags = {k: np.zeros((1, steps + 1)) for k in ("fall", "nan", "time_out")}
    for key, at in (("fall", fall_at), ("nan", nan_at), ("time_out", timeout_at)):
        if at is not None:
            flags[key][0, at:] = 1.0
    return {**flags, "qpos": np.arange(steps + 1)[None, :, None] * np.ones((1, 1, 36)),
            "e_pos_l_mm": np.zeros((1, steps + 1)), "delta_norm": np.ones((1, steps + 1)),
            "payload_kg": np.full((1, 6), 1.5)}


def test_an_episode_is_kept_to_the_clip_end_or_a_second_after_a_fall():
    cut = lambda traj, tail=5: render.cut_episode(traj, 0, "x", 18, tail, True)
    ep = cut(_traj(timeout_at=18))
    assert (ep.end, ep.end_step, ep.steps) == ("clip end", 18, 18)
    ep = cut(_traj(fall_at=7))
    assert (ep.end, ep.end_step, ep.steps) == ("fell", 7, 12)
    assert ep.qpos[-1, 0] == 12  # the frames after the fall are the ones simulated
    ep = cut(_traj(fall_at=17), tail=50)  # the tail is cut at what was simulated
    assert (ep.end, ep.steps) == ("fell", 20)
    ep = cut(_traj(nan_at=4))  # the env's stand-in for a blown-up state is not shown
    assert (ep.end, ep.end_step, ep.steps) == ("blew up", 4, 3)
    ep = cut(_traj())
    assert (ep.end, ep.steps) == ("max steps", 20)
    text = [t for t, _ in render.panel_lines(cut(_traj(fall_at=7)), 9)]
    assert text[1].startswith("payload 9.0 kg on 6 arm links (1.5-1.5")
    assert "FELL at step 7" in text and any(t.startswith("correction") for t in text)
    assert not any("FELL" in t for t in render.panel_lines(cut(_traj(fall_at=7)), 6)[0])


def test_the_episode_key_is_evaluates_whatever_its_episode_count():
    for n in (3, 1000):
        keys = jax.random.split(jax.random.PRNGKey(7), n)
        assert jnp.array_equal(render.episode_key(7, 2), keys[2])


def test_overlay_draws_text_on_a_band():
    pixels = np.full((48, 64, 3), 200, np.uint8)
    out = render._overlay(pixels, [("hi", (255, 0, 0))], render._font(8))
    assert out.shape == pixels.shape and not np.array_equal(out, pixels)
    assert np.array_equal(out[-10:], pixels[-10:])
