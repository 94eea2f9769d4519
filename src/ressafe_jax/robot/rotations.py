"""Rotation conventions of the project (pure jnp), shared by the env and the motion generator.

Quaternions are (w, x, y, z), MuJoCo's order; a rotation matrix R maps body-frame
vectors to the world (v_world = R v_body); for row-vector batches `v @ R` is
R^T v, i.e. world -> body. Gravity points along -z.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

GRAVITY_DIR = (0.0, 0.0, -1.0)


def quat_to_mat(q: jax.Array) -> jax.Array:
    """[..., 4] quaternion (normalised first) -> [..., 3, 3] rotation matrix."""
    q = q / jnp.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return jnp.stack([jnp.stack(r, -1) for r in rows], -2)


def mat_to_quat(R: jax.Array) -> jax.Array:
    """[..., 3, 3] rotation matrix -> [..., 4] unit quaternion (w, x, y, z), w >= 0.
    Branches on the largest diagonal term (numerically stable everywhere)."""
    r = lambda i, j: R[..., i, j]  # noqa: E731
    tr = r(0, 0) + r(1, 1) + r(2, 2)
    cands = [
        [1 + tr, r(2, 1) - r(1, 2), r(0, 2) - r(2, 0), r(1, 0) - r(0, 1)],
        [r(2, 1) - r(1, 2), 1 + r(0, 0) - r(1, 1) - r(2, 2), r(0, 1) + r(1, 0), r(0, 2) + r(2, 0)],
        [r(0, 2) - r(2, 0), r(0, 1) + r(1, 0), 1 - r(0, 0) + r(1, 1) - r(2, 2), r(1, 2) + r(2, 1)],
        [r(1, 0) - r(0, 1), r(0, 2) + r(2, 0), r(1, 2) + r(2, 1), 1 - r(0, 0) - r(1, 1) + r(2, 2)],
    ]
    k = jnp.argmax(jnp.stack([tr, r(0, 0), r(1, 1), r(2, 2)], -1), -1)
    cands = jnp.stack([jnp.stack(c, -1) for c in cands], -2)  # [..., 4, 4]
    qv = jnp.take_along_axis(cands, k[..., None, None], -2)[..., 0, :]
    qv = qv / jnp.linalg.norm(qv, axis=-1, keepdims=True)
    return jnp.where(qv[..., :1] < 0, -qv, qv)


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
