"""`python -m ressafe_jax.train --task NAME [options] [overrides]`: train any registered
task (`--list` names them) through the one pipeline; see `ressafe_jax.cli`."""

from ressafe_jax.cli import cli

if __name__ == "__main__":
    cli()
