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
         "pelvis_height", "upper_body", "upright", "joint_limit", "ground", "collision")

# Which terms act at which kind of knot (timeline.knot_phase: 1 inside the shift, 2 = K1,
# 3 inside the reach, 4 = K2). Feet down: while both feet must stay on the ground. CoM box:
# from K1 on (the issue: only after the weight shift). Targets: at K2. Ground, collision and
# joint-limit terms everywhere.
_ACTIVE = {
    1: ("feet_down_pos", "feet_down_rot"),
    2: ("feet_down_pos", "feet_down_rot", "com_box", "com_center", "upper_body", "upright"),
    3: ("com_box",),
    4: ("target_pos", "target_tilt", "com_box", "com_center", "pelvis_height", "upper_body",
        "upright"),
}
_ALWAYS = ("joint_limit", "ground", "collision")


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


def box_outside(xy: jax.Array, center: jax.Array, half: jax.Array) -> jax.Array:
    """[2] how far a point lies outside an axis-aligned box, per axis (0 inside)."""
    return jnp.maximum(jnp.abs(xy - center) - half, 0.0)


def frame_terms(robot: Robot, q: jax.Array, task: Task, tgt: KnotTarget, p: dict,
                impl: str = "lean") -> jax.Array:
    """[n_terms] unweighted cost terms of one pose q [29]. p: traced_params(config);
    impl: kinematics implementation (robot.Robot.local_kinematics)."""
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
    lo = jnp.asarray(robot.q_lo, q.dtype) + sv["soft_limit_band"]
    hi = jnp.asarray(robot.q_hi, q.dtype) - sv["soft_limit_band"]
    lim = jnp.maximum(lo - q, 0.0) ** 2 + jnp.maximum(q - hi, 0.0) ** 2
    low = robot.geom_lowest(f)
    ground = jnp.maximum(robot.floor_z - sv["ground_slack"] - low, 0.0) ** 2
    clear = robot.proxy_clearance(f, s)
    coll = jnp.maximum(sv["collision_margin"] - clear, 0.0) ** 2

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
        "joint_limit": jnp.sum(lim),
        "ground": jnp.sum(ground),
        "collision": jnp.sum(coll),
    }
    return jnp.stack([terms[t] for t in TERMS])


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


def knot_targets(robot: Robot, tl: Timeline, task: Task) -> KnotTarget:
    """Targets of the solved knots: feet-down knots aim at the floating foot's home
    position, K2 at the task target; the upper body at home for K1, the sampled offsets at K2."""
    phase = tl.knot_phase()[tl.solved_knots]
    is_k2 = jnp.asarray(phase == 4)
    home_fl = jnp.asarray(robot.foot_home_pos, jnp.float32)[1 - task.support]
    foot = jnp.where(is_k2[:, None], task.target[None], home_fl[None])
    home_ub = jnp.asarray(robot.q_home[robot.upper_idx], jnp.float32)
    ub = jnp.where(is_k2[:, None], task.upper_body[None], home_ub[None])
    return KnotTarget(foot_pos=foot, upper_body=ub)


def trajectory_cost(robot: Robot, tl: Timeline, x: Trajectory, task: Task, p: dict,
                    mask: jax.Array, impl: str = "lean") -> tuple[jax.Array, jax.Array]:
    """Total cost of one motion and its [n_terms + 3] breakdown (weighted; the last three
    are keyframe smoothness, knot deviation and knot smoothness)."""
    q0 = jnp.asarray(robot.q_home, x.k1.dtype)
    qk, delta = knot_angles(tl, q0, x)
    tgt = knot_targets(robot, tl, task)
    terms = jax.vmap(lambda q, t: frame_terms(robot, q, task, t, p, impl))(qk[tl.solved_knots], tgt)
    per_term = (terms * mask).sum(0) * weight_vector(p)
    w = p["weights"]
    smooth_keys = w["keyframe_smooth"] * (jnp.sum((x.k1 - q0) ** 2) + jnp.sum((x.k2 - x.k1) ** 2))
    dev = w["knot_deviation"] * jnp.sum(delta ** 2)
    dsmooth = w["knot_smooth"] * jnp.sum((delta[1:] - delta[:-1]) ** 2)
    parts = jnp.concatenate([per_term, jnp.stack([smooth_keys, dev, dsmooth])])
    return parts.sum(), parts
