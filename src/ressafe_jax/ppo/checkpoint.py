"""Orbax checkpoints that hold everything needed to resume, written atomically.

Layout: `<run_dir>/checkpoints/<step>/` with three items:
  state   the whole `TrainState` (params, optimizer state, normaliser, env
          state, RNG key, counters, traced hparams)
  policy  the inference parameters only (actor, log-std, actor-obs statistics),
          enough to use the policy as a frozen reference without its env
  meta    JSON: the config that built the run and anything else to record
Policy exports (`save_policy`) hold only `policy` and `meta`. Learner exports
(`save_learner`) hold `learner` (`train.PPO.learner_state`: actor and critic
parameters, observation statistics, learning rate) and `meta`: enough to
warm-start a new run from a finished one (`train.warm_start`), a few MB.
Orbax writes each step into a temporary folder and renames it when complete,
so a crash in the middle of a save leaves the previous checkpoint intact.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp


class CheckpointError(FileNotFoundError):
    """A checkpoint path is missing or holds no checkpoint; the message names it."""


def _manager(directory: Path, max_to_keep: int | None = 3, create: bool = True):
    options = ocp.CheckpointManagerOptions(
        max_to_keep=max_to_keep, create=create, enable_async_checkpointing=False)
    return ocp.CheckpointManager(directory.resolve(), options=options)


def checkpoint_dir(run_dir: str | Path) -> Path:
    return Path(run_dir) / "checkpoints"


def _pack(tree: Any) -> dict:
    """The tree's non-empty leaves as {"00000": leaf, ...} in flatten order. Orbax
    refuses zero-size arrays (e.g. MJX's `act` of a model without activations);
    `_unpack` takes them back from the restore target."""
    leaves = jax.tree_util.tree_leaves(tree)
    return {f"{i:05d}": x for i, x in enumerate(leaves) if _shape_size(x) > 0}


def _shape_size(x) -> int:
    return int(np.prod(getattr(x, "shape", np.shape(x))))


def _unpack(packed: dict, target: Any) -> Any:
    """Inverse of `_pack`: target's structure, empty leaves as zeros of their shape."""
    leaves, treedef = jax.tree_util.tree_flatten(target)
    out = [packed[f"{i:05d}"] if f"{i:05d}" in packed
           else jax.numpy.zeros(getattr(x, "shape", np.shape(x)), x.dtype)
           for i, x in enumerate(leaves)]
    return jax.tree_util.tree_unflatten(treedef, out)


def save(run_dir: str | Path, step: int, state: Any, policy: Any, meta: dict,
         max_to_keep: int | None = 3) -> Path:
    """Saves a checkpoint at `step` atomically; returns its folder."""
    directory = checkpoint_dir(run_dir)
    with _manager(directory, max_to_keep) as mngr:
        mngr.save(step, args=ocp.args.Composite(
            state=ocp.args.StandardSave(_pack(state)),
            policy=ocp.args.StandardSave(policy),
            meta=ocp.args.JsonSave(meta),
        ), force=True)
        mngr.wait_until_finished()
    return directory / str(step)


def save_policy(run_dir: str | Path, step: int, policy: Any, meta: dict) -> Path:
    """Saves an inference-only checkpoint (policy + meta, no training state) at `step`,
    atomically, keeping every step: small enough to commit, and what
    `restore_policy` (and so a frozen reference) reads."""
    directory = checkpoint_dir(run_dir)
    with _manager(directory, max_to_keep=None) as mngr:
        mngr.save(step, args=ocp.args.Composite(
            policy=ocp.args.StandardSave(_host(policy)), meta=ocp.args.JsonSave(meta)),
            force=True)
        mngr.wait_until_finished()
    return directory / str(step)


def save_learner(run_dir: str | Path, step: int, learner: Any, meta: dict) -> Path:
    """Saves a learner export (see the module docstring) at `step`, atomically; keeps
    only the newest (a warm start needs no history)."""
    directory = checkpoint_dir(run_dir)
    with _manager(directory, max_to_keep=1) as mngr:
        mngr.save(step, args=ocp.args.Composite(
            learner=ocp.args.StandardSave(_host(learner)), meta=ocp.args.JsonSave(meta)),
            force=True)
        mngr.wait_until_finished()
    return directory / str(step)


def restore_learner(run_dir: str | Path, target: Any,
                    step: int | None = None) -> tuple[Any, dict, int]:
    """Restores (learner, meta, step) into `target`'s structure (a learner of the same
    network sizes, e.g. `PPO.learner_state` of a fresh state); another structure or
    shape (orbax refuses it) is an error naming the path."""
    directory = _existing(run_dir)
    abstract = jax.tree_util.tree_map(_abstract, target)
    with _manager(directory, create=False) as mngr:
        step = _resolve_step(mngr, run_dir, step)
        try:
            out = mngr.restore(step, args=ocp.args.Composite(
                learner=ocp.args.StandardRestore(abstract), meta=ocp.args.JsonRestore()))
        except (ValueError, KeyError, TypeError) as err:
            raise CheckpointError(f"learner checkpoint: {run_dir} (step {step}) does not fit "
                                  f"this network: {err}") from None
    return out["learner"], out["meta"], step


def _existing(run_dir: str | Path) -> Path:
    directory = checkpoint_dir(run_dir)
    if not Path(run_dir).exists():
        raise CheckpointError(f"checkpoint path: {run_dir} does not exist")
    if not directory.exists():
        raise CheckpointError(f"checkpoint path: {run_dir} holds no checkpoints/ folder")
    return directory


def latest_step(run_dir: str | Path) -> int | None:
    """The newest complete checkpoint step, or None if there is none."""
    directory = checkpoint_dir(run_dir)
    if not directory.exists():
        return None
    with _manager(directory, create=False) as mngr:
        return mngr.latest_step()


def all_steps(run_dir: str | Path) -> list[int]:
    directory = _existing(run_dir)
    with _manager(directory, create=False) as mngr:
        return sorted(mngr.all_steps())


def _resolve_step(mngr, run_dir, step):
    if step is None:
        step = mngr.latest_step()
        if step is None:
            raise CheckpointError(f"checkpoint path: {run_dir} holds no complete checkpoint")
    elif step not in mngr.all_steps():
        raise CheckpointError(f"checkpoint step: {step} not found in {run_dir} "
                              f"(have {sorted(mngr.all_steps())})")
    return step


def restore_state(run_dir: str | Path, target: Any, step: int | None = None) -> tuple[Any, dict, int]:
    """Restores (state, meta, step); `target` is a state (or abstract state) of the same
    structure, whose shardings the restored arrays take."""
    directory = _existing(run_dir)
    abstract = _pack(jax.tree_util.tree_map(_abstract, target))
    with _manager(directory, create=False) as mngr:
        step = _resolve_step(mngr, run_dir, step)
        out = mngr.restore(step, args=ocp.args.Composite(
            state=ocp.args.StandardRestore(abstract), meta=ocp.args.JsonRestore()))
    return _unpack(out["state"], target), out["meta"], step


def restore_policy(run_dir: str | Path, step: int | None = None) -> tuple[dict, dict, int]:
    """Restores (policy params as numpy/jax arrays, meta, step) without the training state."""
    directory = _existing(run_dir)
    with _manager(directory, create=False) as mngr:
        step = _resolve_step(mngr, run_dir, step)
        out = mngr.restore(step, args=ocp.args.Composite(
            policy=ocp.args.StandardRestore(), meta=ocp.args.JsonRestore()))
    policy = jax.tree_util.tree_map(lambda x: jax.numpy.asarray(np.asarray(x)), out["policy"])
    return policy, out["meta"], step


def read_meta(run_dir: str | Path, step: int | None = None) -> dict:
    """The JSON meta of a checkpoint (newest step by default), read without its arrays."""
    directory = _existing(run_dir)
    with _manager(directory, create=False) as mngr:
        step = _resolve_step(mngr, run_dir, step)
        return mngr.restore(step, args=ocp.args.Composite(meta=ocp.args.JsonRestore()))["meta"]


def _abstract(x):
    """Restore target of one leaf. Leaves without a sharding get this host's first
    device, so that checkpoints written on other hardware (a GPU) restore here."""
    if not isinstance(x, (jax.Array, jax.ShapeDtypeStruct)):
        x = np.asarray(x)
    sharding = getattr(x, "sharding", None) or jax.sharding.SingleDeviceSharding(jax.devices()[0])
    return jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=sharding)


def _host(tree: Any) -> Any:
    """Leaves as numpy arrays (0-d included), so a checkpoint records no device."""
    return jax.tree_util.tree_map(np.asarray, jax.device_get(tree))
