"""python -m ressafe_jax.motions {generate, info, bench}: the command line is cli/motions.py."""

import sys

from ressafe_jax.cli.motions import main

sys.exit(main())
