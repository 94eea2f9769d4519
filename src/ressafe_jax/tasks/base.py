"""What a trainable task is: the registry's entries (`TaskSpec`) and what they build
(`Task`), plus the `Member`s a pipeline run trains.

A `TaskSpec` names a task, its PPO settings and CPU/GPU presets, its own CLI
arguments, and how to build the `Task` (env, hparams, curriculum, evaluation)
and its members from the parsed arguments. The pipeline (`ressafe_jax.pipeline`)
and the CLIs never know more about a task than these fields, so a new task is
a new entry (`tasks/__init__.py`), not a new trainer.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ressafe_jax.config import ConfigError
from ressafe_jax.envs.base import Env
from ressafe_jax.ppo.config import PPOConfig
from ressafe_jax.ppo.train import Curriculum


@dataclasses.dataclass(frozen=True)
class Member:
    """One run of a pipeline program.

    hparams:    overrides of the task's traced hparams, by namespace
                ({"ppo": {...}, "env": {...}, "filter": {...}})
    curriculum: overrides of the task's initial curriculum state
    info:       descriptors kept in the results rows and export meta (variant, motion ...)
    """

    label: str
    seed: int
    hparams: dict = dataclasses.field(default_factory=dict)
    curriculum: dict = dataclasses.field(default_factory=dict)
    info: dict = dataclasses.field(default_factory=dict)


# (the run's `ppo.train.PPO`, stacked policy params, members, episodes) -> rows
Evaluate = Callable[[Any, Any, list[Member], int], list[dict]]
# (the run's `ppo.train.PPO`, stacked policy params, members) -> a score per member,
# higher is better, on validation episodes of its own (checkpoint selection)
Validate = Callable[[Any, Any, list[Member]], list[float]]


@dataclasses.dataclass
class Task:
    """A built task: everything `pipeline.train_members` needs.

    env_fn:          params {"env", "filter", "curriculum"} -> the (unbatched) env
    hparams:         default traced hparams by namespace ("env", "filter"), floats or arrays
    curriculum:      what training updates after every PPO update (None: nothing)
    curriculum_init: its initial state (push v_max, start hazard, ...)
    meta:            recorded in every export (env config, references, motions ...)
    evaluate:        (PPO, stacked policy params, members, episodes) -> one row per member
    validate:        (PPO, stacked policy params, members) -> a score per member, for
                     checkpoint selection (`pipeline.RunOptions.select_every`)
    select_tolerance: scores this close to a member's best are a tie, which the
                     later policy wins (the validation's resolution)
    table:           rows -> markdown
    on_export:       (member, policy folder) -> None, after each export (e.g. the clip)
    check_hparams:   (a member's hparams) -> None, raising ConfigError on a bad value
    member_defaults: (a member's hparams, the member) -> its hparams with the defaults
                     that follow from its other values filled in (before check_hparams;
                     e.g. the lambda curriculum's end at the member's own lambda)
    training_panels: [(metric, title)] of training.png
    """

    name: str
    env_fn: Callable[[dict], Env]
    ppo: PPOConfig
    hparams: dict
    episode_length: int
    curriculum: Curriculum | None = None
    curriculum_init: dict = dataclasses.field(default_factory=dict)
    meta: dict = dataclasses.field(default_factory=dict)
    evaluate: Evaluate | None = None
    validate: Validate | None = None
    select_tolerance: float = 0.0
    table: Callable[[list[dict]], str] | None = None
    on_export: Callable[[Member, Path], None] | None = None
    check_hparams: Callable[[dict], None] | None = None
    member_defaults: Callable[[dict, Member], dict] | None = None
    training_panels: tuple = (("episode/return", "episode return"),
                              ("episode/length", "episode length (steps)"),
                              ("episode/termination_rate", "failures / finished episodes"))


@dataclasses.dataclass(frozen=True)
class Options:
    """A task's own settings, beside its PPO config and the overrides: each task's is a
    frozen dataclass of this kind, built from code (`tasks.make`) or from its command
    line, whose flags (`--field-name`) and help the fields declare (`option`)."""


def option(default, help: str, **cli) -> Any:
    """A field of a task's `Options`: its default, its help, and argparse settings
    (choices, nargs, metavar) for the flag the command line derives from it."""
    return dataclasses.field(default=default, metadata={"help": help, **cli})


@dataclasses.dataclass(frozen=True)
class TaskSpec:
    """A registry entry.

    ppo:        the task's PPOConfig fields (hyperparameters, network)
    presets:    {"cpu": {...}, "gpu": {...}}: PPOConfig size fields, plus
                "eval_episodes" and "stages" for the pipeline
    build:      (options, ppo config, overrides {"env": [...], "filter": {...}}) -> Task
    options:    the task's `Options` dataclass (its own settings and flags)
    members:    (options, seeds, task) -> members; default one per seed, "s<seed>"
    root:       where its runs go by default: a kind of `paths.output` ("g1", ...)
    """

    name: str
    summary: str
    ppo: dict
    presets: dict
    build: Callable[[Options, PPOConfig, dict], Task]
    options: type = Options
    members: Callable[[Options, list[int], Task], list[Member]] | None = None
    root: str = "runs"


# --- a member's traced hparams ------------------------------------------------------

def member_hparams(task: Task, member: Member) -> dict:
    """The member's traced hparams: the task's defaults with the member's overrides;
    an override of a name the task does not trace is an error naming it."""
    out = {"ppo": task.ppo.numeric(), **{ns: dict(v) for ns, v in task.hparams.items()}}
    for ns, values in member.hparams.items():
        for name, value in values.items():
            if ns not in out or name not in out[ns]:
                hint = (f"; a static setting is a positional override that every member "
                        f"shares: {ns}.{name}={value:g}" if "." in name else "")
                raise ConfigError(f"{ns}.{name}: not a traced hyperparameter of task "
                                  f"{task.name} (known: {', '.join(traced_names(task))}){hint}")
            out[ns][name] = value
    if task.member_defaults is not None:
        out = task.member_defaults(out, member)
    check_hparams(task, out)
    return out


def check_hparams(task: Task, hparams: dict) -> None:
    """Every value finite; the PPO values valid for PPOConfig; the task's own checks
    (reward weights >= 0, masses >= 0): errors name `<namespace>.<name>`."""
    for ns, values in hparams.items():
        for name, value in values.items():
            if not np.all(np.isfinite(np.asarray(value, np.float64))):
                raise ConfigError(f"{ns}.{name}: must be finite, got {value}")
    try:
        dataclasses.replace(task.ppo, **{k: type(getattr(task.ppo, k))(v)
                                         for k, v in hparams["ppo"].items()})
    except ConfigError as err:
        raise ConfigError(f"ppo.{err}") from None
    if task.check_hparams is not None:
        task.check_hparams(hparams)


def traced_names(task: Task) -> list[str]:
    """Every `<namespace>.<name>` a member (or a sweep grid) may set."""
    names = [f"ppo.{k}" for k in task.ppo.numeric()]
    names += [f"{ns}.{k}" for ns, d in task.hparams.items() for k in d]
    return names
