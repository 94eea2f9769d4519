"""`make train-g1` = `python -m ressafe_jax.train_g1`: ResSafe's residual safety filter
on the G1 around a frozen tracking policy (task g1-residual; `ressafe_jax.tasks.g1_filter`
documents the env, reward, observations and PPO settings).

    python -m ressafe_jax.train_g1                       # CPU smoke run, a few minutes
    python -m ressafe_jax.train_g1 --preset gpu --time-limit 450   # one GPU call
    python -m ressafe_jax.train_g1 --actor-obs critic    # the full-state actor (Table 2)
"""

from ressafe_jax.cli import cli


def run() -> None:
    """Entry point (`ressafe-train-g1`): an error the user can fix prints one line."""
    cli("g1-residual", prog="python -m ressafe_jax.train_g1")


if __name__ == "__main__":
    run()
