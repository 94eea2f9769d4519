"""The task registry: every trainable task by name (MuJoCo Playground's registry and
mjlab's task ids show the idea). Trainers, the sweep and evaluation look tasks up
here; adding a task adds an entry, not a CLI.

    from ressafe_jax import tasks
    spec = tasks.get_task("g1-residual")            # a tasks.base.TaskSpec
    task = tasks.make("g1-residual", actor_obs="critic", ppo={"num_envs": 12},
                      filter={"min_norm_weight": 0.3})  # a tasks.base.Task, from code

Entries are resolved lazily (module:attribute), so that the cart-pole tasks do
not import MuJoCo.
"""

from __future__ import annotations

import dataclasses
import importlib

from ressafe_jax.config import ConfigError, override_in
from ressafe_jax.ppo.config import PPOConfig
from ressafe_jax.tasks.base import Member, Options, Task, TaskSpec

_REGISTRY = {
    "cartpole-reference": "ressafe_jax.tasks.cartpole:REFERENCE",
    "cartpole-residual": "ressafe_jax.tasks.cartpole:RESIDUAL",
    "cartpole-dh": "ressafe_jax.tasks.cartpole:DH",
    "g1-reference": "ressafe_jax.tasks.g1_reference:REFERENCE",
    "g1-residual": "ressafe_jax.tasks.g1_filter:RESIDUAL",
    "g1-residual-general": "ressafe_jax.tasks.g1_filter:GENERAL_RESIDUAL",
    "g1-residual-minimal": "ressafe_jax.tasks.g1_filter:MINIMAL_RESIDUAL",
    "g1-dh": "ressafe_jax.tasks.g1_filter:DH",
}

__all__ = ["Member", "Options", "Task", "TaskSpec", "get_task", "make", "options",
           "ppo_config", "task_names"]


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


def options(spec: TaskSpec, **values) -> Options:
    """The task's `Options` with `values`; an unknown name is an error listing the known."""
    known = [f.name for f in dataclasses.fields(spec.options)]
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ConfigError(f"{unknown[0]}: not an option of task {spec.name} (options: "
                          f"{', '.join(known) or 'none'})")
    return spec.options(**values)


def ppo_config(spec: TaskSpec, preset: str = "cpu", ppo: dict | list = ()) -> PPOConfig:
    """The task's PPOConfig at a preset's sizes, then `ppo` overrides ({field: value} or
    ["field=value", ...]; errors name `ppo.<field>`)."""
    if preset not in spec.presets:
        raise ConfigError(f"preset: one of {', '.join(spec.presets)}, got {preset!r}")
    fields = {f.name for f in dataclasses.fields(PPOConfig)}
    sizes = {k: v for k, v in spec.presets[preset].items() if k in fields}
    return override_in("ppo", PPOConfig(**{**spec.ppo, **sizes}), ppo)


def make(name: str, *, preset: str = "cpu", ppo: dict | list = (), env: list | tuple = (),
         filter: dict | None = None, **option_values) -> Task:
    """The task `name` built from code, as its command line builds it: `option_values`
    are its `Options` (e.g. reference=("DIR",), actor_obs="critic"), `ppo` overrides
    the preset's PPOConfig, `env` its env ("field=value" items) and `filter` the traced
    reward weights."""
    spec = get_task(name)
    return spec.build(options(spec, **option_values), ppo_config(spec, preset, ppo),
                      {"env": list(env), "filter": dict(filter or {})})
