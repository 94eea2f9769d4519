"""Observation terms of the G1 tracking env and their layout.

Proprioception (93, deployable; the paper's "history state term"):
  dof_pos   29  q - default_pose (rad)
  dof_vel   29  qd (rad/s)
  ang_vel    3  base angular velocity in the pelvis (= IMU) frame, qvel[3:6] (rad/s)
  gravity    3  projected gravity, unit vector in the pelvis frame
  action    29  last applied action (the env's action units)

Rigid bodies (447, privileged; the paper's critic table), in the frame F of the
root (ObservationConfig.body_frame: "heading" = the root's yaw-only frame,
default, or "root"):
  position          87  29 non-root bodies: R_F^T (p_b - p_root)
  rotation         180  30 bodies: 6D (first two columns) of R_F^T R_b
  linear velocity   90  30 bodies: R_F^T v_b (m/s, body frame origin)
  angular velocity  90  30 bodies: R_F^T omega_b

Reference command (29 K + 7 = 65 for K = 2), from the motion, deployable:
  joints        29 K  reference q - default_pose at frames t+1..t+K
  root height      1  reference pelvis z at t+1 (m)
  root rotation    6  6D of R_root^T R_root_ref at t+1 (reference relative to robot)

Entries (dims for K = 2):
  actor          = proprio_t (93) + command (65)                                      = 158
  critic         = bodies (447) + proprio_t, proprio_{t-1} (186) + command (65)
                   + reference root position in the robot root frame (3)              = 701
  safety_actor   = proprio_t (93); a filter appends a_ref (29)                  -> 122
  safety_history = proprio_t, proprio_{t-1} (186), deployable; + a_ref         -> 215
  safety_critic  = bodies (447) + applied action (29) + proprio_t, proprio_{t-1} (186)
                 = 662; a filter appends a_ref (29)                            -> 691 = 505 + 93 x 2
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ressafe_jax.robot.kinematics import BodyState
from ressafe_jax.robot.rotations import heading_mat, mat_to_6d, projected_gravity

PROPRIO_DIM = 93
BODY_DIM = 87 + 180 + 90 + 90  # 447
HISTORY_STEPS = 2


def command_dim(command_frames: int) -> int:
    return 29 * command_frames + 7


def obs_dims(command_frames: int = 2) -> dict[str, int]:
    """Flat size of each observation entry."""
    cmd = command_dim(command_frames)
    return {"actor": PROPRIO_DIM + cmd,
            "critic": BODY_DIM + HISTORY_STEPS * PROPRIO_DIM + cmd + 3,
            "safety_actor": PROPRIO_DIM,
            "safety_history": HISTORY_STEPS * PROPRIO_DIM,
            "safety_critic": BODY_DIM + 29 + HISTORY_STEPS * PROPRIO_DIM}


def proprio(qpos: jax.Array, qvel: jax.Array, last_action: jax.Array,
            default_pose: jax.Array) -> jax.Array:
    """[93] proprioception (see module docstring)."""
    return jnp.concatenate([qpos[7:] - default_pose, qvel[6:], qvel[3:6],
                            projected_gravity(qpos[3:7]), last_action])


def body_features(bodies: BodyState, frame: str) -> jax.Array:
    """[447] rigid-body features in the root's heading or full frame."""
    root = bodies.mat[0]
    rot_f = heading_mat(root) if frame == "heading" else root
    pos = (bodies.pos[1:] - bodies.pos[0]) @ rot_f
    rot = mat_to_6d(jnp.einsum("ji,bjk->bik", rot_f, bodies.mat))
    return jnp.concatenate([pos.reshape(-1), rot.reshape(-1),
                            (bodies.linvel @ rot_f).reshape(-1),
                            (bodies.angvel @ rot_f).reshape(-1)])


def command(ref_joints: jax.Array, ref_root_pos: jax.Array, ref_root_mat: jax.Array,
            root_mat: jax.Array, default_pose: jax.Array) -> jax.Array:
    """[29 K + 7] reference command. ref_joints: [K, 29] joint angles at t+1..t+K;
    ref_root_pos [3], ref_root_mat [3, 3]: reference pelvis at t+1; root_mat: robot pelvis."""
    rel = root_mat.T @ ref_root_mat
    return jnp.concatenate([(ref_joints - default_pose).reshape(-1), ref_root_pos[2:3],
                            mat_to_6d(rel)])


def finite(x: jax.Array) -> jax.Array:
    """NaN -> 0, +-inf -> +-1e6: observations stay finite whatever the physics did."""
    return jnp.nan_to_num(x, nan=0.0, posinf=1e6, neginf=-1e6)
