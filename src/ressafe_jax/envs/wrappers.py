"""Training wrappers: time limit, auto-reset and batching.

Order used by the trainer: `VmapWrapper(AutoResetWrapper(EpisodeWrapper(env)))`.
Unlike brax's `AutoResetWrapper`, which restores the same cached first state,
ours draws a fresh initial state from `reset` with the env's own key, so a
small batch still sees the whole initial-state distribution.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ressafe_jax.envs.base import Env, State, Wrapper


def _where(mask: jax.Array, x, y):
    """Per-leaf select with a scalar mask (broadcast over trailing dims)."""
    return jax.tree_util.tree_map(lambda a, b: jnp.where(mask, a, b), x, y)


class EpisodeWrapper(Wrapper):
    """Ends episodes after `episode_length` steps and tracks episode statistics.

    info["steps"]       steps taken in the current episode
    info["truncation"]  1.0 when the episode ended by a time limit only (this
                        wrapper's, or the env's own, flagged by info["time_out"])
    metrics["episode_return"/"episode_length"]  running totals, inclusive of
        this step; at a done step they hold the finished episode's values.
    """

    def __init__(self, env: Env, episode_length: int):
        super().__init__(env)
        if episode_length <= 0:
            raise ValueError(f"episode_length: must be positive, got {episode_length}")
        self.episode_length = int(episode_length)

    def reset(self, key: jax.Array) -> State:
        state = self.env.reset(key)
        zero = jnp.zeros(())
        info = {**state.info, "steps": zero, "truncation": zero, "return": zero}
        metrics = {**state.metrics, "episode_return": zero, "episode_length": zero}
        return state.replace(info=info, metrics=metrics)

    def step(self, state: State, action: jax.Array) -> State:
        steps = state.info["steps"] + 1.0
        inner = self.env.step(state, action)
        ret = state.info["return"] + inner.reward
        # An env may end an episode by a time limit of its own (e.g. the end of a
        # motion clip) and say so in info["time_out"]: that is a truncation too.
        env_timeout = inner.info.get("time_out", jnp.zeros(())) > 0
        timeout = (steps >= self.episode_length) | (env_timeout & (inner.done > 0))
        terminated = (inner.done > 0) & ~env_timeout
        # astype, not where(c, 1.0, 0.0), which is weakly typed: the same type as reset's.
        truncation = (timeout & ~terminated).astype(jnp.float32)
        done = (timeout | terminated).astype(jnp.float32)
        info = {**inner.info, "steps": steps, "truncation": truncation, "return": ret}
        metrics = {**inner.metrics, "episode_return": ret, "episode_length": steps}
        return inner.replace(done=done, info=info, metrics=metrics)


class AutoResetWrapper(Wrapper):
    """Replaces a finished episode by a freshly sampled one.

    The returned state keeps the transition's reward, done, metrics and
    info["truncation"] (so the trainer sees how the episode finished), while
    data, obs and the rest of info come from a new `reset` where done. The reset
    key is carried in info["autoreset_key"].
    """

    def reset(self, key: jax.Array) -> State:
        key_env, key_auto = jax.random.split(key)
        state = self.env.reset(key_env)
        return state.replace(info={**state.info, "autoreset_key": key_auto})

    def step(self, state: State, action: jax.Array) -> State:
        key_next, key_reset = jax.random.split(state.info["autoreset_key"])
        info = {k: v for k, v in state.info.items() if k != "autoreset_key"}
        nxt = self.env.step(state.replace(info=info), action)
        fresh = self.env.reset(key_reset)
        done = nxt.done > 0
        data = _where(done, fresh.data, nxt.data)
        obs = _where(done, fresh.obs, nxt.obs)
        new_info = _where(done, fresh.info, nxt.info)
        # The trainer needs to know how the finished episode ended.
        if "truncation" in nxt.info:
            new_info["truncation"] = nxt.info["truncation"]
        new_info["autoreset_key"] = key_next
        return nxt.replace(data=data, obs=obs, info=new_info)


class VmapWrapper(Wrapper):
    """Batches an env: `reset(keys[N])`, `step(states[N], actions[N])`."""

    def reset(self, key: jax.Array) -> State:
        return jax.vmap(self.env.reset)(key)

    def step(self, state: State, action: jax.Array) -> State:
        return jax.vmap(self.env.step)(state, action)

    @property
    def observation_size(self):
        return self.env.observation_size


def wrap_for_training(env: Env, episode_length: int) -> Env:
    """The trainer's stack: batched, auto-resetting, time-limited."""
    return VmapWrapper(AutoResetWrapper(EpisodeWrapper(env, episode_length)))
