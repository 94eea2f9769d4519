"""Tracking errors, the default tracking reward, safety terms and fall tests.

`tracking_reward` is the one function to replace for a full tracking reward;
everything it may need is in the env's info["tracking"] (see tracking.py).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ressafe_jax.envs.g1.config import RewardConfig, TerminationConfig
from ressafe_jax.envs.g1.kinematics import BodyState, quat_to_mat


def local_positions(bodies: BodyState) -> jax.Array:
    """[30, 3] body positions relative to the root, in the root frame (root row = 0)."""
    return (bodies.pos - bodies.pos[0]) @ bodies.mat[0]


def tracking_errors(robot: BodyState, ref: BodyState, q: jax.Array,
                    q_ref: jax.Array) -> dict[str, jax.Array]:
    """Scalar errors (m, rad) of robot vs reference.

    e_pos_l:  mean over the 30 bodies of |local_b - local_b^ref| (root-relative
              positions in each one's root frame; the root's own term is 0, as
              in PHC/HuB's mpjpe-l), the paper's E_pos-l.
    e_pos_g:  mean over the 30 bodies of the world-frame position error.
    e_joint:  mean |q - q_ref| over the 29 joints.
    """
    local = jnp.linalg.norm(local_positions(robot) - local_positions(ref), axis=-1).mean()
    world = jnp.linalg.norm(robot.pos - ref.pos, axis=-1).mean()
    return {"e_pos_l": local, "e_pos_g": world, "e_joint": jnp.abs(q - q_ref).mean()}


def tracking_reward(errors: dict[str, jax.Array],
                    cfg: RewardConfig) -> tuple[jax.Array, dict[str, jax.Array]]:
    """Default reward (RewardConfig docstring): alive + exp(-E/sigma) tracking terms."""
    terms = {"alive": jnp.asarray(cfg.alive, jnp.float32),
             "body_pos": cfg.body_weight * jnp.exp(-errors["e_pos_l"] / cfg.body_sigma),
             "joint_pos": cfg.joint_weight * jnp.exp(-errors["e_joint"] / cfg.joint_sigma)}
    return sum(terms.values()), terms


def safety_terms(qpos: jax.Array, qvel: jax.Array, cfg: RewardConfig) -> dict[str, jax.Array]:
    """Unweighted per-step terms of the paper's residual reward (Table "Reward
    components"): base linear (xy) and angular velocity stabilisation, base frame."""
    lin = qvel[:3] @ quat_to_mat(qpos[3:7])  # world -> base frame
    ang = qvel[3:6]  # already in the base frame
    return {"base_lin_vel": jnp.exp(-jnp.sum(lin[:2] ** 2) / cfg.lin_vel_sigma ** 2),
            "base_ang_vel": jnp.exp(-jnp.sum(ang ** 2) / cfg.ang_vel_sigma ** 2)}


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
