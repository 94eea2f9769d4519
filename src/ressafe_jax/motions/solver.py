"""Gradient-based IK: Adam (optax) on the trajectory variables, a fixed number of
iterations in one `lax.scan`, joint limits by projection after every step.
One motion per call; the generator vmaps it over the batch."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import optax

from ressafe_jax.motions.costs import TERMS, Trajectory, knot_angles, trajectory_cost
from ressafe_jax.motions.robot import Robot
from ressafe_jax.motions.sampling import Task
from ressafe_jax.motions.timeline import Timeline


def cosine_lr(p: dict, iterations: int):
    lr, lr_end = p["lr"], p["lr_end"]

    def schedule(step):
        u = jnp.minimum(step / max(iterations - 1, 1), 1.0)
        return lr_end + 0.5 * (lr - lr_end) * (1.0 + jnp.cos(jnp.pi * u))
    return schedule


def project(robot: Robot, tl: Timeline, x: Trajectory, margin) -> Trajectory:
    """Keyframes and knot angles into [lo + margin, hi - margin]."""
    lo = jnp.asarray(robot.q_lo, x.k1.dtype) + margin
    hi = jnp.asarray(robot.q_hi, x.k1.dtype) - margin
    x = x._replace(k1=jnp.clip(x.k1, lo, hi), k2=jnp.clip(x.k2, lo, hi))
    q0 = jnp.asarray(robot.q_home, x.k1.dtype)
    qk, delta = knot_angles(tl, q0, x)
    inner = tl.interior_knots
    fixed = qk[inner] - delta[inner]  # the min-jerk part at the interior knots
    return x._replace(delta=jnp.clip(qk[inner], lo, hi) - fixed)


def initial_trajectory(robot: Robot, tl: Timeline) -> Trajectory:
    q0 = jnp.asarray(robot.q_home, jnp.float32)
    return Trajectory(k1=q0, k2=q0, delta=jnp.zeros((len(tl.interior_knots), q0.shape[0]),
                                                   jnp.float32))


def solve(robot: Robot, tl: Timeline, task: Task, p: dict, mask: jax.Array, iterations: int,
          x0: Trajectory | None = None, impl: str = "lean"):
    """Returns (trajectory, cost trace [iterations], cost breakdown (costs.TERMS +
    costs.TRAJECTORY_TERMS) at the last iteration (before its update: no extra kinematics
    trace))."""
    sv = p["solver"]
    opt = optax.adam(cosine_lr(sv, iterations), b2=sv["adam_b2"], eps=sv["adam_eps"])
    x = initial_trajectory(robot, tl) if x0 is None else x0
    state = opt.init(x)
    grad_fn = jax.value_and_grad(
        lambda x, scale: trajectory_cost(robot, tl, x, task, p, mask, impl, scale), has_aux=True)
    com = jnp.asarray([t == "com_box" for t in TERMS])

    def step(carry, it):
        x, state = carry
        # Continuation on the CoM-box weight: from com_ramp_start x its value up to its full
        # value over the first com_ramp_fraction of the iterations (geometric). Starting at
        # full weight froze the pelvis high: the CoM constraint, met first, then blocked the
        # coordinated moves that lower the pelvis (measured: pelvis never below 0.71 m).
        u = jnp.minimum(it / jnp.maximum(sv["com_ramp_fraction"] * iterations, 1.0), 1.0)
        scale = jnp.where(com, sv["com_ramp_start"] ** (1.0 - u), 1.0)
        (cost, parts), g = grad_fn(x, scale)
        updates, state = opt.update(g, state, x)
        x = project(robot, tl, optax.apply_updates(x, updates), sv["limit_margin"])
        return (x, state), (cost, parts)

    (x, _), (trace, parts) = jax.lax.scan(step, (x, state),
                                          jnp.arange(iterations, dtype=jnp.float32))
    return x, trace, parts[-1]
