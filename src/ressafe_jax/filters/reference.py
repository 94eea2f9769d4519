"""A frozen reference policy pi_ref, run inside the filters' compiled step.

It holds K checkpoints' inference parameters stacked on a leading axis, so a
filter can draw one checkpoint per episode (the paper trains its residual on
several reference checkpoints) while everything stays one jitted program.
"""

from __future__ import annotations

from typing import Callable, Sequence

import jax
import jax.numpy as jnp


class ReferencePolicy:
    """`reference(index, obs) -> a_ref` with frozen, stacked parameters.

    apply:  `(policy_params, obs) -> action`, deterministic, e.g. from
            `ppo.networks.make_inference_fn` with key=None.
    params: one pytree per checkpoint; stacked here on a leading axis K.
    """

    def __init__(self, apply: Callable, params: Sequence):
        if len(params) == 0:
            raise ValueError("params: a reference policy needs at least one checkpoint")
        self.apply = apply
        self.params = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *params)
        self.num_checkpoints = len(params)

    def sample_index(self, key: jax.Array) -> jax.Array:
        return jax.random.randint(key, (), 0, self.num_checkpoints)

    def __call__(self, index: jax.Array, obs: dict) -> jax.Array:
        params = jax.tree_util.tree_map(lambda x: x[index], self.params)
        return jax.lax.stop_gradient(self.apply(params, obs))

    def select(self, indices: Sequence[int]) -> "ReferencePolicy":
        """A reference over a subset of the checkpoints (e.g. a train/test split)."""
        unstacked = [jax.tree_util.tree_map(lambda x: x[i], self.params) for i in indices]
        return ReferencePolicy(self.apply, unstacked)


def constant_policy(value: jax.Array) -> ReferencePolicy:
    """A reference that always returns `value` (handy in tests)."""
    value = jnp.asarray(value, jnp.float32)
    return ReferencePolicy(lambda p, obs: p, [value])
