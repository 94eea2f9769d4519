"""The task registry: every trainable task by name (MuJoCo Playground's registry and
mjlab's task ids show the idea). Trainers, the sweep and evaluation look tasks up
here; adding a task adds an entry, not a CLI.

    from ressafe_jax.tasks import get_task
    spec = get_task("g1-residual")      # a tasks.base.TaskSpec

Entries are resolved lazily (module:attribute), so that the cart-pole tasks do
not import MuJoCo.
"""

from __future__ import annotations

import importlib

from ressafe_jax.config import ConfigError
from ressafe_jax.tasks.base import Member, Task, TaskSpec

_REGISTRY = {
    "cartpole-reference": "ressafe_jax.tasks.cartpole:REFERENCE",
    "cartpole-residual": "ressafe_jax.tasks.cartpole:RESIDUAL",
    "cartpole-dh": "ressafe_jax.tasks.cartpole:DH",
    "g1-reference": "ressafe_jax.tasks.g1_reference:REFERENCE",
    "g1-residual": "ressafe_jax.tasks.g1_filter:RESIDUAL",
    "g1-dh": "ressafe_jax.tasks.g1_filter:DH",
}

__all__ = ["Member", "Task", "TaskSpec", "get_task", "task_names"]


def task_names() -> list[str]:
    return list(_REGISTRY)


def get_task(name: str) -> TaskSpec:
    """The registry entry of `name`; an unknown name is an error listing the known ones."""
    if name not in _REGISTRY:
        raise ConfigError(f"--task: unknown task {name!r} (known: {', '.join(_REGISTRY)})")
    module, attr = _REGISTRY[name].split(":")
    spec = getattr(importlib.import_module(module), attr)
    assert spec.name == name, (spec.name, name)
    return spec
