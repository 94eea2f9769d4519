"""A frozen reference policy pi_ref, run inside the filters' compiled step.

It holds K checkpoints' inference parameters stacked on a leading axis, so a
filter can draw one checkpoint per episode (the paper trains its residual on
several reference checkpoints) while everything stays one jitted program.
Which checkpoints an episode may draw is data, not structure: a traced mask
[K] (the filter's hparam "reference_mask"), so the members of one vmapped
program can filter different checkpoints (one each, or a train split).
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
    names:  one label per checkpoint (for results and meta); default "0", "1", ...
    """

    def __init__(self, apply: Callable, params: Sequence, names: Sequence[str] | None = None):
        if len(params) == 0:
            raise ValueError("params: a reference policy needs at least one checkpoint")
        self.apply = apply
        self.params = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *params)
        self.num_checkpoints = len(params)
        self.names = list(names) if names is not None else [str(i) for i in range(len(params))]
        if len(self.names) != self.num_checkpoints:
            raise ValueError(f"names: {len(self.names)} names for {self.num_checkpoints} "
                             "checkpoints")

    def sample_index(self, key: jax.Array, mask: jax.Array | None = None) -> jax.Array:
        """One checkpoint index, uniform over those with mask > 0 (all when None)."""
        if mask is None:
            return jax.random.randint(key, (), 0, self.num_checkpoints)
        logits = jnp.where(jnp.asarray(mask) > 0, 0.0, -jnp.inf)
        return jax.random.categorical(key, logits)

    def __call__(self, index: jax.Array, obs: dict) -> jax.Array:
        """a_ref of checkpoint `index`.

        Every checkpoint acts and `index` picks one action: indexing the
        parameters instead would, under the envs' vmap, gather a copy of the
        weights per env ([envs, 158, 512] for the G1's first layer), which XLA
        on a GPU compiles for minutes into one reduce fusion (BENCHMARKS.md).
        """
        if self.num_checkpoints == 1:
            params = jax.tree_util.tree_map(lambda x: x[0], self.params)
            return jax.lax.stop_gradient(self.apply(params, obs))
        actions = jax.vmap(self.apply, in_axes=(0, None))(self.params, obs)
        return jax.lax.stop_gradient(actions[index])

    def select(self, indices: Sequence[int]) -> "ReferencePolicy":
        """A reference over a subset of the checkpoints (e.g. a train/test split)."""
        unstacked = [jax.tree_util.tree_map(lambda x: x[i], self.params) for i in indices]
        return ReferencePolicy(self.apply, unstacked, [self.names[i] for i in indices])

    def mask(self, indices: Sequence[int]) -> jax.Array:
        """The reference_mask [K] that allows exactly `indices`."""
        bad = [i for i in indices if not 0 <= i < self.num_checkpoints]
        if bad or not indices:
            raise ValueError(f"indices: {list(indices)} do not select checkpoints of "
                             f"0..{self.num_checkpoints - 1}")
        return jnp.zeros(self.num_checkpoints, jnp.float32).at[jnp.asarray(indices)].set(1.0)


def constant_policy(value: jax.Array) -> ReferencePolicy:
    """A reference that always returns `value` (handy in tests)."""
    value = jnp.asarray(value, jnp.float32)
    return ReferencePolicy(lambda p, obs: p, [value])
