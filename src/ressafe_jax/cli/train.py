"""`python -m ressafe_jax.train --task NAME [options] [overrides]`: trains any registered
task (`--list` names them) through the one pipeline; `ressafe_jax.cli.TRAINERS` is the
usage, `--task NAME -h` a task's own options."""

from ressafe_jax.cli import cli


def run() -> None:
    """Entry point (`ressafe-train`): an error the user can fix prints one line."""
    cli()


if __name__ == "__main__":
    run()
