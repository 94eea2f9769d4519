"""Domain randomisation of the G1: pure functions over model fields, vmapped over envs.

Each env carries its own randomised model fields in `state.info["randomization"]`
(sampled at reset, so per episode); `step` builds its model with
`apply_fields(nominal_model, fields)` (a `tree_replace`), and since the env is
vmapped, each env simulates its own model. The per-env fields (about 900 floats):

  pair_friction [npair, 5]   floor contact friction (pairs ignore geom_friction)
  body_mass     [nbody]      kg
  body_ipos     [nbody, 3]   CoM in the body frame, m
  body_inertia  [nbody, 3]   principal inertia (in the body_iquat frame), kg m^2
  kp, kv        [nu]         position-actuator gains (gainprm[0] = kp, biasprm[1:3] = -kp, -kv)
  force_limit   [nu]         N m, symmetric actuator force range

Derived constants that MuJoCo computes at compile time from masses
(body_subtreemass, *_invweight0, actuator_acc0) are left nominal, as usual in
MJX randomisation; they only shape constraint softness.

Outside the model: `joint_offset` [nu] (a PD set-point offset) and
`payload_mass` [P] (kg, for logging) live next to the fields in the same dict.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from ressafe_jax.envs.g1.config import PushConfig, RandomizationConfig
from ressafe_jax.envs.g1.system import G1System
from ressafe_jax.robot.rotations import quat_to_mat

Fields = dict[str, jax.Array]


def nominal_fields(system: G1System) -> Fields:
    """The un-randomised values of every per-env field."""
    m = system.mj_model
    return {
        "pair_friction": jnp.asarray(m.pair_friction, jnp.float32),
        "body_mass": jnp.asarray(m.body_mass, jnp.float32),
        "body_ipos": jnp.asarray(m.body_ipos, jnp.float32),
        "body_inertia": jnp.asarray(m.body_inertia, jnp.float32),
        "kp": jnp.asarray(system.kp),
        "kv": jnp.asarray(system.kv),
        "force_limit": jnp.asarray(system.effort),
    }


class _Draws:
    """Slices one flat U(0, 1) draw into the pieces a sampler needs: one RNG call
    (one threefry expansion) instead of one per term, which keeps the compiled
    reset small and fast."""

    def __init__(self, u: jax.Array):
        self.u, self.at = u, 0

    def take(self, shape, lo=0.0, hi=1.0):
        n = int(np.prod(shape))
        x = self.u[self.at:self.at + n].reshape(shape)
        self.at += n
        return lo + (hi - lo) * x


def num_draws(system: G1System, cfg: RandomizationConfig) -> int:
    """Uniform numbers one `sample` consumes."""
    nbody, nu = system.mj_model.nbody, len(system.kp)
    dyn = 1 + nbody + 3 * len(system.com_body_ids) + 4 * nu if cfg.dynamics else 0
    pay = (len(system.payload_body_ids) + (cfg.payload_prob < 1.0)) if cfg.payload else 0
    return dyn + pay


def sample_dynamics(draws: _Draws, fields: Fields, system: G1System,
                    cfg: RandomizationConfig) -> tuple[Fields, jax.Array]:
    """HuB-style dynamics randomisation; returns (fields, joint_offset [nu])."""
    nbody, nu = fields["body_mass"].shape[0], fields["kp"].shape[0]

    mu = draws.take((), *cfg.friction_range)
    feet = jnp.asarray(system.foot_pair_ids)
    friction = fields["pair_friction"].at[feet, :2].set(mu)

    # Scaling a link's mass at fixed shape scales its inertia alike; the world body is massless.
    scale = draws.take((nbody,), *cfg.mass_scale_range).at[0].set(1.0)
    mass = fields["body_mass"] * scale
    inertia = fields["body_inertia"] * scale[:, None]

    com_ids = jnp.asarray(system.com_body_ids)
    shift = draws.take((len(system.com_body_ids), 3), -cfg.com_offset, cfg.com_offset)
    ipos = fields["body_ipos"].at[com_ids].add(shift)

    out = {**fields, "pair_friction": friction, "body_mass": mass, "body_inertia": inertia,
           "body_ipos": ipos,
           "kp": fields["kp"] * draws.take((nu,), *cfg.kp_scale_range),
           "kv": fields["kv"] * draws.take((nu,), *cfg.kv_scale_range),
           "force_limit": fields["force_limit"] * draws.take((nu,), *cfg.strength_scale_range)}
    offset = draws.take((nu,), -cfg.joint_offset, cfg.joint_offset)
    return out, offset


def add_point_masses(fields: Fields, body_iquat: jax.Array, body_ids: jax.Array,
                     masses: jax.Array, points: jax.Array) -> Fields:
    """Adds point masses [P] (kg) at `points` [P, 3] (body frames) of `body_ids` [P].

    The body's mass grows, its CoM moves to the combined CoM and its inertia
    about the new CoM gains the parallel-axis terms of both parts, expressed in
    the body's inertial frame (body_iquat). Only the diagonal is kept: exact
    when a point lies on a principal axis through the CoM, as the payload sites
    do (they sit at the link CoMs, g1_mjcf/README.md).
    """
    m0 = fields["body_mass"][body_ids]
    c0 = fields["body_ipos"][body_ids]
    total = m0 + masses
    com = (m0[:, None] * c0 + masses[:, None] * points) / jnp.maximum(total, 1e-9)[:, None]
    rot = quat_to_mat(body_iquat[body_ids])  # inertial frame -> body frame

    def parallel_axis(m, d):  # diag of m (|d|^2 I - d d^T), d in the inertial frame
        d = jnp.einsum("pij,pi->pj", rot, d)
        return m[:, None] * ((d * d).sum(-1, keepdims=True) - d * d)

    inertia = (fields["body_inertia"][body_ids] + parallel_axis(m0, c0 - com)
               + parallel_axis(masses, points - com))
    return {**fields,
            "body_mass": fields["body_mass"].at[body_ids].set(total),
            "body_ipos": fields["body_ipos"].at[body_ids].set(com),
            "body_inertia": fields["body_inertia"].at[body_ids].set(inertia)}


def sample_payload(draws: _Draws, fields: Fields, system: G1System, max_mass: jax.Array,
                   prob: jax.Array, share_drawn: bool) -> tuple[Fields, jax.Array]:
    """Payload U(0, max_mass) kg on each payload link, all of them with
    probability `prob` (else none); returns (fields, masses [P]).

    share_drawn (static): whether episodes draw the share at all. Configs whose share is
    1 (the evaluation's, the paper's training) skip the draw and keep the program they
    always compiled; a config with a share below 1 draws it, and its traced `prob`
    (params["payload_prob"]) may then take any value in [0, 1], 1 included."""
    ids = jnp.asarray(system.payload_body_ids)
    masses = draws.take((ids.shape[0],)) * max_mass
    if share_drawn:
        masses = jnp.where(draws.take(()) < prob, masses, 0.0)
    iquat = jnp.asarray(system.mj_model.body_iquat, jnp.float32)
    return add_point_masses(fields, iquat, ids, masses, jnp.asarray(system.payload_points)), masses


def sample(key: jax.Array, system: G1System, cfg: RandomizationConfig,
           params: dict[str, jax.Array], uniforms: jax.Array | None = None
           ) -> dict[str, jax.Array | Fields]:
    """One env's randomisation: {"model": fields, "joint_offset": [nu], "payload_mass": [P]}.

    uniforms: optionally the `num_draws` U(0, 1) numbers to use instead of
    drawing them from `key`. With cfg.dynamics and cfg.payload off, the fields
    are exactly nominal.
    """
    if uniforms is None:
        uniforms = jax.random.uniform(key, (max(num_draws(system, cfg), 1),))
    draws = _Draws(uniforms)
    fields = nominal_fields(system)
    nu = fields["kp"].shape[0]
    offset = jnp.zeros((nu,), jnp.float32)
    payload = jnp.zeros((len(system.payload_body_ids),), jnp.float32)
    if cfg.dynamics:
        fields, offset = sample_dynamics(draws, fields, system, cfg)
    if cfg.payload:
        fields, payload = sample_payload(draws, fields, system, params["payload_max_mass"],
                                         params.get("payload_prob", cfg.payload_prob),
                                         cfg.payload_prob < 1.0)
    return {"model": fields, "joint_offset": offset, "payload_mass": payload}


def apply_fields(model: mjx.Model, fields: Fields) -> mjx.Model:
    """The model with one env's randomised fields written in."""
    kp, kv, limit = fields["kp"], fields["kv"], fields["force_limit"]
    return model.tree_replace({
        "pair_friction": fields["pair_friction"],
        "body_mass": fields["body_mass"],
        "body_ipos": fields["body_ipos"],
        "body_inertia": fields["body_inertia"],
        "actuator_gainprm": model.actuator_gainprm.at[:, 0].set(kp),
        "actuator_biasprm": model.actuator_biasprm.at[:, 1].set(-kp).at[:, 2].set(-kv),
        "actuator_forcerange": jnp.stack([-limit, limit], -1),
    })


def randomize(model: mjx.Model, key: jax.Array, system: G1System, cfg: RandomizationConfig,
              params: dict[str, jax.Array]) -> mjx.Model:
    """`randomize(model, key) -> model` form (vmap over keys for a batch of models)."""
    return apply_fields(model, sample(key, system, cfg, params)["model"])


# --- pushes ---------------------------------------------------------------------------

def push_velocity(u: jax.Array, vmax: jax.Array) -> jax.Array:
    """A horizontal velocity kick [2] (m/s) from two U(0, 1) numbers u [2]:
    speed U(0, vmax), direction U(0, 2 pi)."""
    angle = 2 * jnp.pi * u[1]
    return u[0] * vmax * jnp.stack([jnp.cos(angle), jnp.sin(angle)])


def update_push_curriculum(v_max: jax.Array, mean_episode_length: jax.Array,
                           cfg: PushConfig = PushConfig()) -> jax.Array:
    """The paper's push curriculum: v_max + step if the mean episode length (steps)
    is above cfg.length_up, - step if below cfg.length_down, within [0, vmax_limit]."""
    return _step_vmax(v_max, mean_episode_length > cfg.length_up,
                      mean_episode_length < cfg.length_down, cfg)


def _step_vmax(v_max: jax.Array, up: jax.Array, down: jax.Array, cfg: PushConfig) -> jax.Array:
    """v_max + step where `up`, - step where `down`, within [0, vmax_limit]."""
    v_max = jnp.asarray(v_max, jnp.float32)
    return jnp.where(up, jnp.minimum(v_max + cfg.vmax_step, cfg.vmax_limit),
                     jnp.where(down, jnp.maximum(v_max - cfg.vmax_step, 0.0), v_max))


def push_curriculum(v_max: jax.Array, stats: dict[str, jax.Array],
                    cfg: PushConfig = PushConfig()) -> jax.Array:
    """One curriculum step of v_max from a PPO update's episode statistics
    (`stats`: "episodes", "episode_length" (mean), "terminations": episodes that
    ended by a fall rather than a time limit; see PushConfig.curriculum).
    With no finished episode in the update, v_max stays."""
    v_max = jnp.asarray(v_max, jnp.float32)
    if not cfg.enabled or cfg.curriculum == "off":
        return v_max
    if cfg.curriculum == "episode_length":
        new = update_push_curriculum(v_max, stats["episode_length"], cfg)
    else:
        rate = stats["terminations"] / jnp.maximum(stats["episodes"], 1.0)
        new = _step_vmax(v_max, rate < cfg.fall_rate_up, rate > cfg.fall_rate_down, cfg)
    return jnp.where(stats["episodes"] > 0, new, v_max)
