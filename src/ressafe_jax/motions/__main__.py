"""python -m ressafe_jax.motions {generate, info, bench} (see cli.py)."""

import sys

from ressafe_jax.motions.cli import main

sys.exit(main())
