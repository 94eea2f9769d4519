"""The commands (`python -m ressafe_jax.<name>`, `ressafe-<name>`): thin layers of
argument parsing over the libraries. Each module has `main(argv)`, which raises, and
`run()`, the entry point, which prints an error the user can fix as one line."""

from __future__ import annotations

import sys
from typing import Callable

from ressafe_jax.config import ConfigError
from ressafe_jax.ppo.checkpoint import CheckpointError

USER_ERRORS = (ConfigError, FileNotFoundError, FileExistsError, CheckpointError)


def exit_on_user_error(main: Callable[[], object], errors: tuple = ()) -> None:
    """Runs `main()`; an error the user can fix (a bad value, a missing or existing file,
    a damaged checkpoint, or one of `errors`) exits with its one-line message."""
    try:
        main()
    except USER_ERRORS + tuple(errors) as err:
        sys.exit(f"error: {err}")
