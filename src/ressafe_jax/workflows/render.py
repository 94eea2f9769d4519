"""A video of one G1 episode, headless: the rollout in JAX, the replay and the frames in
native MuJoCo. `python -m ressafe_jax.render` (`cli/render.py`) is its command line.

POLICY is an exported tracking policy (task g1-reference, "DIR[@STEP]"), e.g.
experiments/reference/baseline-m0. With `--filter FILTER_DIR` (an exported
g1-residual or g1-dh policy) the rollout is POLICY + that filter: POLICY is the
filter's reference (normally one of those its meta names; another one is the
generalisation experiment, as `evaluate --reference`). `--side-by-side` renders
the same loaded episode twice in one video: POLICY alone (left; the filter with
all actor weights 0, `evaluation.g1.with_zero_policy`, which is exactly the reference
on the filter's own episode) and POLICY + filter (right).

The episode is the one `evaluate` runs as episode I with `--seed S` and
`--payload-max KG` (its "payload" condition): key split(PRNGKey(S), N)[I] (the
same for every N), the policy's own env config with its dynamics randomisation
(`--dynamics nominal`: none), payloads U(0, KG) kg on each of the six arm links,
pushes off, the clip from frame 0 (a general policy plays motion I mod M). It is
rolled out in JAX (one jitted, vmapped program for both panels), its qpos
recorded every control step (50 Hz) until the clip ends or the robot falls (kept
for `--after-fall` s more, so the fall is visible), then replayed in native
MuJoCo (`mj_forward` per frame) and rendered with `mujoco.Renderer` from a
camera tracking the pelvis. The payloads, invisible in the model, are drawn as
orange spheres at the payload sites (radius growing with the mass) and written
on the frames with the policy, time and step, and the fall.

Headless: the package sets MUJOCO_GL to egl unless it is set (`ressafe_jax/__init__`),
before mujoco is first imported (Mesa works on a CPU machine). Encoding: imageio-ffmpeg,
which bundles an ffmpeg binary (`pip install -e ".[video]"`); H.264 in yuv420p, so the
width and height must be even. Rendering dominates the cost (BENCHMARKS.md): a lower
frame rate or a smaller frame cuts it.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ressafe_jax.config import ConfigError
from ressafe_jax.envs.base import innermost
from ressafe_jax.envs.g1 import G1TrackingEnv
from ressafe_jax.evaluation.g1 import evaluation_config, with_zero_policy
from ressafe_jax.policies import (
    load_motions,
    load_policy,
    parse_spec,
    policy_fn,
    reference_motion_id,
)
from ressafe_jax.robot import constants as C
from ressafe_jax.tasks.g1_filter import export_filter_env
from ressafe_jax.workflows.evaluate import FILTER_KINDS, REFERENCE_KINDS, env_for

CONTROL_HZ = 50
VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov", ".avi")
PAYLOAD_RGBA = (1.0, 0.45, 0.0, 0.85)
FALL_RGB = (255, 70, 60)


class RenderError(RuntimeError):
    """The machine cannot render or encode (no GL context, no ffmpeg); says why."""


@dataclasses.dataclass
class Episode:
    """One panel's recorded episode. Frame t is the state after t control steps
    (frame 0: the reset state); `qpos` holds the frames kept for the video."""

    label: str
    qpos: np.ndarray         # [T, 36]
    payload_kg: np.ndarray   # [P] per payload link
    clip_steps: int          # control steps from frame 0 to the clip's last frame
    end: str                 # "clip end", "fell", "blew up" or "max steps"
    end_step: int            # the step of that end
    e_pos_l_mm: np.ndarray   # [T]
    delta_norm: np.ndarray | None  # [T] ||a_applied - a_ref|| (filters)

    @property
    def steps(self) -> int:
        return len(self.qpos) - 1


def _record(state) -> dict:
    inner = innermost(state)
    zero = jnp.zeros_like(inner.metrics["fall"])
    return {"qpos": inner.data.qpos, "fall": inner.metrics["fall"],
            "nan": inner.metrics["nan"], "time_out": inner.metrics["time_out"],
            "e_pos_l_mm": inner.metrics["e_pos_l_mm"],
            "delta_norm": state.metrics.get("filter/delta_norm", zero)}


def rollout_panels(env, act, params, reset, key: jax.Array, steps: int) -> dict:
    """P policies (`params` stacked [P], one `act(params, obs)`) from `reset(key)` (the
    same key, so the same episode draw) for `steps` control steps, not stopped at
    a fall (the fall stays visible). One jitted program. Returns numpy arrays
    [P, steps + 1, ...] (index 0: the reset state) and "payload_kg" [P, links]."""
    def one(policy, k):
        state0 = reset(k)

        def body(state, _):
            nxt = env.step(state, act(policy, state.obs))
            return nxt, _record(nxt)

        _, traj = jax.lax.scan(body, state0, None, length=steps)
        first = _record(state0)
        out = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a[None], b]), first, traj)
        out["payload_kg"] = innermost(state0).info["randomization"]["payload_mass"]
        return out

    run = jax.jit(jax.vmap(one, in_axes=(0, None)))
    return jax.device_get(run(params, key))


def cut_episode(traj: dict, p: int, label: str, clip_steps: int, tail_steps: int,
                filter_panel: bool) -> Episode:
    """Panel p of `rollout_panels`, kept up to the clip's end, or to a fall plus
    `tail_steps`, or to the last good frame before a blow-up."""
    fall, nan, time_out = (np.asarray(traj[k][p]) > 0 for k in ("fall", "nan", "time_out"))
    total = len(fall) - 1
    ended = np.flatnonzero((fall | nan | time_out)[1:]) + 1
    if len(ended) == 0:
        end, step, keep = "max steps", total, total
    else:
        step = int(ended[0])
        if nan[step]:  # the env put the reference frame in place of a non-finite state
            end, keep = "blew up", step - 1
        elif fall[step]:
            end, keep = "fell", min(step + tail_steps, total)
        else:
            end, keep = "clip end", step
    sl = slice(0, keep + 1)
    return Episode(label=label, qpos=np.asarray(traj["qpos"][p][sl], np.float64),
                   payload_kg=np.asarray(traj["payload_kg"][p], np.float64),
                   clip_steps=clip_steps, end=end, end_step=step,
                   e_pos_l_mm=np.asarray(traj["e_pos_l_mm"][p][sl]),
                   delta_norm=np.asarray(traj["delta_norm"][p][sl]) if filter_panel else None)


def episode_key(seed: int, episode: int) -> jax.Array:
    """`evaluate`'s key of episode `episode` (split(PRNGKey(seed), N)[episode], which
    does not depend on N with JAX's partitionable threefry, the default)."""
    return jax.random.split(jax.random.PRNGKey(seed), episode + 1)[episode]


def env_params(payload: float) -> dict:
    """`evaluate.condition_params`'s "payload" condition, pushes off."""
    return {"push_vmax": 0.0, "safety_weight": 0.0, "motion_id": -1.0,
            "payload_max_mass": float(payload)}


def _steps(clip_steps: int, tail_steps: int, max_steps: int | None) -> int:
    steps = clip_steps + tail_steps
    return min(steps, max_steps) if max_steps else steps


def tracking_episode(policy: str, payload: float, seed: int, episode: int,
                     dynamics: str = "trained", max_steps: int | None = None,
                     tail_steps: int = CONTROL_HZ) -> tuple[list[Episode], object]:
    """POLICY alone: ([Episode], the env's G1EnvConfig)."""

    params, meta, step, folder = load_policy(policy, REFERENCE_KINDS)
    motions = load_motions(folder, meta)
    cfg = evaluation_config(env_for(meta, dynamics))
    own = reference_motion_id(folder, meta)
    motion = own if own is not None else episode % motions.num_motions
    env = G1TrackingEnv(motions, cfg, env_params(payload))
    clip_steps = int(np.asarray(motions.length)[motion]) - 1
    reset = lambda k: env.reset_to(k, jnp.int32(motion), jnp.int32(0))
    stacked = jax.tree_util.tree_map(lambda x: jnp.asarray(x)[None], params)
    traj = rollout_panels(env, policy_fn(meta), stacked, reset, episode_key(seed, episode),
                          _steps(clip_steps, tail_steps, max_steps))
    label = f"{folder.name}@{step}"
    return [cut_episode(traj, 0, label, clip_steps, tail_steps, False)], cfg


def filter_episodes(policy: str, filter_dir: str, payload: float, seed: int, episode: int,
                    side_by_side: bool, dynamics: str = "trained",
                    max_steps: int | None = None, tail_steps: int = CONTROL_HZ
                    ) -> tuple[list[Episode], object]:
    """POLICY + filter (and, side by side, POLICY alone on the same episode first):
    ([Episode], the base env's G1EnvConfig)."""

    params, meta, step, folder = load_policy(filter_dir, FILTER_KINDS)
    task_meta = meta.get("task_meta", {})
    for name in ("filter", "actor_obs", "filter_env_overrides"):
        if name not in task_meta:
            raise ConfigError(f"--filter: {folder} meta has no task_meta.{name}")
    own = [Path(r["path"]).resolve() for r in task_meta.get("references", [])]
    if parse_spec(policy)[0].resolve() not in own:
        print(f"[render] note: {policy} is not a reference {folder} was trained with "
              f"({', '.join(str(r['path']) for r in task_meta.get('references', []))})",
              file=sys.stderr)
    env, setup = export_filter_env(task_meta, [policy], env_params(payload), dynamics=dynamics)
    motions = setup["motions"]
    motion = setup["motion_id"] if setup["motion_id"] is not None \
        else episode % motions.num_motions
    clip_steps = int(np.asarray(motions.length)[motion]) - 1
    reset = lambda k: env.reset_to(k, ref_index=jnp.int32(0), motion=jnp.int32(motion),
                                   frame=jnp.int32(0))
    stacked = jax.tree_util.tree_map(lambda x: jnp.asarray(x)[None], params)
    if side_by_side:
        stacked = with_zero_policy(stacked)  # [filter, zero]
    traj = rollout_panels(env, policy_fn(meta), stacked, reset, episode_key(seed, episode),
                          _steps(clip_steps, tail_steps, max_steps))
    ref = setup["short_names"][0]
    out = [cut_episode(traj, 0, f"{ref} + {folder.name}@{step}", clip_steps, tail_steps,
                       True)]
    if side_by_side:
        out.insert(0, cut_episode(traj, 1, f"{ref} alone", clip_steps, tail_steps, False))
    return out, env.unwrapped.config


class Scene:
    """The G1 scene in native MuJoCo with one offscreen renderer; `frame(qpos, ...)`
    draws one panel. Close it (`close()`, or use it as a context manager)."""

    def __init__(self, scene_xml: str, width: int, height: int, azimuth: float = 135.0,
                 payload_bodies: tuple[str, ...] | None = None):


        self.mujoco = mujoco
        path = str(Path(scene_xml).resolve()) if scene_xml else str(C.SCENE_XML)
        if not Path(path).exists():
            raise FileNotFoundError(f"scene_xml: {path} does not exist")
        model = mujoco.MjModel.from_xml_path(path)
        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
        self.model, self.data = model, mujoco.MjData(model)
        self.width, self.height = width, height
        try:
            self.renderer = mujoco.Renderer(model, height, width)
        except Exception as err:  # GL context creation: the backend's own error types
            raise RenderError(_gl_hint(err)) from err
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        self.camera.trackbodyid = model.body(C.ROOT_BODY).id
        self.camera.distance, self.camera.elevation = 3.0, -12.0
        self.camera.azimuth = azimuth
        bodies = payload_bodies or C.PAYLOAD_BODIES
        sites = {int(model.site_bodyid[i]): i for i in range(model.nsite)
                 if model.site(i).name.endswith("_payload")}
        self.payload_sites = [sites[model.body(b).id] for b in bodies]
        self._font = _font(max(8, height // 28))

    def frame(self, qpos: np.ndarray, payload_kg: np.ndarray, lines: list[tuple[str, tuple]]
              ) -> np.ndarray:
        """[height, width, 3] uint8 of the robot at `qpos`, payload spheres and text."""
        mj = self.mujoco
        self.data.qpos[:] = qpos
        self.data.qvel[:] = 0.0
        mj.mj_forward(self.model, self.data)
        self.renderer.update_scene(self.data, self.camera)
        scene = self.renderer.scene
        for site, mass in zip(self.payload_sites, payload_kg):
            if mass <= 0.02 or scene.ngeom >= scene.maxgeom:
                continue
            radius = 0.02 + 0.015 * float(mass)
            mj.mjv_initGeom(scene.geoms[scene.ngeom], mj.mjtGeom.mjGEOM_SPHERE,
                            np.array([radius, 0.0, 0.0]), self.data.site_xpos[site].copy(),
                            np.eye(3).ravel(), np.asarray(PAYLOAD_RGBA, np.float32))
            scene.ngeom += 1
        pixels = self.renderer.render()
        return _overlay(pixels, lines, self._font)

    def close(self) -> None:
        if getattr(self, "renderer", None) is not None:
            self.renderer.close()
            self.renderer = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _font(size: int):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: the fixed bitmap font
        return ImageFont.load_default()


def _overlay(pixels: np.ndarray, lines: list[tuple[str, tuple]], font) -> np.ndarray:
    """Text lines (text, rgb) at the top left, on a dark band."""

    img = Image.fromarray(np.ascontiguousarray(pixels))
    draw = ImageDraw.Draw(img, "RGBA")
    pad = max(1, img.height // 120)
    y = pad
    heights = [draw.textbbox((0, 0), t, font=font)[3] + pad for t, _ in lines]
    widths = [draw.textlength(t, font=font) for t, _ in lines]
    if lines:
        draw.rectangle([0, 0, min(img.width, max(widths) + 3 * pad), sum(heights) + 2 * pad],
                       fill=(0, 0, 0, 140))
    for (text, rgb), h in zip(lines, heights):
        draw.text((2 * pad, y), text, fill=tuple(rgb), font=font)
        y += h
    return np.asarray(img)


def panel_lines(ep: Episode, t: int) -> list[tuple[str, tuple]]:
    """The text of panel `ep` at its frame t."""
    white = (255, 255, 255)
    p = ep.payload_kg
    payload = (f"payload {p.sum():.1f} kg on {len(p)} arm links "
               f"({p.min():.1f}-{p.max():.1f} each)") if p.sum() > 0 else "no payload"
    lines = [(ep.label, white), (payload, white),
             (f"t {t / CONTROL_HZ:5.2f} s  step {t}/{ep.clip_steps}", white)]
    if ep.delta_norm is not None:
        lines.append((f"correction |d| {float(ep.delta_norm[t]):.2f}", white))
    if ep.end in ("fell", "blew up") and t >= min(ep.end_step, ep.steps):
        lines.append((f"{ep.end.upper()} at step {ep.end_step}", FALL_RGB))
    elif ep.end == "clip end" and t >= ep.end_step:
        lines.append(("clip end, no fall", (120, 255, 120)))
    return lines


def check_backends() -> None:
    """RenderError now, not after the rollout, if this machine cannot render or encode."""
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        raise RenderError("writing a video needs imageio-ffmpeg (it bundles ffmpeg): "
                          "pip install -e '.[video]'") from None
    model = mujoco.MjModel.from_xml_string("<mujoco/>")
    try:
        renderer = mujoco.Renderer(model, 8, 8)
    except Exception as err:  # GL context creation: the backend's own error types
        raise RenderError(_gl_hint(err)) from err
    renderer.close()


def _gl_hint(err: Exception) -> str:
    return (f"cannot create an offscreen GL context (MUJOCO_GL="
            f"{os.environ.get('MUJOCO_GL')!r}; it must be set before mujoco is first "
            f"imported; egl needs Mesa's libEGL): {err}")


def open_writer(out: Path, width: int, height: int, fps: int):
    """imageio-ffmpeg's frame writer (a primed generator: `.send(frame)`, `.close()`)."""
    try:
        import imageio_ffmpeg
    except ImportError:
        raise RenderError("writing a video needs imageio-ffmpeg (it bundles ffmpeg): "
                          "pip install -e '.[video]'") from None
    writer = imageio_ffmpeg.write_frames(str(out), (width, height), fps=fps, codec="libx264",
                                         quality=8, macro_block_size=2,
                                         ffmpeg_log_level="error")
    with warnings.catch_warnings():  # JAX warns of any fork; this one execs ffmpeg at once
        warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called",
                                category=RuntimeWarning)
        writer.send(None)  # starts ffmpeg
    return writer


def write_video(episodes: list[Episode], scene: Scene, out: Path, fps: int = CONTROL_HZ
                ) -> int:
    """The panels side by side, one frame every 50/fps control steps, to `out`
    (written to a temporary name first, so an interrupted run leaves no file at
    `out`). A panel whose episode ended holds its last frame (rendered once); a
    dark line parts the panels. Returns the number of frames."""
    every = CONTROL_HZ // fps
    length = max(ep.steps for ep in episodes)
    tmp = out.with_name(f".{out.stem}.partial{out.suffix}")
    writer = open_writer(tmp, scene.width * len(episodes), scene.height, fps)
    held: dict[int, tuple[int, np.ndarray]] = {}
    count = 0
    try:
        for t in range(0, length + 1, every):
            panels = []
            for i, ep in enumerate(episodes):
                k = min(t, ep.steps)
                if i not in held or held[i][0] != k:
                    held[i] = (k, scene.frame(ep.qpos[k], ep.payload_kg, panel_lines(ep, k)))
                panels.append(held[i][1])
            frame = np.concatenate(panels, axis=1)
            for i in range(1, len(episodes)):
                frame[:, i * scene.width - 1:i * scene.width + 1] = 30
            writer.send(np.ascontiguousarray(frame))
            count += 1
        writer.close()
    except BaseException:
        writer.close()
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, out)
    return count

