"""Per-frame metrics, rejection checks and difficulty descriptors of a clip.

Every check runs on every frame given (the generator passes all approach frames,
which are all frames of the clip; `check_motions` replays stored qpos through
plain `mjx.kinematics`, independent of how the root was built). A motion is
dropped when any check fails; `reasons` is a bit mask over REASONS:

  nonfinite       NaN/inf anywhere
  joint_limit     a joint beyond the model's range by > joint_limit_tol
  penetration     any robot geom (sole spheres, fall-detector geoms and every visual
                  shape, lowest point by shape) below the floor by > max_penetration
  self_collision  capsule proxies (robot.PROXY_PAIRS: floating leg vs support leg and
                  torso, hands/forearms vs torso, pelvis, thighs, shins, floating foot,
                  and vs each other) closer than min_clearance
  support_moved   support-foot site off its home pose (position / tilt)
  com_outside     CoM ground projection outside the support box by > max_com_outside in
                  any frame from the end of the weight shift to the start of the shift back
  feet_down       floating foot off its home position during the weight shifts
  no_lift         floating foot's lowest point < min_lift above the floor at the hold
  target_error    floating-foot site farther than max_target_error from the target at the hold
  pelvis_error    pelvis height off its target by > max_pelvis_error at the hold
  torso_tilt      torso z axis more than max_torso_tilt from vertical in any frame
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from ressafe_jax.motions.config import GeneratorConfig, traced_params
from ressafe_jax.motions.robot import Frame, Robot, full_precision, load_robot
from ressafe_jax.robot.rotations import quat_to_mat

REASONS = ("nonfinite", "joint_limit", "penetration", "body_low", "self_collision",
           "support_moved", "com_outside", "feet_down", "no_lift", "target_error", "pelvis_error",
           "torso_tilt")


class FrameMetrics(NamedTuple):
    """Scalars of one frame (m, rad)."""
    limit_violation: jax.Array  # max over joints of the excursion beyond the range (>= 0)
    min_height: jax.Array  # lowest point of any robot geom, relative to the floor
    body_height: jax.Array  # lowest point of the fall-detector geoms (constants.FALL_GEOMS)
    torso_tilt: jax.Array  # angle of the torso z axis from vertical (rad)
    min_clearance: jax.Array  # smallest proxy-pair clearance
    support_drift: jax.Array  # support site vs home, position
    support_tilt: jax.Array  # ... rotation angle
    com_outside: jax.Array  # distance of the CoM ground projection outside the support box
    com_margin: jax.Array  # signed distance to the support polygon edge (> 0 inside)
    foot_home_error: jax.Array  # floating site vs its home position
    foot_height: jax.Array  # floating site (sole centre) height
    foot_lowest: jax.Array  # lowest point of the floating foot's geoms
    target_error: jax.Array  # floating site vs target
    pelvis_height: jax.Array  # pelvis origin height
    com_foot: jax.Array  # [3] CoM in the support foot's home site frame
    torque_ratio: jax.Array  # max over joints of |static holding torque| / peak torque
    finite: jax.Array  # bool


def _angle(Ra, Rb):
    c = (jnp.trace(Ra.T @ Rb) - 1.0) / 2.0
    # arccos is ill-conditioned near 1: use the Frobenius distance (= 2 sqrt 2 sin(a/2)).
    fro = jnp.sqrt(jnp.sum((Ra - Rb) ** 2) + 1e-20)
    return jnp.where(c > 0.5, 2 * jnp.arcsin(jnp.clip(fro / (2 * jnp.sqrt(2.0)), 0, 1)),
                     jnp.arccos(jnp.clip(c, -1, 1)))


def polygon_margin(xy: jax.Array, rect: jax.Array) -> jax.Array:
    """Signed distance of a point to the edge of rect (x_lo, x_hi, y_lo, y_hi): positive
    inside (distance to the nearest edge), negative outside (distance to the rectangle)."""
    inside = jnp.minimum(jnp.minimum(xy[0] - rect[0], rect[1] - xy[0]),
                         jnp.minimum(xy[1] - rect[2], rect[3] - xy[1]))
    out = jnp.stack([jnp.maximum(rect[0] - xy[0], 0) + jnp.maximum(xy[0] - rect[1], 0),
                     jnp.maximum(rect[2] - xy[1], 0) + jnp.maximum(xy[1] - rect[3], 0)])
    return jnp.where(inside >= 0, inside, -jnp.sqrt(jnp.sum(out ** 2) + 1e-20))


def frame_metrics(robot: Robot, f: Frame, q: jax.Array, support, target, pelvis_target,
                  support_box) -> FrameMetrics:
    dt = q.dtype
    s, fl = support, 1 - support
    site = jnp.asarray(robot.foot_site)
    home_pos = jnp.asarray(robot.foot_home_pos, dt)
    home_rot = jnp.asarray(robot.foot_home_rot, dt)
    sup_pos, sup_rot = f.site_pos[site[s]], f.site_rot[site[s]]
    fl_pos = f.site_pos[site[fl]]
    com_foot = (f.com - home_pos[s]) @ home_rot[s]
    half = jnp.asarray(support_box, dt)
    outside = jnp.maximum(jnp.abs(com_foot[:2]) - half, 0.0)
    low = robot.geom_lowest(f) - robot.floor_z
    fl_mask = jnp.asarray(robot.float_geom_mask)[s]
    lo, hi = jnp.asarray(robot.q_lo, dt), jnp.asarray(robot.q_hi, dt)
    return FrameMetrics(
        limit_violation=jnp.max(jnp.maximum(jnp.maximum(lo - q, q - hi), 0.0)),
        min_height=low.min(),
        body_height=jnp.min(jnp.where(jnp.asarray(robot.fall_geom_mask), low, jnp.inf)),
        torso_tilt=jnp.arccos(jnp.clip(f.xmat[robot.torso][2, 2], -1.0, 1.0)),
        min_clearance=robot.proxy_clearance(f, s).min(),
        support_drift=jnp.linalg.norm(sup_pos - home_pos[s]),
        support_tilt=_angle(sup_rot, home_rot[s]),
        com_outside=jnp.sqrt(jnp.sum(outside ** 2) + 1e-20) * (jnp.sum(outside) > 0),
        com_margin=polygon_margin(com_foot[:2], jnp.asarray(robot.sole_rect, dt)[s]),
        foot_home_error=jnp.linalg.norm(fl_pos - home_pos[fl]),
        foot_height=fl_pos[2] - robot.floor_z,
        foot_lowest=jnp.min(jnp.where(fl_mask, low, jnp.inf)),
        target_error=jnp.linalg.norm(fl_pos - target),
        pelvis_height=f.xpos[robot.pelvis, 2] - robot.floor_z,
        com_foot=com_foot,
        torque_ratio=jnp.max(jnp.abs(robot.static_torques(f, s))
                             / jnp.asarray(robot.peak_torque, dt)),
        finite=jnp.all(jnp.isfinite(q)) & jnp.all(jnp.isfinite(f.xpos)),
    )


def world_frame(robot: Robot, qpos: jax.Array) -> Frame:
    """Plain MJX kinematics of a full qpos [36] (world frame, root as given)."""
    d = mjx.kinematics(robot.mx, robot.data0.replace(qpos=qpos))
    mass = jnp.asarray(robot.body_mass, qpos.dtype)
    com = (mass[:, None] * d.xipos).sum(0) / robot.total_mass
    return Frame(root_pos=d.qpos[:3], root_rot=d.xmat[robot.pelvis], com=com, xpos=d.xpos,
                 xmat=d.xmat, xipos=d.xipos, geom_pos=d.geom_xpos, geom_rot=d.geom_xmat,
                 site_pos=d.site_xpos, site_rot=d.site_xmat)


def _masked_max(x, mask):
    return jnp.max(jnp.where(mask, x, -jnp.inf))


def _masked_min(x, mask):
    return jnp.min(jnp.where(mask, x, jnp.inf))


def clip_report(m: FrameMetrics, q: jax.Array, fps: float, shift_mask, single_mask, hold_mask,
                target_pelvis, rect, r: dict):
    """Checks and descriptors of one clip from its per-frame metrics ([n] each).

    q: [n, 29] joint angles of the same frames, consecutive in time (for speeds and the
    CoM acceleration). rect: [4] support polygon (robot.sole_rect of the support foot).
    Masks [n] bool: frames of the weight shifts (both feet down), of single support
    (CoM in the box) and of the hold. r: traced_params(config)['reject'].
    Returns ok [] bool, reasons [] int32 bit mask, descriptors dict of [] arrays.
    """
    fails = _rejections(m, shift_mask, single_mask, hold_mask, target_pelvis, r)
    bits = jnp.stack([fails[k] for k in REASONS])
    reasons = jnp.sum(bits.astype(jnp.int32) << jnp.arange(len(REASONS), dtype=jnp.int32))
    speed = jnp.abs(jnp.diff(q, axis=0)).max() * fps if q.shape[0] > 1 else jnp.zeros(())
    zmp_margin = _lipm_zmp_margin(m.com_foot, fps, rect)
    desc = _descriptors(m, shift_mask, single_mask, hold_mask, speed, zmp_margin)
    return reasons == 0, reasons, desc


def _rejections(m: FrameMetrics, shift_mask, single_mask, hold_mask, target_pelvis,
                r: dict) -> dict:
    """{reason: [] bool}, True where the clip fails that check (REASONS names them)."""
    mx = _masked_max
    return {
        "nonfinite": ~jnp.all(m.finite),
        "joint_limit": m.limit_violation.max() > r["joint_limit_tol"],
        "penetration": m.min_height.min() < -r["max_penetration"],
        "body_low": m.body_height.min() < r["min_body_clearance"],
        "self_collision": m.min_clearance.min() < r["min_clearance"],
        "support_moved": (m.support_drift.max() > r["max_support_drift"])
        | (m.support_tilt.max() > r["max_support_tilt"]),
        "com_outside": mx(m.com_outside, single_mask) > r["max_com_outside"],
        "feet_down": mx(m.foot_home_error, shift_mask) > r["max_feet_down_error"],
        "no_lift": _masked_min(m.foot_lowest, hold_mask) < r["min_lift"],
        "target_error": mx(m.target_error, hold_mask) > r["max_target_error"],
        "pelvis_error": mx(jnp.abs(m.pelvis_height - target_pelvis), hold_mask)
        > r["max_pelvis_error"],
        "torso_tilt": m.torso_tilt.max() > r["max_torso_tilt"],
    }


def _lipm_zmp_margin(com_foot: jax.Array, fps: float, rect) -> jax.Array:
    """[n] signed distance (m) of the linear-inverted-pendulum ZMP to the support polygon's
    edge, from the CoM's finite-difference acceleration (rest at both ends of the frames
    given). The centroidal angular momentum of the swinging leg and arms is not included,
    so this is an estimate of the dynamic margin, not a guarantee."""
    c = com_foot
    if c.shape[0] > 2:
        acc = jnp.concatenate([jnp.zeros((1, 3), c.dtype), c[2:] - 2 * c[1:-1] + c[:-2],
                               jnp.zeros((1, 3), c.dtype)]) * fps ** 2
    else:
        acc = jnp.zeros_like(c)
    zmp = c[:, :2] - c[:, 2:3] / 9.81 * acc[:, :2]
    return jax.vmap(polygon_margin, in_axes=(0, None))(zmp, rect)


def _descriptors(m: FrameMetrics, shift_mask, single_mask, hold_mask, speed,
                 zmp_margin) -> dict:
    """The clip's descriptors, each a [] array (the units are in the comments)."""
    mx, mn = _masked_max, _masked_min
    every = jnp.ones_like(hold_mask)
    return {
        "com_margin": mn(m.com_margin, hold_mask),  # min over the hold, signed (m)
        "com_margin_single": mn(m.com_margin, single_mask),  # min over single support
        "float_height": mn(m.foot_height, hold_mask),  # floating sole-centre height (m)
        "pelvis_height": mn(m.pelvis_height, hold_mask),
        "peak_joint_speed": speed,  # rad/s
        "zmp_margin": mn(zmp_margin, single_mask),  # LIPM ZMP to the polygon edge, signed (m)
        "static_torque_ratio": mx(m.torque_ratio, single_mask),  # holding torque / peak
        "target_error": mx(m.target_error, hold_mask),
        "com_outside": mx(m.com_outside, single_mask),
        "support_drift": mx(m.support_drift, every),
        "feet_down_error": mx(m.foot_home_error, shift_mask),
        "min_height": mn(m.min_height, every),
        "body_height": mn(m.body_height, every),
        "torso_tilt": mx(m.torso_tilt, hold_mask),
        "min_clearance": mn(m.min_clearance, every),
        "float_lift": mn(m.foot_lowest, hold_mask),
    }


def phase_masks(phase_start: np.ndarray, num_frames: int):
    """Boolean [F] masks (shift, single support, hold) of a full clip from its phase starts
    (timeline.PHASES order)."""
    t = np.arange(num_frames)
    st, sh, re, ho, rt, sb, se = [int(v) for v in phase_start]
    shift = ((t >= sh) & (t <= re)) | ((t >= sb) & (t < se))
    single = (t >= re) & (t <= sb)
    hold = (t >= ho) & (t <= rt)
    return shift, single, hold


def reason_names(bits: int) -> list[str]:
    return [n for i, n in enumerate(REASONS) if (int(bits) >> i) & 1]


def check_motions(motions, config=None, robot: Robot | None = None, impl: str = "mjx",
                  frames_per_step: int = 16) -> dict:
    """Replays stored clips (qpos as given, root included) through `mjx.kinematics` (impl
    "mjx", independent of how the generator built the root) or the generator's lean tree
    kinematics (impl "lean") and runs every check on every frame.

    motions: a dataset.MotionSet whose meta has support_foot, target, pelvis_height_target
    and phase_start (as written by the generator). Returns numpy arrays: ok [M], reasons [M]
    and the descriptors [M] of clip_report.
    """

    config = GeneratorConfig() if config is None else config
    robot = load_robot() if robot is None else robot
    p = jax.tree.map(lambda v: jnp.asarray(v, jnp.float32), traced_params(config))
    meta = motions.meta
    for k in ("support_foot", "target", "pelvis_height_target", "phase_start"):
        if k not in meta:
            raise ValueError(f"check_motions: meta has no '{k}'")
    qpos = jnp.asarray(motions.qpos, jnp.float32)
    M, F = qpos.shape[:2]
    support = jnp.asarray(meta["support_foot"], jnp.int32)
    target = jnp.asarray(meta["target"], jnp.float32)
    pelvis = jnp.asarray(meta["pelvis_height_target"], jnp.float32)
    phase = np.asarray(meta["phase_start"])
    if not (phase == phase[:1]).all():
        raise ValueError("check_motions: clips with different phase layouts")
    shift, single, hold = phase_masks(phase[0], F)
    return _check_jit(robot, impl, frames_per_step, float(motions.fps))(
        qpos, support, target, pelvis, jnp.asarray(shift), jnp.asarray(single),
        jnp.asarray(hold), jnp.asarray(motions.length, jnp.int32), p)


@functools.lru_cache(maxsize=4)
def _check_jit(robot: Robot, impl: str, frames_per_step: int, fps: float):
    if impl == "mjx":
        robot.data0  # make the mjx model and data outside the trace
    def kin(qpos):
        if impl == "mjx":
            return world_frame(robot, qpos)
        d = robot.tree.forward(qpos[:3], quat_to_mat(qpos[3:7]), qpos[7:])
        mass = jnp.asarray(robot.body_mass, qpos.dtype)
        com = (mass[:, None] * d["xipos"]).sum(0) / robot.total_mass
        return Frame(root_pos=qpos[:3], root_rot=d["xmat"][robot.pelvis], com=com,
                     xpos=d["xpos"], xmat=d["xmat"], xipos=d["xipos"], geom_pos=d["geom_xpos"],
                     geom_rot=d["geom_xmat"], site_pos=d["site_xpos"], site_rot=d["site_xmat"])

    def run(*args):
        with full_precision():  # no TF32 on GPU (robot.full_precision)
            return run_body(*args)

    def run_body(qpos, support, target, pelvis, shift, single, hold, length, p):
        M, F = qpos.shape[:2]

        def per_frame(qf):  # [M, 36]
            return jax.vmap(lambda q, s, t, h: frame_metrics(
                robot, kin(q), q[7:], s, t, h, p["support_box"]))(qf, support, target, pelvis)

        chunk = min(frames_per_step, F)
        pad = -F % chunk
        qf = jnp.concatenate([qpos, jnp.repeat(qpos[:, -1:], pad, 1)], 1) if pad else qpos
        qf = jnp.swapaxes(qf, 0, 1).reshape(-1, chunk, M, 36)
        met = jax.lax.map(jax.vmap(per_frame), qf)
        met = jax.tree.map(lambda a: jnp.swapaxes(a.reshape(-1, *a.shape[2:])[:F], 0, 1), met)
        valid = jnp.arange(F)[None] < length[:, None]  # frames past length repeat the last
        rect = jnp.asarray(robot.sole_rect, jnp.float32)[support]
        ok, reasons, desc = jax.vmap(
            lambda m, q, h, v, rc: clip_report(m, q, fps, shift & v, single & v, hold & v, h, rc,
                                               p["reject"]))(met, qpos[..., 7:], pelvis, valid,
                                                             rect)
        return {"ok": ok, "reasons": reasons, **desc}

    fn = jax.jit(run)
    return lambda *a: jax.device_get(fn(*a))

