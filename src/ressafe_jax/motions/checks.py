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
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from ressafe_jax.motions.robot import Frame, Robot

REASONS = ("nonfinite", "joint_limit", "penetration", "self_collision", "support_moved",
           "com_outside", "feet_down", "no_lift", "target_error", "pelvis_error")


class FrameMetrics(NamedTuple):
    """Scalars of one frame (m, rad)."""
    limit_violation: jax.Array  # max over joints of the excursion beyond the range (>= 0)
    min_height: jax.Array  # lowest point of any robot geom, relative to the floor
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
        finite=jnp.all(jnp.isfinite(q)) & jnp.all(jnp.isfinite(f.xpos)),
    )


def world_frame(robot: Robot, qpos: jax.Array) -> Frame:
    """Plain MJX kinematics of a full qpos [36] (world frame, root as given)."""
    d = mjx.kinematics(robot.mx, robot.data0.replace(qpos=qpos))
    mass = jnp.asarray(robot.body_mass, qpos.dtype)
    com = (mass[:, None] * d.xipos).sum(0) / robot.total_mass
    return Frame(root_pos=d.qpos[:3], root_rot=d.xmat[robot.pelvis], com=com, xpos=d.xpos,
                 xmat=d.xmat, geom_pos=d.geom_xpos, geom_rot=d.geom_xmat, site_pos=d.site_xpos,
                 site_rot=d.site_xmat)


def clip_report(m: FrameMetrics, q: jax.Array, fps: float, shift_mask, single_mask, hold_mask,
                target_pelvis, r: dict):
    """Checks and descriptors of one clip from its per-frame metrics ([n] each).

    q: [n, 29] joint angles of the same frames, consecutive in time (for speeds).
    Masks [n] bool: frames of the weight shifts (both feet down), of single support
    (CoM in the box) and of the hold. r: traced_params(config)['reject'].
    Returns ok [] bool, reasons [] int32 bit mask, descriptors dict of [] arrays.
    """
    def mx(x, mask):
        return jnp.max(jnp.where(mask, x, -jnp.inf))

    def mn(x, mask):
        return jnp.min(jnp.where(mask, x, jnp.inf))

    every = jnp.ones_like(hold_mask)
    fails = {
        "nonfinite": ~jnp.all(m.finite),
        "joint_limit": m.limit_violation.max() > r["joint_limit_tol"],
        "penetration": m.min_height.min() < -r["max_penetration"],
        "self_collision": m.min_clearance.min() < r["min_clearance"],
        "support_moved": (m.support_drift.max() > r["max_support_drift"])
        | (m.support_tilt.max() > r["max_support_tilt"]),
        "com_outside": mx(m.com_outside, single_mask) > r["max_com_outside"],
        "feet_down": mx(m.foot_home_error, shift_mask) > r["max_feet_down_error"],
        "no_lift": mn(m.foot_lowest, hold_mask) < r["min_lift"],
        "target_error": mx(m.target_error, hold_mask) > r["max_target_error"],
        "pelvis_error": mx(jnp.abs(m.pelvis_height - target_pelvis), hold_mask)
        > r["max_pelvis_error"],
    }
    bits = jnp.stack([fails[k] for k in REASONS])
    reasons = jnp.sum(bits.astype(jnp.int32) << jnp.arange(len(REASONS), dtype=jnp.int32))
    speed = jnp.abs(jnp.diff(q, axis=0)).max() * fps if q.shape[0] > 1 else jnp.zeros(())
    desc = {
        "com_margin": mn(m.com_margin, hold_mask),  # min over the hold, signed (m)
        "com_margin_single": mn(m.com_margin, single_mask),  # min over single support
        "float_height": mn(m.foot_height, hold_mask),  # floating sole-centre height (m)
        "pelvis_height": mn(m.pelvis_height, hold_mask),
        "peak_joint_speed": speed,  # rad/s
        "target_error": mx(m.target_error, hold_mask),
        "com_outside": mx(m.com_outside, single_mask),
        "support_drift": mx(m.support_drift, every),
        "feet_down_error": mx(m.foot_home_error, shift_mask),
        "min_height": mn(m.min_height, every),
        "min_clearance": mn(m.min_clearance, every),
        "float_lift": mn(m.foot_lowest, hold_mask),
    }
    return reasons == 0, reasons, desc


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
