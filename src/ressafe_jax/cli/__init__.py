"""The commands (`python -m ressafe_jax.<name>`, `ressafe-<name>`): thin layers of
argument parsing over the libraries. Each module has `main(argv)`, which raises, and
`run()`, the entry point, which prints an error the user can fix as one line.

The trainers' command line lives here, shared by `train`, `train_g1`, `train_reference`,
the sweep and the generalisation experiment (`TRAINERS`: their usage)."""

from __future__ import annotations

import argparse
import dataclasses
import math
import shutil
import sys
import types as types_module
import typing
from pathlib import Path
from typing import Callable

import jax

from ressafe_jax import paths, pipeline, tasks
from ressafe_jax.config import ConfigError, override_in, to_dict
from ressafe_jax.ppo import checkpoint
from ressafe_jax.ppo.config import PPOConfig
from ressafe_jax.tasks import get_task, task_names
from ressafe_jax.tasks.base import Member, TaskSpec, member_hparams

TRAINERS = """The trainers' command line, shared: `python -m ressafe_jax.train --task NAME`
(any registered task), `python -m ressafe_jax.train_g1` (g1-residual) and
`python -m ressafe_jax.train_reference` (g1-reference) all run `main` here.

    python -m ressafe_jax.train --list                      # the registered tasks
    python -m ressafe_jax.train --task g1-residual          # small CPU default
    python -m ressafe_jax.train --task g1-residual --preset gpu --time-limit 450 \\
        --reference experiments/reference/baseline-m0 filter.min_norm_weight=0.07

Every task goes through the one pipeline (`ressafe_jax.pipeline`): members x
seeds in one compiled program, stage exports, warm starts, evaluation and
results. Common options are below; each task adds its own (`--task NAME -h`).

Overrides (positional, key=value): `ppo.<PPOConfig field>`, `env.<name>` (a traced
env param such as env.payload_max_mass: every member's default, as `--grid env.<name>`
sets one member's; else a field of the task's static env config, dotted for nested
fields, e.g. env.randomization.payload_prob) and `filter.<weight>` (a safety filter's
traced reward weights, e.g. filter.min_norm_weight=0.07).

Outputs: <root>/<run>/ (see `ressafe_jax.pipeline`). An existing run is never
overwritten: --resume continues it (with the same config), --overwrite replaces it.
"""
OVERRIDE_NAMESPACES = ("env", "ppo", "filter")
USER_ERRORS = (ConfigError, FileNotFoundError, FileExistsError, checkpoint.CheckpointError)


def exit_on_user_error(main: Callable[[], object], errors: tuple = ()) -> None:
    """Runs `main()`; an error the user can fix (a bad value, a missing or existing file,
    a damaged checkpoint, or one of `errors`) exits with its one-line message."""
    try:
        main()
    except USER_ERRORS + tuple(errors) as err:
        sys.exit(f"error: {err}")



def add_output_arguments(parser: argparse.ArgumentParser, what: str) -> None:
    """--out (`what` goes there; none: print only) and --overwrite, for the evaluating
    commands."""
    parser.add_argument("--out", type=Path, default=None,
                        help=f"folder for {what} (default: print only)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out")


def refuse_existing(path: Path | None, overwrite: bool) -> None:
    """Nothing the user made is overwritten silently: an existing output needs --overwrite."""
    if path is not None and path.exists() and not overwrite:
        raise FileExistsError(f"--out: {path} exists; pass --overwrite or choose another path")


def add_common_arguments(parser: argparse.ArgumentParser, spec: TaskSpec) -> None:
    parser.add_argument("--task", default=spec.name, help="registered task name (--list)")
    parser.add_argument("--seeds", default="0", help="comma-separated seeds, one member each")
    parser.add_argument("--preset", default="auto", choices=("auto", "cpu", "gpu"),
                        help="sizes; auto: gpu when JAX sees an accelerator")
    parser.add_argument("--envs", type=int, default=None, help="envs per member")
    parser.add_argument("--steps", type=int, default=None, help="env steps per member")
    parser.add_argument("--stages", type=int, default=None,
                        help="policy exports per member, evenly spaced")
    parser.add_argument("--eval-episodes", type=int, default=None,
                        help="evaluation episodes per condition (0: none)")
    parser.add_argument("--eval-initial", action="store_true",
                        help="also evaluate the policies training starts from "
                        "(results.json summary.initial_rows)")
    parser.add_argument("--time-limit", type=float, default=None,
                        help="end training after the chunk that ends this many seconds in "
                        "(compile included), exported as the final stage")
    parser.add_argument("--checkpoint-every", type=int, default=0,
                        help="full training-state checkpoint every N chunks (0: at the end)")
    parser.add_argument("--select-every", type=int, default=0,
                        help="checkpoint selection: validate every N chunks and export each "
                        "member's best (tasks with a validation; 0: the last policy)")
    parser.add_argument("--member-mode", default="auto", choices=("auto", "vmap", "map"),
                        help="members batched (vmap) or in sequence (map) in one program")
    parser.add_argument("--init-from", type=Path, default=None,
                        help="warm-start each member from RUN_DIR/policies/<label>/learner")
    parser.add_argument("--init", action="append", default=[], metavar="PATTERN=POLICY_DIR",
                        help="warm-start the members whose label matches PATTERN from "
                        "POLICY_DIR/learner (repeatable; before --init-from)")
    parser.add_argument("--run", default="default", help="run name under --root")
    parser.add_argument("--root", type=Path, default=paths.output(spec.root),
                        help=f"run folders go below it (default {paths.output(spec.root)}; "
                        f"${paths.ROOT_ENV} moves the run root)")
    parser.add_argument("--resume", action="store_true")
    parser.add_argument("--overwrite", action="store_true")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("overrides", nargs="*", help="ppo.<field>=v, env.<field>=v, "
                        "filter.<weight>=v")


def build_parser(spec: TaskSpec, prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=TRAINERS,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_common_arguments(parser, spec)
    add_option_arguments(parser.add_argument_group(f"task {spec.name}"), spec.options)
    return parser


def add_option_arguments(parser, options_type: type) -> None:
    """One flag per field of a task's `Options` (`--field-name`), its type, default and
    help from the field's declaration (`tasks.base.option`)."""
    types = typing.get_type_hints(options_type)
    for field in dataclasses.fields(options_type):
        meta = dict(field.metadata)
        shown = "none" if field.default in ((), None) else field.default
        kwargs = {"default": field.default, "dest": field.name,
                  "help": f"{meta.pop('help', '')} (default {shown})"}
        kind = types[field.name]
        if typing.get_origin(kind) in (typing.Union, types_module.UnionType):  # X | None
            kind = next(a for a in typing.get_args(kind) if a is not type(None))
        if kind is bool:
            kwargs["action"] = "store_true"
        elif typing.get_origin(kind) is tuple:
            kwargs.update(nargs="+", type=typing.get_args(kind)[0])
        else:
            kwargs["type"] = kind if kind in (int, float, str) else str
        parser.add_argument("--" + field.name.replace("_", "-"), **kwargs, **meta)


def options_from_args(spec: TaskSpec, args: argparse.Namespace):
    """The task's `Options` from parsed flags (lists as tuples)."""
    values = {f.name: getattr(args, f.name) for f in dataclasses.fields(spec.options)}
    return spec.options(**{k: tuple(v) if isinstance(v, list) else v
                           for k, v in values.items()})


def split_overrides(items: list[str]) -> dict[str, list[str]]:
    """{"env": [...], "ppo": [...], "filter": [...]} with the prefixes removed."""
    out = {ns: [] for ns in OVERRIDE_NAMESPACES}
    for item in items:
        ns, dot, rest = item.partition(".")
        if ns not in out or not dot or "=" not in rest:
            raise ConfigError(f"{item}: overrides are <namespace>.<field>=value with namespace "
                              f"one of {', '.join(OVERRIDE_NAMESPACES)}")
        out[ns].append(rest)
    return out


def parse_filter_overrides(items: list[str]) -> dict[str, float]:
    """filter.<weight>=v values as finite floats (the task checks the names)."""
    out = {}
    for item in items:
        name, _, text = item.partition("=")
        try:
            value = float(text)
        except ValueError:
            raise ConfigError(f"filter.{name}: expected a number, got {text!r}") from None
        if not math.isfinite(value):
            raise ConfigError(f"filter.{name}: must be a finite number, got {text}")
        out[name.strip()] = value
    return out


def resolve_preset(name: str) -> str:
    return ("cpu" if jax.default_backend() == "cpu" else "gpu") if name == "auto" else name


def ppo_config(spec: TaskSpec, preset: str, args, ppo_overrides: list[str]) -> PPOConfig:
    """The task's PPOConfig at the preset's sizes, --envs/--steps, then ppo.* overrides."""
    sizes = {}
    for flag, field, value in (("--envs", "num_envs", args.envs),
                               ("--steps", "total_env_steps", args.steps)):
        if value is not None and value <= 0:
            raise ConfigError(f"{flag}: must be positive, got {value}")
        if value is not None:
            sizes[field] = value
    base = tasks.ppo_config(spec, preset, sizes)
    return override_in("ppo", base, ppo_overrides)


def parse_seeds(text: str) -> list[int]:
    try:
        seeds = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise ConfigError(f"--seeds: expected comma-separated integers, got {text!r}") from None
    if not seeds:
        raise ConfigError("--seeds: no seeds given")
    return seeds


def default_members(options, seeds: list[int], task) -> list[Member]:
    return [Member(label=f"s{seed}", seed=seed) for seed in seeds]


def run_task(spec: TaskSpec, args: argparse.Namespace, members_fn=None,
        extra_config: dict | None = None) -> dict:
    """Everything after parsing: checks, run folder, training, results. members_fn
    (options, seeds, task) -> members replaces the task's own (the sweep's grid)."""
    preset_name = resolve_preset(args.preset)
    preset = spec.presets[preset_name]
    overrides = split_overrides(args.overrides)
    ppo_cfg = ppo_config(spec, preset_name, args, overrides["ppo"])
    task_options = options_from_args(spec, args)
    options = pipeline.RunOptions(
        stages=args.stages if args.stages is not None else preset.get("stages", 1),
        time_limit=args.time_limit, checkpoint_every=args.checkpoint_every,
        member_mode=args.member_mode, progress=not args.no_progress, resume=args.resume,
        eval_initial=args.eval_initial, select_every=args.select_every,
        eval_episodes=(args.eval_episodes if args.eval_episodes is not None
                       else preset.get("eval_episodes", 0)))
    filter_overrides = parse_filter_overrides(overrides["filter"])
    task = spec.build(task_options, ppo_cfg, {"env": overrides["env"], "filter": filter_overrides})
    pipeline.check_selection(task, options)
    members = (members_fn or spec.members or default_members)(task_options,
                                                              parse_seeds(args.seeds), task)
    pipeline.check_members(members)
    for m in members:  # every override names a traced hparam, before anything compiles
        member_hparams(task, m)
    options = dataclasses.replace(options, init=pipeline.resolve_init(
        members, args.init_from, args.init))
    config = {**run_config(spec, args, task, members, preset_name, options),
              **(extra_config or {})}
    run_dir, created = pipeline.prepare_run_dir(args.root, args.run, config, args.resume,
                                                args.overwrite)
    print(f"[{spec.name}] {len(members)} members x {ppo_cfg.num_envs} envs, "
          f"{ppo_cfg.total_env_steps:,} env steps each ({ppo_cfg.num_chunks} chunks), on "
          f"{config['device']} -> {run_dir}", flush=True)
    try:
        result = pipeline.train_members(task, members, run_dir, options)
    except BaseException:
        if created and checkpoint.latest_step(pipeline.train_dir(run_dir)) is None:
            shutil.rmtree(run_dir, ignore_errors=True)  # a failed start leaves nothing
        raise
    if not result["history"]:  # a finished run, resumed: its results stay as they are
        print(f"[{spec.name}] {run_dir}: results kept (nothing was trained)")
        return {**result, "run_dir": run_dir, "task": task, "members": members}
    pipeline.write_results(run_dir, task, result, config)
    print(f"[{spec.name}] wrote {run_dir}")
    return {**result, "run_dir": run_dir, "task": task, "members": members}


def run_config(spec, args, task, members, preset_name, options) -> dict:
    device = jax.devices()[0]
    return {"task": spec.name, "preset": preset_name, "ppo": to_dict(task.ppo),
            "hparams": task.hparams,
            "overrides": list(args.overrides), "task_meta": task.meta,
            "members": [dataclasses.asdict(m) for m in members],
            "stages": options.stages, "eval_episodes": options.eval_episodes,
            "time_limit": options.time_limit, "select_every": options.select_every,
            "init": [str(p) if p else None for p in (options.init or [])] or None,
            "device": f"{device.platform}:{device.device_kind}"}


def main(argv: list[str] | None = None, task_name: str | None = None,
         prog: str = "python -m ressafe_jax.train") -> dict:
    """Parses `argv` for `--task` (or the fixed `task_name` of a task's own CLI) and runs it."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if task_name is None:
        pre = argparse.ArgumentParser(add_help=False)
        pre.add_argument("--task")
        pre.add_argument("--list", action="store_true")
        known, _ = pre.parse_known_args(argv)
        if known.list:
            for name in task_names():
                print(f"{name:20s} {get_task(name).summary}")
            return {}
        if known.task is None:
            raise ConfigError(f"--task: required (one of {', '.join(task_names())})")
        task_name = known.task
    spec = get_task(task_name)
    args = build_parser(spec, prog).parse_args(argv)
    if args.task != spec.name:
        raise ConfigError(f"--task: {prog} trains {spec.name}, got {args.task!r}")
    return run_task(spec, args)


def cli(task_name: str | None = None, prog: str = "python -m ressafe_jax.train") -> None:
    """A trainer's entry point: errors the user can fix print one line, not a traceback."""
    exit_on_user_error(lambda: main(task_name=task_name, prog=prog))
