"""PPO losses and generalised advantage estimation, as pure functions."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ressafe_jax.ppo.networks import ActorCritic, gaussian_kl


class Transition(NamedTuple):
    """One rollout step; leaves are `[T, N, ...]` after the rollout scan."""

    obs: dict  # {"actor": [.., Oa], "critic": [.., Oc]}, raw (unnormalised)
    action: jax.Array  # [.., A] sampled action before clipping to the bounds
    log_prob: jax.Array  # [..] log pi_old(action)
    mean: jax.Array  # [.., A] pi_old mean, for the KL of the adaptive schedule
    std: jax.Array  # [.., A] pi_old std
    value: jax.Array  # [..] V_old(obs)
    reward: jax.Array  # [..]
    done: jax.Array  # [..] 1.0 if the episode ended after this step
    truncation: jax.Array  # [..] 1.0 if it ended by the time limit only
    pull: jax.Array  # [..] the pull loss's weight at obs (env info["pull_weight"], or 0)


def compute_gae(rewards, values, bootstrap_value, dones, truncations, gamma, lam):
    """Advantages and value targets by a reverse scan over time.

    Shapes: rewards, values, dones, truncations `[T, N]`; bootstrap_value `[N]`
    (V of the observation after the last step). A terminal step (done and not
    truncated) does not bootstrap. A truncated step has zero advantage and is
    excluded from the recursion, as in brax (its successor is a reset state).
    Returns (advantages `[T, N]`, targets `[T, N]`).
    """
    next_values = jnp.concatenate([values[1:], bootstrap_value[None]], axis=0)
    terminal = dones * (1.0 - truncations)
    keep = 1.0 - truncations
    deltas = (rewards + gamma * (1.0 - terminal) * next_values - values) * keep

    def backward(carry, xs):
        delta, done, kept = xs
        adv = delta + gamma * lam * (1.0 - done) * carry * kept
        return adv, adv

    _, advantages = jax.lax.scan(
        backward, jnp.zeros_like(bootstrap_value), (deltas, dones, keep), reverse=True
    )
    return advantages, advantages + values


def ppo_loss(params, normalizer, batch: Transition, advantages, targets, hp, net: ActorCritic,
             normalize_obs: bool, clip_value_loss: bool):
    """Clipped-surrogate PPO loss for one minibatch, plus the pull loss
    mean(pull * ||mean action||^2): a pull of the actor's mean toward 0 on the steps
    whose env weights it (a safety filter's calm steps: 0 there means no correction;
    0 weight everywhere, the default, is plain PPO).

    Shapes: leaves of `batch`, `advantages`, `targets` have leading dim `[B]`.
    `hp` holds the traced hyperparameters (clip_eps, value_coef, entropy_coef).
    Returns (loss, metrics).
    """
    obs = net.normalize(normalizer, batch.obs, normalize_obs)
    mean, std = net.mean_std(params, obs["actor"])
    log_prob = net.log_prob(mean, std, batch.action)
    ratio = jnp.exp(log_prob - batch.log_prob)
    adv = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
    eps = hp["clip_eps"]
    surrogate = jnp.minimum(ratio * adv, jnp.clip(ratio, 1.0 - eps, 1.0 + eps) * adv)
    policy_loss = -surrogate.mean()

    value = net.value(params, obs["critic"])
    value_err = jnp.square(value - targets)
    if clip_value_loss:
        clipped = batch.value + jnp.clip(value - batch.value, -eps, eps)
        value_err = jnp.maximum(value_err, jnp.square(clipped - targets))
    value_loss = value_err.mean()

    entropy = net.entropy(mean, std).mean()
    pull_loss = jnp.mean(batch.pull * jnp.sum(jnp.square(mean), axis=-1))
    loss = (policy_loss + hp["value_coef"] * value_loss - hp["entropy_coef"] * entropy
            + pull_loss)
    kl = gaussian_kl(batch.mean, batch.std, mean, std).mean()
    metrics = {
        "loss/policy": policy_loss,
        "loss/value": value_loss,
        "loss/entropy": entropy,
        "loss/pull": pull_loss,
        "loss/approx_kl": kl,
        "loss/clip_fraction": jnp.mean(jnp.abs(ratio - 1.0) > eps),
    }
    return loss, metrics
