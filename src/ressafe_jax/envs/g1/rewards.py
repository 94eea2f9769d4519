"""Tracking errors, the default tracking reward, safety terms and fall tests.

`tracking_reward` is the reward of the tracking policies (terms and weights:
config.RewardConfig); the env gathers its inputs in `_finish` (tracking.py).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ressafe_jax.envs.g1.config import RewardConfig, TerminationConfig
from ressafe_jax.robot.kinematics import BodyState
from ressafe_jax.robot.rotations import quat_to_mat


def local_positions(bodies: BodyState) -> jax.Array:
    """[30, 3] body positions relative to the root, in the root frame (root row = 0)."""
    return (bodies.pos - bodies.pos[0]) @ bodies.mat[0]


def tracking_errors(robot: BodyState, ref: BodyState, q: jax.Array,
                    q_ref: jax.Array) -> dict[str, jax.Array]:
    """Scalar errors (m, rad) of robot vs reference.

    e_pos_l:  mean over the 30 bodies of |local_b - local_b^ref|, local_b =
              R_root^T (p_b - p_root): each body relative to the root in that
              skeleton's own root frame (root translation and rotation removed;
              the root's own term is 0). Our E_pos-l in every table. HuB's and
              PHC's local MPJPE subtracts the root position only (world
              orientation kept) and averages over the non-root bodies.
    e_pos_g:  mean over the 30 bodies of the world-frame position error.
    e_joint:  mean |q - q_ref| over the 29 joints.
    """
    local = jnp.linalg.norm(local_positions(robot) - local_positions(ref), axis=-1).mean()
    world = jnp.linalg.norm(robot.pos - ref.pos, axis=-1).mean()
    return {"e_pos_l": local, "e_pos_g": world, "e_joint": jnp.abs(q - q_ref).mean()}


def _rot_angle_sq(mat_a: jax.Array, mat_b: jax.Array) -> jax.Array:
    """[..] squared rotation angle of R_a^T R_b for [.., 3, 3] matrices."""
    rel = jnp.einsum("...ji,...jk->...ik", mat_a, mat_b)
    cos = 0.5 * (jnp.trace(rel, axis1=-2, axis2=-1) - 1.0)
    return jnp.arccos(jnp.clip(cos, -1.0 + 1e-6, 1.0 - 1e-6)) ** 2


def _local_mats(bodies: BodyState) -> jax.Array:
    """[30, 3, 3] each body's orientation in its root frame."""
    return jnp.einsum("ji,bjk->bik", bodies.mat[0], bodies.mat)


def support_distance(points: jax.Array, active: jax.Array, c: jax.Array) -> jax.Array:
    """How far (m, >= 0) the 2-D point c lies outside the convex hull of the active
    points ([P, 2], mask [P]); 0 inside, and 0 when fewer than two points are active.

    Hull edges are the ordered pairs (i, j) of active points with every other
    active point on their left; the distance is the largest outward distance to
    an edge line (exact along the edges, a slight underestimate near corners).
    """
    d = points[None, :, :] - points[:, None, :]  # [i, j, 2] = p_j - p_i
    # cross[i, j, k] = (p_j - p_i) x (p_k - p_i): > 0 when p_k is left of edge i -> j
    cross = d[:, :, None, 0] * d[:, None, :, 1] - d[:, :, None, 1] * d[:, None, :, 0]
    others_left = jnp.all((cross >= -1e-9) | ~active[None, None, :], axis=-1)
    length = jnp.linalg.norm(d, axis=-1)
    edge = active[:, None] & active[None, :] & (length > 1e-6) & others_left
    to_c = c[None, :] - points  # [i, 2]
    outward = -(d[..., 0] * to_c[:, None, 1] - d[..., 1] * to_c[:, None, 0]) / jnp.maximum(
        length, 1e-6)
    dist = jnp.max(jnp.where(edge, outward, -jnp.inf))
    return jnp.where(jnp.any(edge), jnp.maximum(dist, 0.0), 0.0)


def tracking_reward(x: dict, cfg: RewardConfig,
                    safety_weight: jax.Array) -> tuple[jax.Array, dict[str, jax.Array]]:
    """The tracking reward (RewardConfig docstring): (total, {term: weighted value}).

    x: robot, ref (BodyState); q, q_ref [29]; joint_range [29, 2]; com, ref_com [3];
    foot_contact, ref_foot_contact [2] (0/1); sole_xy [2, 4, 2] (robot sole spheres);
    foot_linvel [2, 3] (robot feet, world); action, last_action [29]; torque [29];
    fall (bool); safety (safety_terms).
    """
    robot, ref = x["robot"], x["ref"]
    kernel = lambda e2, sigma: jnp.exp(-e2 / sigma ** 2)
    local_err2 = jnp.sum((local_positions(robot) - local_positions(ref)) ** 2, -1).mean()
    t = {"alive": jnp.asarray(cfg.alive, jnp.float32)}
    t["body_pos"] = cfg.body_pos * kernel(local_err2, cfg.body_pos_sigma)
    t["body_rot"] = cfg.body_rot * kernel(
        _rot_angle_sq(_local_mats(robot), _local_mats(ref)).mean(), cfg.body_rot_sigma)
    t["body_lin_vel"] = cfg.body_lin_vel * kernel(
        jnp.sum((robot.linvel - ref.linvel) ** 2, -1).mean(), cfg.body_lin_vel_sigma)
    t["body_ang_vel"] = cfg.body_ang_vel * kernel(
        jnp.sum((robot.angvel - ref.angvel) ** 2, -1).mean(), cfg.body_ang_vel_sigma)
    t["anchor_pos"] = cfg.anchor_pos * kernel(jnp.sum((robot.pos[0] - ref.pos[0]) ** 2),
                                              cfg.anchor_pos_sigma)
    t["anchor_rot"] = cfg.anchor_rot * kernel(_rot_angle_sq(robot.mat[0], ref.mat[0]),
                                              cfg.anchor_rot_sigma)
    t["joint_pos"] = cfg.joint_pos * kernel(jnp.mean((x["q"] - x["q_ref"]) ** 2),
                                            cfg.joint_pos_sigma)
    # HuB balance shaping.
    t["com"] = cfg.com * kernel(jnp.sum((x["com"][:2] - x["ref_com"][:2]) ** 2), cfg.com_sigma)
    active = jnp.repeat(x["foot_contact"] > 0, 4)
    t["support"] = cfg.support * support_distance(x["sole_xy"].reshape(8, 2), active,
                                                  x["com"][:2])
    t["foot_contact"] = cfg.foot_contact * jnp.mean(
        (x["foot_contact"] > 0) == (x["ref_foot_contact"] > 0))
    t["stance_slip"] = cfg.stance_slip * jnp.sum(
        x["ref_foot_contact"] * jnp.sum(x["foot_linvel"][:, :2] ** 2, -1))
    # Regularisers.
    t["action_rate"] = cfg.action_rate * jnp.sum((x["action"] - x["last_action"]) ** 2)
    lo, hi = x["joint_range"][:, 0], x["joint_range"][:, 1]
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo) * cfg.soft_limit
    excess = jnp.maximum(jnp.abs(x["q"] - mid) - half, 0.0)
    t["joint_limit"] = cfg.joint_limit * jnp.sum(excess)
    t["torque"] = cfg.torque * jnp.sum(x["torque"] ** 2)
    # Safety cost (Baseline* + Safety(w)), 0 unless params["safety_weight"] > 0.
    s = x["safety"]
    cost = (cfg.safety_termination * x["fall"].astype(jnp.float32)
            + cfg.safety_lin_vel * (1.0 - s["base_lin_vel"])
            + cfg.safety_ang_vel * (1.0 - s["base_ang_vel"]))
    t["safety_cost"] = -safety_weight * cfg.safety_scale * cost
    return sum(t.values()), t


def safety_terms(qpos: jax.Array, qvel: jax.Array, ref_qpos: jax.Array,
                 ref_qvel: jax.Array, cfg: RewardConfig) -> dict[str, jax.Array]:
    """Unweighted per-step stabilisation kernels for the residual's reward, in (0, 1].

    base_lin_vel, base_ang_vel: the paper's (Table 4): the base's horizontal linear
        velocity and its angular velocity, both in the base frame, against zero. They
        reward a still base, so a residual earns them by holding back every motion
        that moves the base, also where the reference alone is safe.
    base_lin_vel_motion, base_ang_vel_motion: the same velocities against the
        reference motion's own (each in its own base frame). A reference that tracks
        its motion earns them fully, so they pay a correction only where the robot
        leaves the motion: under a load, a push, or on the way to a fall.
    """
    lin = _base_lin_vel(qpos, qvel)
    ang = qvel[3:6]  # already in the base frame
    lin_err = lin - _base_lin_vel(ref_qpos, ref_qvel)
    ang_err = ang - ref_qvel[3:6]
    kernel = lambda e, sigma: jnp.exp(-jnp.sum(e ** 2) / sigma ** 2)
    return {"base_lin_vel": kernel(lin[:2], cfg.lin_vel_sigma),
            "base_ang_vel": kernel(ang, cfg.ang_vel_sigma),
            "base_lin_vel_motion": kernel(lin_err[:2], cfg.lin_vel_sigma),
            "base_ang_vel_motion": kernel(ang_err, cfg.ang_vel_sigma)}


def _base_lin_vel(qpos: jax.Array, qvel: jax.Array) -> jax.Array:
    """The free joint's linear velocity [3], world -> base frame."""
    return qvel[:3] @ quat_to_mat(qpos[3:7])


def fall_tests(robot: BodyState, ref: BodyState, cfg: TerminationConfig,
               tilt_body: int) -> dict[str, jax.Array]:
    """Each enabled fall test (TerminationConfig docstring) as a bool scalar."""
    out = {}
    if cfg.height:
        z, z_ref = robot.pos[0, 2], ref.pos[0, 2]
        out["height"] = (z < cfg.min_height) | (z < z_ref - cfg.max_height_drop)
    if cfg.tilt:
        up, up_ref = robot.mat[tilt_body, :, 2], ref.mat[tilt_body, :, 2]
        out["tilt"] = jnp.dot(up, up_ref) < jnp.cos(cfg.max_tilt)
    if cfg.anchor:
        out["anchor"] = jnp.linalg.norm(robot.pos[0] - ref.pos[0]) > cfg.max_anchor_error
    if cfg.contact:
        out["contact"] = jnp.any(robot.fall < cfg.contact_margin)
    return out


def is_fall(tests: dict[str, jax.Array]) -> jax.Array:
    fall = jnp.zeros((), bool)
    for value in tests.values():
        fall = fall | value
    return fall
