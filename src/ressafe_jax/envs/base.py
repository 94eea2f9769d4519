"""The one env interface: `reset(key) -> State`, `step(state, action) -> State`.

Every system (cart-pole, the G1) and every safety filter implements it. State
is a pytree; nothing lives on `self` but static setup (and, for filters, the
frozen reference policy). Batching, time limits and auto-reset are wrappers
(`envs/wrappers.py`).

Observation convention, shared by all envs so that filters are generic:
  obs["actor"]         deployable input of the task (reference) policy
  obs["critic"]        privileged input of the task policy's value function
  obs["safety_actor"]  deployable state a safety filter sees (no task command)
  obs["safety_critic"] privileged state for a safety filter's value function
  obs["safety_history"] optional: the deployable state with its last step (the G1's;
                       a filter with actor_obs="history" reads it)
`state.info["unsafe"]` (bool) flags a constraint violation at this step, e.g.
p > 0.5 for the cart-pole or a fall for the G1; `state.info["time_out"]` (1.0)
says that an env ended the episode by a time limit of its own (the G1's clip end).

A wrapper that needs state of its own (a safety filter) keeps the wrapped env's
whole `State` in its `data` and its own keys in `info`, so no base env has to
carry them; `innermost(state)` reaches the base env's state.
"""

from __future__ import annotations

import abc
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

Obs = dict[str, jax.Array]


@struct.dataclass
class State:
    """One env's (or a batch of envs') state.

    data:    the system's physical state (an array for cart-pole, `mjx.Data` for the G1).
    obs:     dict of observations (see module docstring).
    reward:  scalar reward of the last transition.
    done:    1.0 where the episode ended at the last transition (termination or time limit).
    metrics: per-step scalars to log (reward terms, errors); averaged by the trainer.
    info:    everything else the env carries between steps, e.g. its RNG key.
    """

    data: Any
    obs: Obs
    reward: jax.Array
    done: jax.Array
    metrics: dict[str, jax.Array] = struct.field(default_factory=dict)
    info: dict[str, Any] = struct.field(default_factory=dict)


def innermost(state: State) -> State:
    """The base env's state under any state-keeping wrappers (see module docstring)."""
    while isinstance(state.data, State):
        state = state.data
    return state


class Env(abc.ABC):
    """Base class of all envs and wrappers."""

    @abc.abstractmethod
    def reset(self, key: jax.Array) -> State:
        """Samples an initial state."""

    @abc.abstractmethod
    def step(self, state: State, action: jax.Array) -> State:
        """Advances one control step with `action` (clipped to `action_bounds`)."""

    @property
    @abc.abstractmethod
    def action_size(self) -> int:
        """Dimension of the action vector."""

    @property
    def action_bounds(self) -> tuple[jax.Array, jax.Array]:
        """(low, high) of the action box; [-1, 1] unless an env says otherwise."""
        return -jnp.ones(self.action_size), jnp.ones(self.action_size)

    @property
    def observation_size(self) -> dict[str, tuple[int, ...]]:
        """Shape of each observation entry, found by tracing `reset`."""
        state = jax.eval_shape(self.reset, jax.random.PRNGKey(0))
        return {k: v.shape for k, v in state.obs.items()}

    @property
    def unwrapped(self) -> "Env":
        return self


class Wrapper(Env):
    """Delegates everything to the wrapped env unless overridden."""

    def __init__(self, env: Env):
        self.env = env

    def reset(self, key: jax.Array) -> State:
        return self.env.reset(key)

    def step(self, state: State, action: jax.Array) -> State:
        return self.env.step(state, action)

    @property
    def action_size(self) -> int:
        return self.env.action_size

    @property
    def action_bounds(self):
        return self.env.action_bounds

    @property
    def unwrapped(self) -> Env:
        return self.env.unwrapped

    def __getattr__(self, name):
        if name == "env":
            raise AttributeError(name)
        return getattr(self.env, name)
