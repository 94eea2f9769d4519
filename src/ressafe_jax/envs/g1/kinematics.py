"""Rigid-body kinematics of the G1 (robot and reference) and the reference motion's state.

Conventions: quaternions are (w, x, y, z); a rotation matrix R maps body-frame
vectors to the world (v_world = R v_body); for row-vector batches `v @ R` is
R^T v, i.e. world -> body. Bodies are in `constants.BODIES` order (pelvis
first), 30 of them; hinge j (0..28) is qpos[7+j], qvel[6+j].

`body_state` is this robot's forward kinematics, written for speed and small
compiled programs (it replaces `mjx.kinematics`, which also poses every geom and
site, and MJX's com_pos + com_vel tree passes for velocities; tests check it
against MuJoCo): one gather-and-compose per tree level for the poses, and
the body velocities without a tree pass: with the hinge world axes a_j,
anchors x_j and rates qd_j, and the 0/1 ancestor matrix A[b, j] (hinge j moves body b),

    omega_b = omega_root + sum_j A[b, j] a_j qd_j
    v_b     = v_root + omega_root x (p_b - p_root) + sum_j A[b, j] qd_j a_j x (p_b - x_j)

(world frame, v_b at the body frame's origin p_b): two small matrix products.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from ressafe_jax.envs.g1.system import G1System

GRAVITY_DIR = (0.0, 0.0, -1.0)


# --- rotations -------------------------------------------------------------------------

def quat_to_mat(q: jax.Array) -> jax.Array:
    """[..., 4] unit quaternion -> [..., 3, 3] rotation matrix."""
    q = q / jnp.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return jnp.stack([jnp.stack(r, -1) for r in rows], -2)


def quat_conj(q: jax.Array) -> jax.Array:
    return q * jnp.array([1.0, -1.0, -1.0, -1.0], q.dtype)


def quat_mul(a: jax.Array, b: jax.Array) -> jax.Array:
    """Hamilton product a * b (apply b, then a)."""
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return jnp.stack([aw * bw - ax * bx - ay * by - az * bz,
                      aw * bx + ax * bw + ay * bz - az * by,
                      aw * by - ax * bz + ay * bw + az * bx,
                      aw * bz + ax * by - ay * bx + az * bw], -1)


def quat_to_rotvec(q: jax.Array) -> jax.Array:
    """[..., 4] -> [..., 3] axis * angle of the shorter rotation (q and -q alike)."""
    q = q / jnp.linalg.norm(q, axis=-1, keepdims=True)
    q = jnp.where(q[..., :1] < 0, -q, q)
    sin_half = jnp.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * jnp.arctan2(sin_half, q[..., :1])
    # angle / sin(angle/2) -> 2 as the angle -> 0
    scale = jnp.where(sin_half > 1e-8, angle / jnp.maximum(sin_half, 1e-8), 2.0)
    return q[..., 1:] * scale


def heading_mat(rot: jax.Array) -> jax.Array:
    """[..., 3, 3] -> the yaw-only rotation with the same heading (x axis projected on xy)."""
    yaw = jnp.arctan2(rot[..., 1, 0], rot[..., 0, 0])
    c, s = jnp.cos(yaw), jnp.sin(yaw)
    zero, one = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack([jnp.stack([c, -s, zero], -1), jnp.stack([s, c, zero], -1),
                      jnp.stack([zero, zero, one], -1)], -2)


def mat_to_6d(rot: jax.Array) -> jax.Array:
    """[..., 3, 3] -> [..., 6]: the first two columns (Zhou et al.'s 6D rotation)."""
    return jnp.concatenate([rot[..., :, 0], rot[..., :, 1]], -1)


def projected_gravity(root_quat: jax.Array) -> jax.Array:
    """Unit gravity direction in the root frame, [3] (= (0, 0, -1) upright)."""
    return jnp.asarray(GRAVITY_DIR) @ quat_to_mat(root_quat)


# --- reference motion ------------------------------------------------------------------

def differentiate_qpos(qa: jax.Array, qb: jax.Array, q: jax.Array, dt: jax.Array) -> jax.Array:
    """qvel [35] that moves qa to qb in dt, with the free joint's angular
    velocity expressed in the local frame of q (MuJoCo's qvel convention)."""
    lin = (qb[:3] - qa[:3]) / dt
    rel = quat_mul(quat_conj(qa[3:7]), qb[3:7])  # rotation qa -> qb in qa's frame
    ang_world = quat_to_mat(qa[3:7]) @ (quat_to_rotvec(rel) / dt)
    ang = ang_world @ quat_to_mat(q[3:7])
    joints = (qb[7:] - qa[7:]) / dt
    return jnp.concatenate([lin, ang, joints])


def motion_state(qpos: jax.Array, length: jax.Array, fps: float, motion: jax.Array,
                 frame: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(qpos [36], qvel [35]) of `motion` at `frame` (clipped to its valid frames);
    qvel by central differences (one-sided at the ends).

    qpos: [M, F, 36] motion set, length: [M] valid frames.
    """
    last = jnp.maximum(length[motion] - 1, 0)
    f = jnp.clip(frame, 0, last)
    lo, hi = jnp.maximum(f - 1, 0), jnp.minimum(f + 1, last)
    q, qa, qb = qpos[motion, f], qpos[motion, lo], qpos[motion, hi]
    dt = jnp.maximum(hi - lo, 1).astype(jnp.float32) / fps
    return q, differentiate_qpos(qa, qb, q, dt)


# --- bodies -----------------------------------------------------------------------------

@struct.dataclass
class BodyState:
    """World-frame state of the 30 bodies (constants.BODIES order).

    pos [30, 3] m, quat [30, 4], mat [30, 3, 3], linvel [30, 3] m/s (of the body
    frame's origin), angvel [30, 3] rad/s, plus floor clearances (m, lowest point
    of the geom above z = 0): fall [G] of the fall detectors, feet [2, 4] of the
    sole spheres (left, right), whose centres (world) are soles [2, 4, 3].
    """

    pos: jax.Array
    quat: jax.Array
    mat: jax.Array
    linvel: jax.Array
    angvel: jax.Array
    fall: jax.Array
    feet: jax.Array
    soles: jax.Array


def rotate(q: jax.Array, v: jax.Array) -> jax.Array:
    """Rotates v [..., 3] by unit quaternion q [..., 4]."""
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * jnp.cross(u, v)
    return v + w * t + jnp.cross(u, t)


def axis_angle_quat(axis: jax.Array, angle: jax.Array) -> jax.Array:
    half = 0.5 * angle[..., None]
    return jnp.concatenate([jnp.cos(half), axis * jnp.sin(half)], -1)


def forward_kinematics(system: G1System, qpos: jax.Array):
    """World poses of the 30 bodies and the hinge axes/anchors from qpos [36].

    Level by level down the tree (depth 10 for the G1): each level is one gather
    of the parents' poses and one batched compose, in the same way as MuJoCo's
    mj_kinematics (body offset, then the hinge rotation about its anchor).
    Returns pos [30, 3], quat [30, 4], hinge anchor [29, 3], hinge axis [29, 3].
    """
    body_pos, body_quat = jnp.asarray(system.body_pos[1:]), jnp.asarray(system.body_quat[1:])
    jnt_axis, jnt_pos = jnp.asarray(system.jnt_axis), jnp.asarray(system.jnt_pos)
    # Pose of body k (k >= 1) in its parent's frame.
    local_quat = quat_mul(body_quat, axis_angle_quat(jnt_axis, qpos[7:] - system.qpos0))
    local_pos = body_pos + rotate(body_quat, jnt_pos) - rotate(local_quat, jnt_pos)
    n = len(system.body_ids)
    root_quat = qpos[3:7] / jnp.linalg.norm(qpos[3:7])
    pos = jnp.zeros((n, 3), qpos.dtype).at[0].set(qpos[:3])
    quat = jnp.zeros((n, 4), qpos.dtype).at[0].set(root_quat)
    for bodies, parents in system.levels:
        parent_quat = quat[parents]
        pos = pos.at[bodies].set(pos[parents] + rotate(parent_quat, local_pos[bodies - 1]))
        quat = quat.at[bodies].set(quat_mul(parent_quat, local_quat[bodies - 1]))
    anchor = pos[1:] + rotate(quat[1:], jnt_pos)
    axis = rotate(quat[1:], jnt_axis)
    return pos, quat, anchor, axis


def body_velocities(system: G1System, qvel: jax.Array, pos: jax.Array, root_mat: jax.Array,
                    anchor: jax.Array, axis: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Body linear/angular velocities [30, 3] (world) from the hinge world axes and
    anchors [29, 3] (see module docstring)."""
    anc = jnp.asarray(system.ancestors)
    spin = axis * qvel[6:, None]  # [29, 3] a_j qd_j
    w_root = root_mat @ qvel[3:6]
    w_chain = anc @ spin  # [30, 3]
    angvel = w_root + w_chain
    linvel = (qvel[:3] + jnp.cross(w_root, pos - pos[0]) + jnp.cross(w_chain, pos)
              - anc @ jnp.cross(spin, anchor))
    return linvel, angvel


def body_state(system: G1System, qpos: jax.Array, qvel: jax.Array) -> BodyState:
    """Kinematics of one configuration (qpos [36], qvel [35]). Masses and CoMs
    do not move body frames, so randomised models share it."""
    pos, quat, anchor, axis = forward_kinematics(system, qpos)
    mat = quat_to_mat(quat)
    linvel, angvel = body_velocities(system, qvel, pos, mat[0], anchor, axis)

    b = system.fall_geom_body
    centre = pos[b] + rotate(quat[b], jnp.asarray(system.fall_geom_pos))
    axis_z = rotate(quat[b], jnp.asarray(system.fall_geom_axis))[:, 2]
    # lowest point of a sphere (half = 0) or a capsule along its axis
    fall = (centre[:, 2] - jnp.asarray(system.fall_geom_radius)
            - jnp.asarray(system.fall_geom_half) * jnp.abs(axis_z))
    f = system.foot_geom_body
    soles = pos[f] + rotate(quat[f], jnp.asarray(system.foot_geom_pos))
    feet = soles[..., 2] - jnp.asarray(system.foot_geom_radius)
    return BodyState(pos=pos, quat=quat, mat=mat, linvel=linvel, angvel=angvel,
                     fall=fall, feet=feet, soles=soles)


def center_of_mass(bodies: BodyState, body_mass: jax.Array, body_ipos: jax.Array,
                   body_ids: jax.Array) -> jax.Array:
    """Whole-body CoM [3] (world) from body frames and (possibly randomised)
    body_mass [nbody], body_ipos [nbody, 3] (body frame) of the model."""
    mass = body_mass[body_ids]
    xipos = bodies.pos + jnp.einsum("bij,bj->bi", bodies.mat, body_ipos[body_ids])
    return (mass[:, None] * xipos).sum(0) / mass.sum()
