"""Per-motion task sampling (issue 3 section 2 / AMS): support foot, floating-foot
target, pelvis height, upper-body offsets. Pure function of a key; vmap it."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ressafe_jax.motions.robot import Robot


class Task(NamedTuple):
    """One motion's targets (world frame; the support foot at its home pose)."""
    support: jax.Array  # [] int32, 0 left, 1 right
    target: jax.Array  # [3] floating-foot site target, world (after the reach clamp)
    target_sampled: jax.Array  # [3] before the reach clamp
    pelvis_height: jax.Array  # [] pelvis-origin height target (clamped to reachable)
    pelvis_height_sampled: jax.Array  # [] before the clamp
    upper_body: jax.Array  # [17] waist + arm joint targets (rad), constants.UPPER_BODY_JOINTS


def sample_task(robot: Robot, key: jax.Array, p: dict) -> Task:
    """p: traced_params(config)['sampling']. Target offsets are measured from the support
    foot's home site; y points away from the support side (outward for the floating foot)."""
    k_side, k_x, k_y, k_z, k_h, k_ub = jax.random.split(key, 6)
    u = lambda k, r: jax.random.uniform(k, (), minval=r[0], maxval=r[1])  # noqa: E731
    support = (jax.random.uniform(k_side) >= p["p_left_support"]).astype(jnp.int32)
    away = jnp.where(support == 0, -1.0, 1.0)  # floating foot right of a left support, ...
    base = jnp.asarray(robot.foot_home_pos, jnp.float32)[support]
    target = jnp.stack([base[0] + u(k_x, p["float_x"]),
                        base[1] + away * u(k_y, p["float_y"]),
                        robot.floor_z + u(k_z, p["float_z"])])
    target_sampled = target
    h = u(k_h, p["pelvis_height"])
    h_clamped = jnp.clip(h, p["pelvis_height"][0],
                         robot.pelvis_height_max - p["pelvis_height_margin"])
    # Reach clamp: a target farther from the floating hip than the leg can reach is pulled
    # onto that sphere. The hip is estimated for a pelvis over the support foot at the
    # sampled height: hip_offset to the floating side, hip_drop below the pelvis origin.
    hip = jnp.stack([base[0], base[1] + away * p["hip_offset"], h_clamped - p["hip_drop"]])
    rel = target - hip
    dist = jnp.linalg.norm(rel)
    target = hip + rel * jnp.minimum(1.0, p["max_reach"] / jnp.maximum(dist, 1e-6))
    target = target.at[2].set(jnp.maximum(target[2], robot.floor_z + p["float_z"][0]))
    lo = jnp.asarray(robot.q_lo[robot.upper_idx], jnp.float32)
    hi = jnp.asarray(robot.q_hi[robot.upper_idx], jnp.float32)
    home = jnp.asarray(robot.q_home[robot.upper_idx], jnp.float32)
    off = jax.random.uniform(k_ub, home.shape, minval=-1.0, maxval=1.0)
    ub = jnp.clip(home + off * p["upper_body_fraction"] * 0.5 * (hi - lo), lo, hi)
    return Task(support=support, target=target, target_sampled=target_sampled,
                pelvis_height=h_clamped,
                pelvis_height_sampled=h, upper_body=ub)
