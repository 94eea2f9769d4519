"""ressafe_jax: learning safety filters for humanoids with residual RL, end to end in JAX.

The package's layers, each importing only those below it (tests/test_layout.py checks):

  cli/        the commands, thin: argparse onto the libraries (`python -m ressafe_jax.<name>`)
  workflows/  what a command does beyond training: evaluating folders, sweeps, Fig. 4,
              the catalogue, videos, benchmarks, the cart-pole demo
  pipeline    the one training pipeline (members, one compiled program, exports, results)
  tasks/      the task registry and its entries (env, PPO settings, evaluation)
  evaluation/ batched rollouts, the G1's conditions, metrics and tables
  policies    exported policies: loading, references, what a policy was trained on
  deploy/     deployable exports (NumPy, ONNX)
  logs, plots metrics.jsonl and TensorBoard; figures
  envs/, filters/, ppo/, motions/, robot/   the env interface, the safety filters, PPO,
              balance motions, the G1 model's kinematics
  config, paths   typed configs and overrides; where files are

The commands live in cli/, and `python -m ressafe_jax.<name>` still finds them: the
package's search path includes cli/ (below), so that the top level holds libraries only.
MuJoCo renders headless (EGL) unless MUJOCO_GL says otherwise; it must be set before
mujoco is first imported, so it is set here. MJX is imported here once with its stdout
held back: without MuJoCo Warp (which this project does not use) it prints "Failed to
import warp" on every command.
"""

import contextlib
import io
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
with contextlib.redirect_stdout(io.StringIO()):
    from mujoco import mjx  # noqa: F401
__path__.append(str(Path(__file__).parent / "cli"))  # `python -m ressafe_jax.<command>`
