"""Batched evaluation rollouts: N episodes from random initial states, no auto-reset.

`rollout` returns the full trajectory with an `alive` mask (1 until and
including the step at which the episode ended), so per-episode statistics
(safety rate, final state, mean costs) are reductions over it.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp

from ressafe_jax.envs.base import Env, State


def rollout(env: Env, policy: Callable[[dict], jax.Array], key: jax.Array, num_episodes: int,
            episode_length: int, record: Callable[[State], dict] | None = None,
            reset: Callable[[jax.Array], State] | None = None) -> dict:
    """Runs `num_episodes` episodes of at most `episode_length` steps.

    policy: obs -> action for one env (vmapped here).
    record: State -> dict of per-step arrays to keep (default: reward, metrics).
    reset:  keys [N] -> batched initial states (default: `vmap(env.reset)`), e.g. to
            pin each episode's motion and start frame. Episode i starts from
            `reset(jax.random.split(key, num_episodes))[i]`.
    Returns a dict of `[T, N, ...]` arrays plus "alive" `[T, N]` (1.0 while the
    episode was running at that step, the ending step included) and
    "ended" `[N]` (1.0 if the episode terminated before the time limit).
    """
    keys = jax.random.split(key, num_episodes)
    state0 = (reset or jax.vmap(env.reset))(keys)
    return rollout_batch(jax.vmap(env.step), jax.vmap(policy), state0, episode_length, record)


def rollout_batch(step: Callable, policy: Callable, state0: State, episode_length: int,
                  record: Callable[[State], dict] | None = None) -> dict:
    """`rollout` for envs batched over any leading shape B (that of `state0.done`):
    step(state, action) and policy(obs) take and return whole batches. The time
    scan is outermost, so batching over policies, references or conditions goes
    in `step` and `policy` (nested vmaps inside the scan body), not around a scan,
    whose batching rule re-traces the body once per vmap level and iteration.
    Returns `[T, *B, ...]` arrays, "alive" `[T, *B]`, "ended" `[*B]`, "initial"."""
    if record is None:
        record = lambda s: {"reward": s.reward, **s.metrics}

    def scan_step(carry, _):
        state, running = carry
        nxt = step(state, policy(state.obs))
        # Freeze finished episodes so their final state stays visible.
        nxt = jax.tree_util.tree_map(
            lambda new, old: jnp.where(_bcast(running, new), new, old), nxt, state)
        out = record(nxt)
        out["alive"] = running
        running = running * (1.0 - nxt.done)
        return (nxt, running), out

    running0 = jnp.ones_like(state0.done, dtype=jnp.float32)
    (final, running), traj = jax.lax.scan(scan_step, (state0, running0), None,
                                          length=episode_length)
    traj["ended"] = 1.0 - running
    traj["initial"] = record(state0)
    return traj


def _bcast(mask: jax.Array, x: jax.Array) -> jax.Array:
    return mask.reshape(mask.shape + (1,) * (x.ndim - mask.ndim)) > 0


def masked_mean(x: jax.Array, mask: jax.Array) -> jax.Array:
    """Mean of x over the steps where mask is 1, per episode: `[T, N] -> [N]`."""
    return (x * mask).sum(0) / jnp.maximum(mask.sum(0), 1.0)
