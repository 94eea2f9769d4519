"""Asymmetric actor-critic networks and the Gaussian policy.

The policy reads obs["actor"], the value function obs["critic"]; both are
normalised by one running-statistics state (brax `running_statistics`).
Parameters: {"actor": mlp, "log_std": [A], "critic": mlp}.
"""

from __future__ import annotations

from typing import Callable, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
from brax.training import distribution
from brax.training.acme import running_statistics, specs

ACTIVATIONS: dict[str, Callable] = {
    "elu": nn.elu,
    "relu": nn.relu,
    "tanh": nn.tanh,
    "swish": nn.swish,
}

POLICY_KEYS = ("actor", "critic")


class MLP(nn.Module):
    """Dense layers with `activation`; the last layer has `out_scale`-scaled init."""

    hidden_sizes: Sequence[int]
    out_size: int
    activation: str = "elu"
    out_scale: float = 1.0

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        act = ACTIVATIONS[self.activation]
        for width in self.hidden_sizes:
            x = act(nn.Dense(width, kernel_init=nn.initializers.orthogonal(jnp.sqrt(2.0)))(x))
        return nn.Dense(self.out_size, kernel_init=nn.initializers.orthogonal(self.out_scale))(x)


def policy_obs(obs: dict[str, jax.Array]) -> dict[str, jax.Array]:
    """The entries of an env observation that PPO consumes."""
    return {k: obs[k] for k in POLICY_KEYS}


class ActorCritic:
    """Static description of the networks; all methods are pure functions of params."""

    def __init__(self, obs_size: dict[str, tuple[int, ...]], action_size: int,
                 hidden_sizes: Sequence[int], activation: str, init_std: float,
                 max_std: float = 0.0):
        self.obs_size = {k: tuple(obs_size[k]) for k in POLICY_KEYS}
        self.action_size = action_size
        self.init_std = init_std
        self.max_std = max_std  # 0: no bound (PPOConfig.max_std)
        # A small last layer makes the initial mean ~0: a residual starts by not intervening.
        self.actor = MLP(tuple(hidden_sizes), action_size, activation, out_scale=0.01)
        self.critic = MLP(tuple(hidden_sizes), 1, activation, out_scale=1.0)
        self.dist = distribution.NormalDistribution(event_size=action_size)

    def init(self, key: jax.Array) -> dict:
        k_actor, k_critic = jax.random.split(key)
        return {
            "actor": self.actor.init(k_actor, jnp.zeros(self.obs_size["actor"])),
            "log_std": jnp.full((self.action_size,), jnp.log(self.init_std), jnp.float32),
            "critic": self.critic.init(k_critic, jnp.zeros(self.obs_size["critic"])),
        }

    def init_normalizer(self) -> running_statistics.RunningStatisticsState:
        spec = {k: specs.Array(self.obs_size[k], jnp.float32) for k in POLICY_KEYS}
        return running_statistics.init_state(spec)

    @staticmethod
    def normalize(normalizer, obs: dict[str, jax.Array], enabled: bool = True):
        if not enabled:
            return obs
        return running_statistics.normalize(obs, normalizer)

    def mean_std(self, params: dict, obs_actor: jax.Array) -> tuple[jax.Array, jax.Array]:
        """Gaussian parameters for normalised actor observations `[..., obs]`."""
        mean = self.actor.apply(params["actor"], obs_actor)
        log_std = params["log_std"]
        if self.max_std > 0:  # a smooth bound: log_max - softplus(log_max - log_std)
            log_max = jnp.log(self.max_std)
            log_std = log_max - jax.nn.softplus(log_max - log_std)
        std = jnp.broadcast_to(jnp.exp(log_std), mean.shape)
        return mean, std

    def value(self, params: dict, obs_critic: jax.Array) -> jax.Array:
        return self.critic.apply(params["critic"], obs_critic)[..., 0]

    def log_prob(self, mean, std, action) -> jax.Array:
        return self.dist.log_prob((mean, std), action)

    def entropy(self, mean, std) -> jax.Array:
        return self.dist.create_dist((mean, std)).entropy().sum(-1)


def gaussian_kl(mean_old, std_old, mean_new, std_new) -> jax.Array:
    """KL(old || new) of diagonal Gaussians, summed over the action dims."""
    return jnp.sum(
        jnp.log(std_new / std_old)
        + (jnp.square(std_old) + jnp.square(mean_old - mean_new)) / (2.0 * jnp.square(std_new))
        - 0.5,
        axis=-1,
    )


def make_inference_fn(net: ActorCritic, normalize_obs: bool, low, high) -> Callable:
    """`policy(policy_params, obs, key=None) -> action`, clipped to [low, high].

    policy_params = {"actor", "log_std", "normalizer": {"mean", "std"}} (the
    actor-observation statistics only; see `train.PPO.policy_params`). Deterministic (the
    Gaussian mean) when key is None, sampled otherwise. Works on one obs or a batch.
    """

    def policy(pp: dict, obs: dict, key: jax.Array | None = None) -> jax.Array:
        actor_obs = obs["actor"]
        if normalize_obs:
            norm = pp["normalizer"]
            actor_obs = (actor_obs - norm["mean"]) / norm["std"]
        mean, std = net.mean_std(pp, actor_obs)
        action = mean if key is None else mean + std * jax.random.normal(key, mean.shape)
        return jnp.clip(action, low, high)

    return policy
