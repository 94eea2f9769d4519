"""Failure-weighted start frames (StartConfig.sampling = "failures").

A clip's frames [0, last] are cut into B equal phases: frame f is in phase
min(floor(B * f / last), B - 1). The hazard table h [motions, B] holds the
training's falls per step in each phase; `update_hazard` folds one PPO update's
steps into it (an EMA), `start_probs` turns a row into start-phase probabilities
and `sample_frame` draws a start frame from them with one uniform number;
`motion_probs` turns the whole table into motion probabilities (StartConfig.motions).

The table lives in the env's traced params (params["start_hazard"]), so a
trainer updates it in its curriculum hook, and each member of a vmapped batch
keeps its own.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ressafe_jax.envs.g1.config import StartConfig


def init_hazard(num_motions: int, cfg: StartConfig) -> jax.Array:
    """The hazard table before any fall is seen: zeros, i.e. uniform starts."""
    return jnp.zeros((num_motions, cfg.bins), jnp.float32)


def phase_of(frame: jax.Array, last: jax.Array, bins: int) -> jax.Array:
    """The phase (0..bins-1) of `frame` in a clip whose last frame is `last`."""
    frac = frame.astype(jnp.float32) / jnp.maximum(last, 1).astype(jnp.float32)
    return jnp.clip(jnp.floor(frac * bins).astype(jnp.int32), 0, bins - 1)


def start_probs(hazard_row: jax.Array, cfg: StartConfig) -> jax.Array:
    """Start-phase probabilities [B] from one motion's hazards (StartConfig)."""
    bins = hazard_row.shape[-1]
    h = jnp.pad(jnp.maximum(hazard_row, 0.0), (0, cfg.lookahead))  # h_b = 0 past the end
    score = sum(cfg.decay ** k * h[k:k + bins] for k in range(cfg.lookahead + 1))
    total = score.sum()
    uniform = jnp.full((bins,), 1.0 / bins, jnp.float32)
    weighted = (1.0 - cfg.uniform_mix) * score / jnp.maximum(total, 1e-12) \
        + cfg.uniform_mix * uniform
    return jnp.where(total > 0, weighted, uniform)


def motion_probs(hazard: jax.Array, motion_length: jax.Array, cfg: StartConfig) -> jax.Array:
    """Motion probabilities [M] from the hazard table [M, B] (StartConfig.motions):
    each clip's hazard summed over its frames, mixed with uniform."""
    num_motions = hazard.shape[0]
    expected = jnp.maximum(hazard, 0.0).mean(-1) * jnp.asarray(motion_length, jnp.float32)
    total = expected.sum()
    uniform = jnp.full((num_motions,), 1.0 / num_motions, jnp.float32)
    weighted = (1.0 - cfg.motion_mix) * expected / jnp.maximum(total, 1e-12) \
        + cfg.motion_mix * uniform
    return jnp.where(total > 0, weighted, uniform)


def _invert_cdf(u: jax.Array, probs: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The inverse CDF of `probs` at u in [0, 1): (index b, the fraction r in [0, 1)
    of the way through b's share that u lands at)."""
    cdf = jnp.cumsum(probs)
    x = u * cdf[-1]
    b = jnp.clip(jnp.searchsorted(cdf, x, side="right"), 0, probs.shape[-1] - 1)
    r = jnp.clip((x - (cdf[b] - probs[b])) / jnp.maximum(probs[b], 1e-12), 0.0, 1.0 - 1e-6)
    return b, r


def sample_index(u: jax.Array, probs: jax.Array) -> jax.Array:
    """An index in [0, len(probs) - 1] drawn by the inverse CDF of `probs` at u in [0, 1)."""
    return _invert_cdf(u, probs)[0]


def sample_frame(u: jax.Array, probs: jax.Array, span: jax.Array) -> jax.Array:
    """A start frame in [0, span - 1] from one uniform u in [0, 1): the phase by the
    inverse CDF of `probs`, the frame within it by what is left of u."""
    b, r = _invert_cdf(u, probs)
    span_f = jnp.maximum(span, 1).astype(jnp.float32)
    frame = jnp.floor((b.astype(jnp.float32) + r) / probs.shape[-1] * span_f).astype(jnp.int32)
    return jnp.clip(frame, 0, jnp.maximum(span, 1) - 1)


def update_hazard(hazard: jax.Array, motion: jax.Array, frame: jax.Array,
                  terminated: jax.Array, motion_length: jax.Array,
                  cfg: StartConfig) -> jax.Array:
    """One EMA step of the hazard table from a PPO update's steps.

    motion, frame: [T, N] the motion and tracked frame *before* each step (the
      trainer's pre-step env info); the step tracks frame + 1.
    terminated: [T, N] 1 where the step ended its episode by a fall.
    Phases no step visited keep their value.
    """
    num_motions, bins = hazard.shape
    motion = jnp.clip(motion.astype(jnp.int32), 0, num_motions - 1).ravel()
    last = jnp.asarray(motion_length, jnp.int32)[motion] - 1
    idx = motion * bins + phase_of(frame.ravel() + 1, last, bins)
    size = num_motions * bins
    visits = jax.ops.segment_sum(jnp.ones_like(idx, jnp.float32), idx, size)
    falls = jax.ops.segment_sum(terminated.ravel().astype(jnp.float32), idx, size)
    rate = (falls / jnp.maximum(visits, 1.0)).reshape(num_motions, bins)
    seen = visits.reshape(num_motions, bins) > 0
    return jnp.where(seen, (1.0 - cfg.ema) * hazard + cfg.ema * rate, hazard)
