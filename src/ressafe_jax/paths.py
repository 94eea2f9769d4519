"""Where things are: the G1 model and the package's data, the folders runs are written
to, and the files an export's meta names.

- The G1 model (`g1_mjcf/` at the repository's top), the filters' default reference (the
  committed Baseline) and the package data (`ressafe_jax/data/`: the default motion set)
  are found through `importlib.resources`: a wheel carries the first two inside the
  package (pyproject's package-dir), an editable install finds them in its source
  checkout, so either works from any folder. RESSAFE_G1_MJCF names another model folder.
- Every command writes below one run root: `experiments/` in the working folder, or the
  folder RESSAFE_ROOT names. `output(kind)` is a command's default folder there.
- A relative path in an export's meta (a filter's reference, a general policy's dataset)
  is looked up from the working folder, then from the folders above the export
  (`locate`), so the committed exports evaluate from any working folder.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

ROOT_ENV = "RESSAFE_ROOT"
MJCF_ENV = "RESSAFE_G1_MJCF"
# Each command's default output folder, below the run root.
OUTPUTS = {"runs": "runs", "g1": "runs/g1", "reference": "runs/reference",
           "cartpole": "runs/cartpole", "cartpole-demo": "cartpole", "sweeps": "sweeps",
           "generalisation": "generalisation"}
# The committed Baseline, the filters' default reference, as the repository names it.
DEFAULT_REFERENCE = "experiments/reference/baseline-m0"


def root() -> Path:
    """The run root: RESSAFE_ROOT, else `experiments` in the working folder."""
    return Path(os.environ.get(ROOT_ENV, "experiments"))


def output(kind: str) -> Path:
    """The default output folder of a kind of run (`OUTPUTS`), below the run root."""
    if kind not in OUTPUTS:
        raise KeyError(f"output folder: unknown kind {kind!r} (known: {', '.join(OUTPUTS)})")
    return root() / OUTPUTS[kind]


def _shipped(name: str, in_checkout: str) -> Path:
    """A folder the wheel carries as `ressafe_jax/<name>`, or, in an editable install,
    its place in the source checkout."""
    package = Path(str(resources.files("ressafe_jax")))
    return package / name if (package / name).exists() else package.parents[1] / in_checkout


def g1_mjcf() -> Path:
    """The folder of the G1's MJCF (scene.xml, g1.xml)."""
    if MJCF_ENV in os.environ:
        return Path(os.environ[MJCF_ENV])
    return _shipped("g1_mjcf", "g1_mjcf")


def package_data(name: str) -> Path:
    """A file of the package data (`ressafe_jax/data/<name>`)."""
    return Path(str(resources.files("ressafe_jax").joinpath("data", name)))


def default_reference() -> str:
    """The filters' default reference: the repository's committed Baseline where the
    working folder has it (so exports record the path the repository uses), else the
    copy the package carries."""
    if Path(DEFAULT_REFERENCE).is_dir():
        return DEFAULT_REFERENCE
    return str(_shipped("default_reference", DEFAULT_REFERENCE))


def locate(path: str | Path, near: str | Path | None = None) -> Path:
    """`path` as given when it exists (or is absolute), else the first folder above
    `near` (an export's folder) under which it exists; unchanged when none has it, so
    that the error names the path the meta holds."""
    path = Path(path)
    if path.is_absolute() or path.exists() or near is None:
        return path
    for folder in Path(near).resolve().parents:
        if (folder / path).exists():
            return folder / path
    return path
