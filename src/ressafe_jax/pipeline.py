"""The one training pipeline. Every trainer (`train`, `train_g1`, `train_reference`,
the cart-pole demo's stages) and the sweep call `train_members`:

  task (tasks.build)  ->  members (seeds x variants x grid points)
      -> stacked hparams {"ppo", "env", "filter"} and curricula, one per member
      -> one compiled program (`Runner`, members vmapped on an accelerator)
      -> warm start, --time-limit, stage exports with meta (or checkpoint
         selection on the task's validation), learner exports
      -> the task's evaluation -> results.json, results.md, training.png

Run folder `<root>/<run>/`:
  config.json            what made the run (a resume must match it)
  train/                 full resumable training state, metrics.jsonl, TensorBoard events
  policies/<label>/      per member: checkpoints/<chunk>/ (inference export + meta),
                         learner/ (networks, observation statistics, lr: a warm start),
                         with --select-every selection.json (validation scores; the
                         newest export is the selected policy)
  results.json, results.md, training.png
"""

from __future__ import annotations

import dataclasses
import fnmatch
import json
import math
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ressafe_jax import results
from ressafe_jax.config import ConfigError, to_dict
from ressafe_jax.logs import METRICS_FILE, read_rows
from ressafe_jax.plots import per_motion_figure, training_figure
from ressafe_jax.ppo import checkpoint
from ressafe_jax.ppo.runner import Runner, stack_hparams, steps_per_second
from ressafe_jax.ppo.train import as_arrays, make_ppo, warm_start
from ressafe_jax.results import jsonable, write_json
from ressafe_jax.tasks.base import Member, Task, member_hparams

NAMESPACES = ("ppo", "env", "filter")
# config.json fields a resume may change: where it runs and how long this call may train
# are no part of what it trains (a run cut by --time-limit goes on with another).
RESUME_MAY_CHANGE = ("device", "time_limit")


def train_dir(run_dir: Path) -> Path:
    """Where a run keeps its training state: checkpoints, metrics.jsonl, TensorBoard."""
    return Path(run_dir) / "train"


@dataclasses.dataclass(frozen=True)
class RunOptions:
    """How `train_members` trains, exports and evaluates (not what: that is the task).

    stages:      policy exports per member, evenly spaced over the chunks
    time_limit:  seconds; training ends after the chunk that ends past it, exported
                 as the final stage (a run that must fit a GPU call)
    init:        per member, a learner export to warm-start from (None: fresh)
    eval_initial: also evaluate the policies training starts from (fresh or warm-started;
                 results.json "initial_rows"): a residual starts at Delta ~ 0, so its
                 first evaluation is its reference's own
    select_every: checkpoint selection: every this many chunks, and after the last,
                 score each member's policy with the task's `validate` (episodes of
                 their own, not the evaluation's); a member's policy is exported only
                 when it scores within the task's `select_tolerance` of its best so
                 far, so its newest export (what loaders read) is the latest of its
                 best, and the evaluation evaluates that one
                 (policies/<label>/selection.json holds the scores). 0: the stage
                 exports and the last policy. PPO's return is not monotone in its
                 updates: a late update can undo what the run learned.
    """

    stages: int = 1
    time_limit: float | None = None
    checkpoint_every: int = 0
    member_mode: str = "auto"
    eval_episodes: int = 0
    progress: bool = True
    init: tuple[Path | None, ...] | None = None
    resume: bool = False
    eval_initial: bool = False
    select_every: int = 0

    def __post_init__(self):
        if self.stages < 1:
            raise ConfigError(f"--stages: must be >= 1, got {self.stages}")
        if self.time_limit is not None and not (math.isfinite(self.time_limit)
                                                and self.time_limit > 0):
            raise ConfigError(f"--time-limit: must be a positive number of seconds, "
                              f"got {self.time_limit}")
        if self.eval_episodes < 0:
            raise ConfigError(f"--eval-episodes: must be >= 0, got {self.eval_episodes}")
        if self.checkpoint_every < 0:
            raise ConfigError(f"--checkpoint-every: must be >= 0, got {self.checkpoint_every}")
        if self.select_every < 0:
            raise ConfigError(f"--select-every: must be >= 0, got {self.select_every}")


# --- members: hparams and curricula ---------------------------------------------------

def stacked_inputs(task: Task, members: list[Member], sources: list[dict | None]):
    """(keys [M], hparams, curricula) for the members, stacked on a leading axis."""
    hparams, curricula = [], []
    for m, src in zip(members, sources):
        hp = member_hparams(task, m)
        hparams.append({"ppo": as_arrays(hp.pop("ppo")), **as_arrays(hp)})
        curriculum = {**task.curriculum_init, **m.curriculum}
        if src is not None:  # the curricula go on where the source left them
            have = src["meta"].get("curriculum", {})
            curriculum.update({k: np.asarray(have[k], np.float32) for k in curriculum
                               if k in have and np.shape(have[k]) == np.shape(curriculum[k])})
        curricula.append(as_arrays(curriculum))
    keys = jnp.stack([jax.random.PRNGKey(m.seed) for m in members])
    return keys, stack_hparams(hparams), stack_hparams(curricula)


def init_sources(paths: tuple[Path | None, ...] | None, members: list[Member]) -> list:
    """Per member: None, or {"path", "meta", "total_env_steps"} of its learner export."""
    if paths is None:
        return [None] * len(members)
    out = []
    for m, path in zip(members, paths):
        if path is None:
            out.append(None)
            continue
        step = checkpoint.latest_step(path)
        if step is None:
            raise ConfigError(f"--init: no learner export for {m.label} at {path}")
        meta = checkpoint.read_meta(path, step)
        out.append({"path": path, "meta": meta,
                    "total_env_steps": float(meta.get("total_env_steps", 0.0))})
    return out


def resolve_init(members: list[Member], init_from: Path | None,
                 pairs: list[str]) -> tuple[Path | None, ...] | None:
    """Learner exports to warm-start from: `--init-from RUN_DIR` gives every member
    RUN_DIR/policies/<its label>/learner; `--init PATTERN=POLICY_DIR` gives the members
    whose label matches PATTERN POLICY_DIR/learner (first match wins, before
    --init-from). A pattern matching no member, or a missing export, is an error."""
    if init_from is None and not pairs:
        return None
    if init_from is not None and not (init_from / "policies").is_dir():
        raise ConfigError(f"--init-from: {init_from} holds no policies/ folder "
                          "(expected a run folder)")
    chosen: dict[str, Path] = {}
    for pair in pairs:
        pattern, sep, folder = (x.strip() for x in pair.partition("="))
        if not sep or not pattern or not folder:
            raise ConfigError(f"--init: expected PATTERN=POLICY_DIR, got {pair!r}")
        matched = [m.label for m in members if fnmatch.fnmatchcase(m.label, pattern)]
        if not matched:
            raise ConfigError(f"--init: {pattern!r} matches no member (members: "
                              f"{', '.join(m.label for m in members)})")
        for label in matched:
            chosen.setdefault(label, Path(folder) / "learner")
    paths = []
    for m in members:
        path = chosen.get(m.label)
        if path is None and init_from is not None:
            path = init_from / "policies" / m.label / "learner"
        if path is not None and checkpoint.latest_step(path) is None:
            raise ConfigError(f"--init: no learner export for {m.label} at {path}")
        paths.append(path)
    return tuple(paths)


# --- run folders ------------------------------------------------------------------------

def prepare_run_dir(root: Path, run: str, config: dict, resume: bool,
                    overwrite: bool) -> tuple[Path, bool]:
    """The run folder, and whether this call created it. Never reuses a user's results
    silently: --resume needs the folder and an identical config (the differing fields
    are named); --overwrite replaces it; else a taken name gets the first free
    suffix (run-1, run-2, ...), said on stdout."""
    if resume and overwrite:
        raise ConfigError("--resume and --overwrite: choose one")
    path = Path(root) / run
    if resume:
        if not (path / "config.json").exists():
            raise FileNotFoundError(f"--resume: {path} holds no run to resume "
                                    "(no config.json)")
        saved = json.loads((path / "config.json").read_text())
        diff = [d for d in config_diff(saved, jsonable(config))
                if d.split(".")[0] not in RESUME_MAY_CHANGE]
        if diff:
            raise ConfigError(f"--resume: the config differs from {path}/config.json in "
                              f"{', '.join(diff[:8])}{' ...' if len(diff) > 8 else ''}; "
                              "resume with the same settings, or start a new --run")
        return path, False
    if path.exists() and any(path.iterdir()):
        if overwrite:
            shutil.rmtree(path)
        else:
            taken, i = path, 1
            while (path.parent / f"{run}-{i}").exists():
                i += 1
            path = path.parent / f"{run}-{i}"
            print(f"[ressafe_jax] {taken} exists; writing this run to {path} instead "
                  "(--resume continues it, --overwrite replaces it)")
    path.mkdir(parents=True, exist_ok=True)
    write_json(path / "config.json", config)
    return path, True


def config_diff(a: Any, b: Any, prefix: str = "") -> list[str]:
    """Dotted names of the fields where two JSON configs differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            out += config_diff(a.get(k), b.get(k), f"{prefix}{k}.")
        return out
    return [] if a == b else [prefix.rstrip(".") or "<root>"]


# --- training -------------------------------------------------------------------------

def stage_chunks(num_chunks: int, stages: int) -> list[int]:
    """The chunks after which a policy export is written, evenly spaced."""
    return sorted({max(1, round(num_chunks * (i + 1) / stages)) for i in range(stages)})


def train_members(task: Task, members: list[Member], run_dir: Path,
                  options: RunOptions = RunOptions()) -> dict:
    """Trains, exports and evaluates `members` of `task` in one compiled program
    (module docstring). Returns {"summary", "rows", "history", "policies"}."""
    check_members(members)
    sources = init_sources(options.init, members)
    keys, hparams, curricula = stacked_inputs(task, members, sources)
    first = jax.tree_util.tree_map(lambda x: x[0], (hparams, curricula))
    ppo = make_ppo(task.env_fn, task.ppo,
                   {k: v for k, v in first[0].items() if k != "ppo"}, task.episode_length,
                   task.curriculum, first[1])
    runner = Runner(ppo, num_members=len(members), member_mode=options.member_mode)
    init_fn = _warm_start_fn(ppo, sources, keys[0], first) if any(sources) else None
    stages = stage_chunks(task.ppo.num_chunks, options.stages)
    check_selection(task, options)
    selection = (Selection(task, ppo, members, run_dir, options.select_every, options.resume)
                 if options.select_every else None)
    export = _exporter(task, ppo, runner, members, sources, run_dir, stages, selection)
    initial_rows = []
    if options.eval_initial and options.eval_episodes and task.evaluate is not None:
        initial_rows = _evaluate_initial(task, ppo, runner, members, (keys, hparams, curricula),
                                         init_fn, options.eval_episodes)
    t0 = time.perf_counter()
    state, history = runner.train(
        keys, hparams, train_dir(run_dir), curriculum=curricula, resume=options.resume,
        meta={"task": task.name, "members": [m.label for m in members]},
        checkpoint_every=options.checkpoint_every, desc=task.name,
        progress=options.progress, on_chunk=export, init_fn=init_fn,
        time_limit_s=options.time_limit, member_labels=[m.label for m in members])
    summary = _summary(state, history, members, sources, time.perf_counter() - t0)
    if history:  # the rate leaves out the first chunk (the compile) where there are more
        rate = "compile excluded" if len(history) > 1 else "one chunk: compile included"
        print(f"[{task.name}] trained in {summary['train_seconds']:.0f} s, "
              f"{summary['env_steps_per_second']:,.0f} env-steps/s (all members, {rate})",
              flush=True)
    policies = jax.device_get(runner.policy_params(state))
    if selection is not None:
        policies = selection.best_policies()
        summary["selection"] = selection.summary()
    rows = []
    if options.eval_episodes and task.evaluate is not None and history:
        t1 = time.perf_counter()
        rows = task.evaluate(ppo, policies, members, options.eval_episodes)
        summary["eval_seconds"] = time.perf_counter() - t1
    if initial_rows:
        summary["initial_rows"] = initial_rows
    return {"summary": summary, "rows": rows, "history": history, "policies": policies,
            "state": state, "ppo": ppo}


def _evaluate_initial(task: Task, ppo, runner: Runner, members: list[Member], inputs,
                      init_fn, episodes: int) -> list:
    """Evaluation rows of the policies training starts from: fresh, or warm-started by
    init_fn. inputs: (keys, hparams, curricula), stacked per member."""
    start = runner.init(*inputs)
    start = init_fn(start) if init_fn is not None else start
    return task.evaluate(ppo, jax.device_get(runner.policy_params(start)), members, episodes)


def check_selection(task: Task, options: RunOptions) -> None:
    """Checkpoint selection needs the task's validation."""
    if options.select_every and task.validate is None:
        raise ConfigError(f"--select-every: task {task.name} has no validation to select "
                          "checkpoints by")


def check_members(members: list[Member]) -> None:
    if not members:
        raise ConfigError("members: nothing to train")
    labels = [m.label for m in members]
    if len(set(labels)) != len(labels):
        dup = sorted({x for x in labels if labels.count(x) > 1})
        raise ConfigError(f"members: repeated label(s) {', '.join(dup)}")


def _warm_start_fn(ppo, sources, key, first):
    """init_fn for `Runner.train`: members with a source take its learner export."""
    target = jax.eval_shape(lambda k: ppo.learner_state(ppo.init(k, *first)), key)
    learners = [checkpoint.restore_learner(s["path"], target)[0] if s else None
                for s in sources]

    def init_fn(state):
        own = jax.vmap(ppo.learner_state)(state)  # members without a source keep theirs
        stacked = stack_hparams([l if l is not None else
                                 jax.tree_util.tree_map(lambda x, i=i: x[i], own)
                                 for i, l in enumerate(learners)])
        return warm_start(state, stacked)

    return init_fn


def _exporter(task: Task, ppo, runner: Runner, members: list[Member], sources: list,
              run_dir: Path, stages: list[int], selection: "Selection | None" = None):
    """on_chunk for `Runner.train`: the stage exports, or with `selection` the policies
    that score their best so far, and, last, the learners."""
    base_meta = {"kind": task.name, "task_meta": task.meta, **export_meta(ppo)}
    init_steps = [s["total_env_steps"] if s else 0.0 for s in sources]

    def export(chunk: int, state, last: bool) -> None:
        if not (selection.due(chunk, last) if selection else chunk in stages or last):
            return
        policies = jax.device_get(runner.policy_params(state))
        chosen = (selection.update(chunk, policies) if selection
                  else list(range(len(members))))
        learners = jax.device_get(runner.learner_state(state)) if last else None
        curricula = jax.device_get(state.curriculum)
        env_steps = np.asarray(state.env_steps)
        for i, m in enumerate(members):
            out = run_dir / "policies" / m.label
            pick = lambda tree: jax.tree_util.tree_map(lambda x: np.asarray(x[i]), tree)
            meta = {**base_meta, "label": m.label, "seed": m.seed, "member": m.info,
                    "chunk": chunk, "env_steps": float(env_steps[i]),
                    "total_env_steps": float(env_steps[i]) + init_steps[i],
                    "init_from": str(sources[i]["path"]) if sources[i] else None,
                    "hparams": jsonable(member_hparams(task, m)),
                    "curriculum": jsonable(pick(curricula))}
            if selection is not None:
                meta["selection"] = {"score": selection.best[i], "every": selection.every}
            # a resumed run skips what it exported before the interruption
            if i in chosen and not (checkpoint.checkpoint_dir(out) / str(chunk)).is_dir():
                checkpoint.save_policy(out, chunk, pick(policies), meta)
                if task.on_export is not None:
                    task.on_export(m, out)
            learner_dir = out / "learner"
            if learners is not None and not (
                    checkpoint.checkpoint_dir(learner_dir) / str(chunk)).is_dir():
                checkpoint.save_learner(learner_dir, chunk, pick(learners), meta)
        if selection is not None:
            selection.write()

    return export


class Selection:
    """Checkpoint selection (RunOptions.select_every): each member's best validation
    score and policy so far, kept on the host, and policies/<label>/selection.json
    (every score, the best chunk), which a resumed run reads back."""

    def __init__(self, task: Task, ppo, members: list[Member], run_dir: Path, every: int,
                 resume: bool):
        self.task, self.ppo, self.members, self.every = task, ppo, members, every
        self.files = [run_dir / "policies" / m.label / "selection.json" for m in members]
        self.best = [-math.inf] * len(members)  # the chosen policy's score
        self.best_chunk: list[int | None] = [None] * len(members)
        self.history: list[list[dict]] = [[] for _ in members]
        self._policies: list[Any] = [None] * len(members)
        for i, path in enumerate(self.files):
            if resume and path.exists():
                saved = json.loads(path.read_text())
                self.best[i], self.best_chunk[i] = saved["best_score"], saved["best_chunk"]
                self.history[i] = saved["history"]

    def due(self, chunk: int, last: bool) -> bool:
        """Whether to validate after `chunk` (a resumed run does not validate a chunk
        twice)."""
        return ((chunk % self.every == 0 or last)
                and not any(h["chunk"] == chunk for h in self.history[0]))

    def update(self, chunk: int, policies) -> list[int]:
        """Validates `policies` (stacked, after `chunk`); returns the members whose
        policy is chosen (the ones to export): it scores within the task's
        `select_tolerance` of the member's best score so far, so that of policies the
        validation cannot tell apart the latest, longest trained, is kept."""
        scores = [float(x) for x in self.task.validate(self.ppo, policies, self.members)]
        chosen = []
        for i, score in enumerate(scores):
            self.history[i].append({"chunk": chunk, "score": score})
            top = max(h["score"] for h in self.history[i])  # the best score so far
            if score >= top - self.task.select_tolerance:
                self.best[i], self.best_chunk[i] = score, chunk
                self._policies[i] = jax.tree_util.tree_map(lambda x: np.asarray(x[i]),
                                                           policies)
                chosen.append(i)
        return chosen

    def write(self) -> None:
        """selection.json per member (after the chosen policies are exported, so that a
        resumed run never reads a best chunk that has no export)."""
        for i, path in enumerate(self.files):
            path.parent.mkdir(parents=True, exist_ok=True)
            write_json(path, {"every": self.every,
                              "tolerance": self.task.select_tolerance,
                              "best_score": self.best[i], "best_chunk": self.best_chunk[i],
                              "history": self.history[i]})

    def best_policies(self):
        """The members' best policies, stacked (a resumed run reads back the ones it
        chose before the interruption from their exports)."""
        for i, m in enumerate(self.members):
            if self._policies[i] is None:
                self._policies[i] = checkpoint.restore_policy(
                    self.files[i].parent, self.best_chunk[i])[0]
        return jax.tree_util.tree_map(lambda *x: np.stack([np.asarray(v) for v in x]),
                                      *self._policies)

    def summary(self) -> list[dict]:
        return [{"label": m.label, "best_chunk": c, "best_score": s}
                for m, c, s in zip(self.members, self.best_chunk, self.best)]


def export_meta(ppo) -> dict:
    """What rebuilds the inference network of an export (`policies.policy_fn`)."""
    return {"ppo": to_dict(ppo.config),
            "obs_size": {k: list(v) for k, v in ppo.net.obs_size.items()},
            "action_size": ppo.net.action_size,
            "action_low": np.asarray(ppo.action_bounds[0]).tolist(),
            "action_high": np.asarray(ppo.action_bounds[1]).tolist()}


def _summary(state, history, members, sources, train_seconds) -> dict:
    env_steps = np.asarray(state.env_steps)
    init_steps = np.asarray([s["total_env_steps"] if s else 0.0 for s in sources])
    out = {"train_seconds": train_seconds,
           "env_steps_per_second": steps_per_second(history),
           "env_steps_per_second_with_compile": steps_per_second(history, skip_first=False),
           "env_steps": env_steps.tolist(), "total_env_steps": (env_steps + init_steps).tolist(),
           "members": [m.label for m in members],
           "curriculum": {k: np.asarray(v).tolist() for k, v in
                          jax.device_get(state.curriculum).items() if np.ndim(v) == 1}}
    if history:
        out["final"] = {k: v for k, v in history[-1].items()
                        if k.startswith(("episode/", "env/", "curriculum/"))}
    return out


# --- results ----------------------------------------------------------------------------

def write_results(run_dir: Path, task: Task, result: dict, config: dict) -> None:
    """results.json, results.md and training.png of a finished run."""
    rows = result["rows"]
    results.write(run_dir / "results.json", rows, summary=result["summary"], config=config)
    if rows and task.table is not None:
        (run_dir / "results.md").write_text(task.table(rows))
        print(task.table(rows))
    try:
        # The whole run's log, so that a resumed run draws its earlier calls' chunks too.
        training_figure(read_rows(train_dir(run_dir) / METRICS_FILE),
                        result["summary"]["members"],
                        run_dir / "training.png", task.training_panels)
        if rows and "payload" in rows[0]:  # G1 rows: per motion, where several were played
            split = task.meta.get("motion_split") or {}
            per_motion_figure(rows, run_dir / "per_motion.png", split.get("held_out"))
    except (ImportError, ValueError, KeyError, OSError) as err:  # the results are written
        print(f"[{task.name}] figures not all written: {err}", file=sys.stderr)
