"""IK costs: pure functions of (joint angles, task, params). Units: m, rad.

`frame_terms` gives the unweighted terms of one pose; which terms act at which
knot is a static 0/1 table (`knot_term_mask`), the weights are traced
(`CostWeights`). `trajectory_cost` sums them over the collocation knots and adds
the smoothness terms. Hinge terms are hinge-squared: max(0, violation)^2.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ressafe_jax.motions.robot import Robot
from ressafe_jax.motions.sampling import Task
from ressafe_jax.motions.timeline import Timeline

TERMS = ("feet_down_pos", "feet_down_rot", "target_pos", "target_tilt", "com_box", "com_center",
         "pelvis_height", "upper_body", "upright", "joint_limit", "ground", "collision", "lift",
         "tilt_limit")

# Terms that couple knots (trajectory_cost).
TRAJECTORY_TERMS = ("com_path", "keyframe_smooth", "knot_deviation", "knot_smooth")

# Which terms act at which kind of knot (timeline.knot_phase: 1 inside the shift, 2 = K1,
# 3 inside the reach, 4 = K2). Feet down: while both feet must stay on the ground. CoM box:
# from K1 on (the issue: only after the weight shift). Targets: at K2. Lift: the floating
# foot clears the floor at the reach knots and K2, so that frames between knots (splined)
# keep clear of it too. Ground, collision and joint-limit terms everywhere.
_ACTIVE = {
    1: ("feet_down_pos", "feet_down_rot"),
    2: ("feet_down_pos", "feet_down_rot", "com_box", "com_center", "upper_body", "upright"),
    3: ("com_box", "lift"),
    4: ("target_pos", "target_tilt", "com_box", "com_center", "pelvis_height", "upper_body",
        "upright", "lift"),
}
_ALWAYS = ("joint_limit", "ground", "collision", "tilt_limit")


def knot_term_mask(tl: Timeline) -> np.ndarray:
    """[n_solved_knots, n_terms] 0/1."""
    phase = tl.knot_phase()[tl.solved_knots]
    mask = np.zeros((len(phase), len(TERMS)), np.float32)
    for r, ph in enumerate(phase):
        for t in _ACTIVE[int(ph)] + _ALWAYS:
            mask[r, TERMS.index(t)] = 1.0
    return mask


class KnotTarget(NamedTuple):
    """Per-knot targets (rows of the solved knots)."""
    foot_pos: jax.Array  # [3] floating-foot site target (home position, or the task target at K2)
    upper_body: jax.Array  # [17]
    lift: jax.Array  # [] clearance of the floating foot's geoms above the floor (m)


def box_outside(xy: jax.Array, center: jax.Array, half: jax.Array) -> jax.Array:
    """[2] how far a point lies outside an axis-aligned box, per axis (0 inside)."""
    return jnp.maximum(jnp.abs(xy - center) - half, 0.0)


def frame_terms(robot: Robot, q: jax.Array, task: Task, tgt: KnotTarget, p: dict,
                impl: str = "lean") -> jax.Array:
    """[n_terms] unweighted cost terms of one pose q [29], and the CoM's ground projection
    [2] in the support foot's home frame. p: traced_params(config); impl: kinematics
    implementation (robot.Robot.local_kinematics)."""
    s = task.support
    f = robot.kinematics(q, s, impl)
    fl_site = jnp.asarray(robot.foot_site)[1 - s]
    fl_pos, fl_rot = f.site_pos[fl_site], f.site_rot[fl_site]
    home_rot = jnp.asarray(robot.foot_home_rot, q.dtype)[1 - s]
    sup_pos = jnp.asarray(robot.foot_home_pos, q.dtype)[s]
    sup_rot = jnp.asarray(robot.foot_home_rot, q.dtype)[s]
    ez = jnp.array([0.0, 0.0, 1.0], q.dtype)

    # CoM ground projection in the support foot's (home) frame, box centred at the site.
    com_foot = (f.com - sup_pos) @ sup_rot
    half = jnp.asarray(p["support_box"], q.dtype)
    out = box_outside(com_foot[:2], jnp.zeros(2, q.dtype), half)

    sv = p["solver"]
    terms = {
        "feet_down_pos": jnp.sum((fl_pos - tgt.foot_pos) ** 2),
        "feet_down_rot": jnp.sum((fl_rot - home_rot) ** 2),
        "target_pos": jnp.sum((fl_pos - tgt.foot_pos) ** 2),
        "target_tilt": jnp.sum((fl_rot[:, 2] - ez) ** 2),
        "com_box": jnp.sum(out ** 2),
        "com_center": jnp.sum(com_foot[:2] ** 2),
        "pelvis_height": (f.xpos[robot.pelvis, 2] - task.pelvis_height) ** 2,
        "upper_body": jnp.sum((q[robot.upper_idx] - tgt.upper_body) ** 2),
        "upright": jnp.sum((f.xmat[robot.torso][:, 2] - ez) ** 2),
        "tilt_limit": jnp.maximum(jnp.cos(sv["max_torso_tilt"]) - f.xmat[robot.torso][2, 2],
                                  0.0) ** 2,
        **_limit_terms(robot, f, q, s, tgt, sv),
    }
    return jnp.stack([terms[t] for t in TERMS]), com_foot[:2]


def _limit_terms(robot: Robot, f, q: jax.Array, s, tgt: KnotTarget, sv: dict) -> dict:
    """The hinge terms of one pose: joint limits, the floor, self-collision and the
    floating foot's lift."""
    lo = jnp.asarray(robot.q_lo, q.dtype) + sv["soft_limit_band"]
    hi = jnp.asarray(robot.q_hi, q.dtype) - sv["soft_limit_band"]
    lim = jnp.maximum(lo - q, 0.0) ** 2 + jnp.maximum(q - hi, 0.0) ** 2
    low = robot.geom_lowest(f)
    # any geom may touch the floor (down to -ground_slack), fall detectors keep body_clearance
    floor_min = robot.floor_z + jnp.where(jnp.asarray(robot.fall_geom_mask), sv["body_clearance"],
                                          -sv["ground_slack"])
    ground = jnp.maximum(floor_min - low, 0.0) ** 2
    clear = robot.proxy_clearance(f, s)
    coll = jnp.maximum(sv["collision_margin"] - clear, 0.0) ** 2
    fl_low = jnp.where(jnp.asarray(robot.float_geom_mask)[s], low - robot.floor_z, jnp.inf)
    lift = jnp.maximum(tgt.lift - fl_low, 0.0) ** 2
    return {"joint_limit": jnp.sum(lim), "ground": jnp.sum(ground),
            "collision": jnp.sum(coll), "lift": jnp.sum(lift)}


def weight_vector(p: dict) -> jax.Array:
    w = p["weights"]
    return jnp.stack([jnp.asarray(w[t], jnp.float32) for t in TERMS])


class Trajectory(NamedTuple):
    """IK variables of one motion."""
    k1: jax.Array  # [29] weight-shifted keyframe
    k2: jax.Array  # [29] reach keyframe
    delta: jax.Array  # [n_interior, 29] corrections at the interior knots


def knot_angles(tl: Timeline, q0: jax.Array, x: Trajectory) -> jax.Array:
    """[nK, 29] joint angles at every knot (K0 included): min-jerk blend + delta."""
    keys = jnp.stack([q0, x.k1, x.k2])
    base = jnp.asarray(tl.base[tl.knot_frames], keys.dtype) @ keys
    delta = jnp.zeros_like(base).at[tl.interior_knots].set(x.delta)
    return base + delta, delta


def frame_angles(tl: Timeline, q0: jax.Array, x: Trajectory) -> jax.Array:
    """[nA+1, 29] joint angles of every approach frame."""
    keys = jnp.stack([q0, x.k1, x.k2])
    _, delta = knot_angles(tl, q0, x)
    return jnp.asarray(tl.base, keys.dtype) @ keys + jnp.asarray(tl.correction, keys.dtype) @ delta


def knot_targets(robot: Robot, tl: Timeline, task: Task, p: dict) -> KnotTarget:
    """Targets of the solved knots: feet-down knots aim at the floating foot's home
    position, K2 at the task target; the upper body at home for K1, the sampled offsets at K2;
    foot clearance up to solver.lift_clearance inside the reach, reject.min_lift + 1 cm at K2."""
    phase = tl.knot_phase()[tl.solved_knots]
    is_k2 = jnp.asarray(phase == 4)
    home_fl = jnp.asarray(robot.foot_home_pos, jnp.float32)[1 - task.support]
    foot = jnp.where(is_k2[:, None], task.target[None], home_fl[None])
    home_ub = jnp.asarray(robot.q_home[robot.upper_idx], jnp.float32)
    ub = jnp.where(is_k2[:, None], task.upper_body[None], home_ub[None])
    # inside the reach the clearance grows with the min-jerk progress s of the knot
    # (lift_clearance from s = 0.5 on): a fixed 3 cm at the first knot (s ~ 0.02) forced a
    # jerk off the floor right after K1 (measured: 3 m/s^2 CoM spike)
    prog = jnp.asarray(np.minimum(1.0, 2.0 * tl.base[tl.knot_frames[tl.solved_knots], 2]),
                       jnp.float32)
    lift = jnp.where(is_k2, p["reject"]["min_lift"] + 0.01, p["solver"]["lift_clearance"] * prog)
    return KnotTarget(foot_pos=foot, upper_body=ub, lift=lift)


def trajectory_cost(robot: Robot, tl: Timeline, x: Trajectory, task: Task, p: dict,
                    mask: jax.Array, impl: str = "lean", scale: jax.Array | None = None
                    ) -> tuple[jax.Array, jax.Array]:
    """Total cost of one motion and its [len(TERMS) + len(TRAJECTORY_TERMS)] breakdown
    (weighted). scale: optional [len(TERMS)] multiplier of the weights (the solver's
    continuation schedule)."""
    q0 = jnp.asarray(robot.q_home, x.k1.dtype)
    qk, delta = knot_angles(tl, q0, x)
    tgt = knot_targets(robot, tl, task, p)
    terms, com = jax.vmap(lambda q, t: frame_terms(robot, q, task, t, p, impl))(
        qk[tl.solved_knots], tgt)
    per_term = (terms * mask).sum(0) * weight_vector(p)
    if scale is not None:
        per_term = per_term * scale
    w = p["weights"]
    # CoM path: at the interior knots the CoM follows the keyframes' min-jerk blend (home CoM
    # -> K1 CoM in the shift, K1 CoM -> K2 CoM in the reach), so it accelerates no more than
    # the blend does and the (quasi-static) ZMP stays near the CoM projection. Without it the
    # CoM wandered inside the box with up to 0.15 m/s^2 (LIPM ZMP up to 9 cm outside, measured).
    k1, k2 = tl.key_knots[1] - 1, tl.key_knots[2] - 1  # rows of K1, K2 among the solved knots
    keys_com = jnp.stack([jnp.asarray(robot.com_home_foot, jnp.float32)[task.support],
                          com[k1], com[k2]])
    inner = tl.interior_knots - 1
    desired = jnp.asarray(tl.base[tl.knot_frames[tl.interior_knots]], jnp.float32) @ keys_com
    com_path = w["com_path"] * jnp.sum((com[inner] - desired) ** 2)
    smooth_keys = w["keyframe_smooth"] * (jnp.sum((x.k1 - q0) ** 2) + jnp.sum((x.k2 - x.k1) ** 2))
    dev = w["knot_deviation"] * jnp.sum(delta ** 2)
    dsmooth = w["knot_smooth"] * jnp.sum((delta[1:] - delta[:-1]) ** 2)
    parts = jnp.concatenate([per_term, jnp.stack([com_path, smooth_keys, dev, dsmooth])])
    return parts.sum(), parts
