"""PPO configuration. Defaults are the paper's Table 7 (appendix, "Hyperparameters").

Static fields shape the computation (sizes, counts). Numeric fields listed in
`NUMERIC_FIELDS` become traced arrays (`hparams["ppo"]`), so `jax.vmap` over a
batch of them trains a grid of configs in one compile.
"""

from __future__ import annotations

import dataclasses
import math

from ressafe_jax.config import check

LR_SCHEDULES = ("fixed", "adaptive", "linear")

NUMERIC_FIELDS = (
    "learning_rate",
    "gamma",
    "gae_lambda",
    "clip_eps",
    "entropy_coef",
    "value_coef",
    "max_grad_norm",
    "desired_kl",
    "reward_scale",
)


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    # --- sizes (static) ---
    num_envs: int = 6144  # divisible by the 12 minibatches and by 1, 2, 4 or 8 devices
    rollout_length: int = 36  # N_steps, Table 7
    num_minibatches: int = 12  # Table 7
    num_epochs: int = 5  # Table 7
    hidden_sizes: tuple[int, ...] = (512, 256, 128)  # Table 7
    activation: str = "elu"
    init_std: float = 0.5  # initial policy std, Table 7
    # A smooth upper bound on the policy std (0: none). The env clips actions to their
    # box, so a std past the box's width buys no exploration, only entropy bonus: where
    # the return is flat in an action (a clipped end), the bonus grows it without limit.
    max_std: float = 0.0
    normalize_obs: bool = True
    obs_std_min: float = 0.01  # floor of the running obs std (rsl_rl's eps 1e-2): a
    # (nearly) constant feature, e.g. a joint the reference never moves, stays O(1)
    # rsl_rl-style clipped value loss: V may move only +-clip_eps from the rollout's
    # value per update, an absolute bound; tasks with large returns (the G1
    # residual's values reach hundreds) turn it off or scale the reward.
    clip_value_loss: bool = True
    # "fixed", "adaptive" (rsl_rl's KL-adaptive) or "linear" (annealed from
    # learning_rate to 0 at total_env_steps, cleanrl's anneal_lr)
    lr_schedule: str = "fixed"
    adam_b1: float = 0.9  # Table 7
    adam_b2: float = 0.999  # Table 7
    # --- schedule (static) ---
    total_env_steps: int = 100_000_000
    updates_per_chunk: int = 10  # PPO updates compiled into one train_chunk
    seed: int = 0
    # --- numeric hyperparameters (traced) ---
    learning_rate: float = 1e-3  # Table 7
    gamma: float = 0.99  # Table 7
    gae_lambda: float = 0.95
    clip_eps: float = 0.2  # Table 7
    entropy_coef: float = 0.001  # Table 7
    value_coef: float = 1.0  # Table 7
    max_grad_norm: float = 5.0  # Table 7
    desired_kl: float = 0.01  # only used by lr_schedule="adaptive"
    # The critic learns returns of reward * reward_scale (advantages are normalised,
    # so the policy gradient does not change): keeps value targets O(10) when the
    # per-step reward is large.
    reward_scale: float = 1.0

    def __post_init__(self):
        for name in ("num_envs", "rollout_length", "num_minibatches", "num_epochs",
                     "updates_per_chunk"):
            check(getattr(self, name) > 0, name, f"must be positive, got {getattr(self, name)}")
        check(self.num_envs % self.num_minibatches == 0, "num_envs",
              f"num_envs={self.num_envs} is not divisible by "
              f"num_minibatches={self.num_minibatches}")
        check(self.total_env_steps > 0, "total_env_steps", "must be positive")
        check(len(self.hidden_sizes) > 0 and all(h > 0 for h in self.hidden_sizes),
              "hidden_sizes", f"must be positive layer widths, got {self.hidden_sizes}")
        check(self.activation in ("elu", "relu", "tanh", "swish"), "activation",
              f"unknown activation {self.activation!r}")
        check(self.lr_schedule in LR_SCHEDULES, "lr_schedule",
              f"must be one of {LR_SCHEDULES}, got {self.lr_schedule!r}")
        check(self.obs_std_min > 0, "obs_std_min",
              f"must be positive, got {self.obs_std_min}")
        check(self.init_std > 0, "init_std", f"must be positive, got {self.init_std}")
        check(self.max_std == 0 or self.max_std > self.init_std, "max_std",
              f"0 (no bound) or above init_std={self.init_std}, got {self.max_std}")
        check(self.learning_rate > 0, "learning_rate",
              f"must be positive, got {self.learning_rate}")
        check(0.0 <= self.gamma <= 1.0, "gamma", f"must be in [0, 1], got {self.gamma}")
        check(0.0 <= self.gae_lambda <= 1.0, "gae_lambda",
              f"must be in [0, 1], got {self.gae_lambda}")
        check(self.clip_eps > 0, "clip_eps", f"must be positive, got {self.clip_eps}")
        check(self.entropy_coef >= 0, "entropy_coef", f"must be >= 0, got {self.entropy_coef}")
        check(self.value_coef >= 0, "value_coef", f"must be >= 0, got {self.value_coef}")
        check(self.max_grad_norm > 0, "max_grad_norm",
              f"must be positive, got {self.max_grad_norm}")
        check(self.reward_scale > 0, "reward_scale", f"must be positive, got {self.reward_scale}")

    @property
    def steps_per_update(self) -> int:
        return self.num_envs * self.rollout_length

    @property
    def num_chunks(self) -> int:
        """Chunks needed to reach at least `total_env_steps`."""
        per_chunk = self.steps_per_update * self.updates_per_chunk
        return max(1, math.ceil(self.total_env_steps / per_chunk))

    def numeric(self) -> dict[str, float]:
        return {k: float(getattr(self, k)) for k in NUMERIC_FIELDS}
