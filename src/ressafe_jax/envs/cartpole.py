"""Cart-pole in pure JAX: the paper's running example (Section 3, Fig. 3).

State x = [p, theta, p_dot, theta_dot] (m, rad, m/s, rad/s); theta = 0 is upright.
One input u in [-1, 1], applied as a force F = max_force * u on the cart.
Parameters are those of the discriminating-hyperplane paper (L4DC 2024): cart
1.0 kg, pole 0.1 kg, pole half-length 0.5 m, maximum force 30 N, dt 0.02 s.

Task: reach p = 0.6 with the pole upright. Constraint: c(x) = 0.5 - p >= 0;
info["unsafe"] flags c(x) < 0. The env itself does not stop at the constraint
(the reference policy ignores it); safety filters end episodes on it.

Initial states (documented distribution, inside the constraint set):
p ~ U(init_position), theta ~ U(-init_noise, init_noise), p_dot, theta_dot ~
U(-v, v) with v = init_velocity (init_noise when None). The defaults are
p ~ U(-0.4, 0.4), theta, p_dot, theta_dot ~ U(-0.05, 0.05); the cart-pole
tasks (`tasks.cartpole.TRAIN_START`) train from a wider one.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from ressafe_jax.config import check
from ressafe_jax.envs.base import Env, State


@dataclasses.dataclass(frozen=True)
class CartPoleConfig:
    cart_mass: float = 1.0  # kg
    pole_mass: float = 0.1  # kg
    pole_half_length: float = 0.5  # m
    max_force: float = 30.0  # N, force at |u| = 1
    dt: float = 0.02  # s
    gravity: float = 9.81  # m/s^2
    target_position: float = 0.6  # m, task goal
    constraint_position: float = 0.5  # m, c(x) = 0.5 - p
    init_position: tuple[float, float] = (-0.4, 0.4)  # U(lo, hi) for p
    init_noise: float = 0.05  # U(-a, a) for theta (and p_dot, theta_dot: init_velocity)
    init_velocity: float | None = None  # U(-v, v) for p_dot and theta_dot; None: init_noise
    max_angle: float = 0.8  # rad; beyond it the pole has fallen and the episode ends
    max_position: float = 2.4  # m; beyond it the cart left the track
    episode_length: int = 250  # steps (5 s)
    velocity_cost: float = 0.01  # weight of p_dot^2 + theta_dot^2 in the task cost
    # A narrow well at the target, w * (1 - exp(-(e / width)^2)) with e = p - target:
    # the L1 term's slope is the same at 0.3 m and at 0.03 m from the goal, and PPO
    # settles wherever its noise hides that last slope; the well makes the final
    # centimetres worth as much as the approach (0 here; the cart-pole tasks set it).
    precision_cost: float = 0.0
    precision_width: float = 0.05  # m
    # reward = alive_reward - cost: it must exceed the cost of every state a start can
    # reach, else ending the episode (dropping the pole) pays more than going on.
    alive_reward: float = 1.0

    def __post_init__(self):
        for name in ("cart_mass", "pole_mass", "pole_half_length", "max_force", "dt",
                     "max_angle", "max_position", "episode_length", "precision_width"):
            check(getattr(self, name) > 0, name, f"must be positive, got {getattr(self, name)}")
        lo, hi = self.init_position
        check(lo <= hi, "init_position", f"needs lo <= hi, got {self.init_position}")
        check(hi < self.constraint_position, "init_position",
              "initial states must lie inside the constraint set p <= constraint_position")
        check(self.precision_cost >= 0, "precision_cost",
              f"must be >= 0, got {self.precision_cost}")
        check(self.init_noise >= 0, "init_noise", f"must be >= 0, got {self.init_noise}")
        check(self.init_velocity is None or self.init_velocity >= 0, "init_velocity",
              f"must be >= 0, got {self.init_velocity}")

    @property
    def velocity_noise(self) -> float:
        return self.init_noise if self.init_velocity is None else self.init_velocity


def start_vector(config: CartPoleConfig) -> jax.Array:
    """The config's start distribution as [p_lo, p_hi, theta_max, v_max] (`reset_to`)."""
    lo, hi = config.init_position
    return jnp.array([lo, hi, config.init_noise, config.velocity_noise], jnp.float32)


def task_cost(x: jax.Array, u: jax.Array, target: float, velocity_cost: float = 0.01,
              precision_cost: float = 0.0, precision_width: float = 0.05) -> jax.Array:
    """Running cost g(x, u): distance to the goal (and the well at it), pole tilt,
    speed and effort."""
    p, theta, p_dot, theta_dot = x[0], x[1], x[2], x[3]
    well = precision_cost * (1.0 - jnp.exp(-jnp.square((p - target) / precision_width)))
    return (jnp.abs(p - target) + well + theta**2
            + velocity_cost * (p_dot**2 + theta_dot**2) + 0.01 * jnp.sum(u**2))


class CartPole(Env):
    """Cart-pole with the env interface. obs entries all hold the state x."""

    def __init__(self, config: CartPoleConfig = CartPoleConfig()):
        self.config = config

    @property
    def action_size(self) -> int:
        return 1

    def dynamics(self, x: jax.Array, u: jax.Array) -> jax.Array:
        """dx/dt of the classic (Barto et al.) cart-pole, force F = max_force * u."""
        c = self.config
        _, theta, p_dot, theta_dot = x
        total = c.cart_mass + c.pole_mass
        force = c.max_force * u[0]
        sin, cos = jnp.sin(theta), jnp.cos(theta)
        temp = (force + c.pole_mass * c.pole_half_length * theta_dot**2 * sin) / total
        theta_acc = (c.gravity * sin - cos * temp) / (
            c.pole_half_length * (4.0 / 3.0 - c.pole_mass * cos**2 / total))
        p_acc = temp - c.pole_mass * c.pole_half_length * theta_acc * cos / total
        return jnp.array([p_dot, theta_dot, p_acc, theta_acc])

    def _obs(self, x: jax.Array) -> dict[str, jax.Array]:
        return {"actor": x, "critic": x, "safety_actor": x, "safety_critic": x}

    def _unsafe(self, x: jax.Array) -> jax.Array:
        return x[0] > self.config.constraint_position

    def reset(self, key: jax.Array) -> State:
        return self.reset_to(key)

    def reset_to(self, key: jax.Array, start: jax.Array | None = None) -> State:
        """`reset` from the start distribution `start` = [p_lo, p_hi, theta_max, v_max]
        (`start_vector`; an array, so that one program can play episodes of several
        start sets) instead of the config's; None: the config's."""
        c = self.config
        if start is None:
            start = start_vector(c)
        k_p, k_rest = jax.random.split(key)
        p = jax.random.uniform(k_p, (), minval=start[0], maxval=start[1])
        # One U(-1, 1) draw scaled per entry: the same key gives the same start shape
        # whatever the widths (paired starts across distributions).
        scale = jnp.stack([start[2], start[3], start[3]])
        rest = scale * jax.random.uniform(k_rest, (3,), minval=-1.0, maxval=1.0)
        x = jnp.concatenate([p[None], rest])
        zero = jnp.zeros(())
        metrics = {"task_cost": zero, "position": p, "constraint": c.constraint_position - p}
        info = {"unsafe": self._unsafe(x)}
        return State(data=x, obs=self._obs(x), reward=zero, done=zero, metrics=metrics, info=info)

    def step(self, state: State, action: jax.Array) -> State:
        c = self.config
        u = jnp.clip(action, -1.0, 1.0)
        x = state.data
        # Semi-implicit Euler: velocities first, positions with the new velocities.
        acc = self.dynamics(x, u)[2:]
        vel = x[2:] + c.dt * acc
        pos = x[:2] + c.dt * vel
        x_next = jnp.concatenate([pos, vel])
        cost = task_cost(x_next, u, c.target_position, c.velocity_cost, c.precision_cost,
                         c.precision_width)
        fallen = (jnp.abs(x_next[1]) > c.max_angle) | (jnp.abs(x_next[0]) > c.max_position)
        metrics = {"task_cost": cost, "position": x_next[0],
                   "constraint": c.constraint_position - x_next[0]}
        info = {**state.info, "unsafe": self._unsafe(x_next)}
        return state.replace(data=x_next, obs=self._obs(x_next), reward=c.alive_reward - cost,
                             done=fallen.astype(jnp.float32), metrics=metrics, info=info)
