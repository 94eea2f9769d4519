"""Evaluation: batched rollouts (`rollout`) and the G1's conditions, metrics and tables
(`g1`)."""

from ressafe_jax.evaluation.rollout import masked_mean, rollout, rollout_batch

__all__ = ["masked_mean", "rollout", "rollout_batch"]
