"""Balance motions: storage (dataset.py), the AMS-style generator (generator.py) and the
default set shipped with the package.

    from ressafe_jax.motions import load_default, generate, GeneratorConfig
    motions = load_default()                      # 32 motions, seed 0
    motions = generate(100, seed=1)               # MotionSet (numpy arrays)

"""

from __future__ import annotations

from pathlib import Path

from ressafe_jax import paths
from ressafe_jax.motions.checks import check_motions
from ressafe_jax.motions.config import GeneratorConfig
from ressafe_jax.motions.dataset import MotionSet, load, save
from ressafe_jax.motions.generator import Generator, default_batch, generate

DEFAULT_PATH = paths.package_data("motions_default.npz")
DEFAULT_NUM, DEFAULT_SEED = 32, 0  # how DEFAULT_PATH was made (see make_default)


def load_default(as_jax: bool = True) -> MotionSet:
    """The default motion set: 32 balance motions, seed 0, default GeneratorConfig."""
    return load(DEFAULT_PATH, as_jax=as_jax)


def make_default(path: str | Path = DEFAULT_PATH, progress: bool = True) -> Path:
    """Regenerates the default set (python -c 'from ressafe_jax.motions import make_default;
    make_default()'); equals `generate --num 32 --seed 0` with the default batch."""
    return save(path, generate(DEFAULT_NUM, seed=DEFAULT_SEED, progress=progress))


def load_or_generate(spec: str | Path, recipe: dict | None = None,
                     field: str = "dataset") -> MotionSet:
    """'default' (the shipped set) or a .npz path; a missing path is generated from
    `recipe` = {"num", "seed"} and saved there first, or is an error naming `field`."""
    if str(spec) == "default":
        return load_default()
    path = Path(spec)
    if not path.exists():
        if not recipe:
            raise FileNotFoundError(f"{field}: {path} does not exist and there is no recipe "
                                    "(num, seed) to generate it (train_reference: --generate N)")
        print(f"[motions] {path} missing: generating {recipe['num']} motions "
              f"(seed {recipe['seed']})", flush=True)
        save(path, generate(int(recipe["num"]), seed=int(recipe["seed"])))
    return load(path)


__all__ = ["MotionSet", "load", "save", "GeneratorConfig", "DEFAULT_PATH", "load_default",
           "make_default", "load_or_generate", "generate", "Generator", "check_motions",
           "default_batch"]
