"""`make train-reference` = `python -m ressafe_jax.train_reference`: the G1 tracking
(reference) policies, task g1-reference (`ressafe_jax.tasks.g1_reference`: variants,
families, env and PPO settings), through the one pipeline (`ressafe_jax.cli`).

    python -m ressafe_jax.train_reference                      # small CPU default
    python -m ressafe_jax.train_reference --preset gpu \\
        --variants baseline_star,safety50,safety100 \\
        --init 'single-m0-baseline_star-s0=experiments/reference/baseline_star-m0' ...
"""

from ressafe_jax.cli import cli


def run() -> None:
    """Entry point (`ressafe-train-reference`): an error the user can fix prints one line."""
    cli("g1-reference", prog="python -m ressafe_jax.train_reference")


if __name__ == "__main__":
    run()
