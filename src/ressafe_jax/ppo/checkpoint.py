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

Every checkpoint also holds `checksum`, a JSON item written in the same atomic
save: {"algorithm": "sha256", "items": {name: hex digest}} for each other item
(arrays: every leaf's path, dtype, shape and bytes, sorted by path; meta: its
canonical JSON). Every restore verifies the items it reads, so a truncated or
altered file is a `CorruptCheckpointError` naming the folder and the item, not
a tensorstore traceback or a silently wrong policy. Beside the items, `files.json`
(written atomically once the save is complete) holds the sha256 of every file of the
step; a restore checks them first, so a damaged file is named before orbax reads it
(a step without `files.json` is checked by its items alone). A checkpoint without a
checksum (written before checksums existed) is refused (`MissingChecksumError`).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp


class CheckpointError(FileNotFoundError):
    """A checkpoint path is missing or holds no checkpoint; the message names it."""


class CorruptCheckpointError(CheckpointError):
    """A checkpoint's files are unreadable (truncated, altered) or do not match its
    checksum; the message names the step folder and the item."""


class MissingChecksumError(CheckpointError):
    """A checkpoint without a checksum (written before checksums existed)."""


CHECKSUM = "checksum"  # the JSON item holding the digests of the others
FILES = "files.json"  # the sha256 of every file of a step, beside its items
ARRAY_ITEMS = ("state", "policy", "learner")  # items of arrays (StandardSave)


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
    return _save(run_dir, step, {"state": _pack(state), "policy": policy}, meta, max_to_keep)


def save_policy(run_dir: str | Path, step: int, policy: Any, meta: dict) -> Path:
    """Saves an inference-only checkpoint (policy + meta, no training state) at `step`,
    atomically, keeping every step: small enough to commit, and what
    `restore_policy` (and so a frozen reference) reads."""
    return _save(run_dir, step, {"policy": _host(policy)}, meta, max_to_keep=None)


def save_learner(run_dir: str | Path, step: int, learner: Any, meta: dict) -> Path:
    """Saves a learner export (see the module docstring) at `step`, atomically; keeps
    only the newest (a warm start needs no history)."""
    return _save(run_dir, step, {"learner": _host(learner)}, meta, max_to_keep=1)


def _save(run_dir: str | Path, step: int, arrays: dict, meta: dict,
          max_to_keep: int | None) -> Path:
    """Writes the array items, `meta` and their checksum in one atomic orbax save, so
    that no complete checkpoint lacks its checksum or holds a stale one."""
    directory = checkpoint_dir(run_dir)
    checksum = {"algorithm": "sha256",
                "items": {**{name: array_digest(tree) for name, tree in arrays.items()},
                          "meta": _meta_digest(meta)}}
    items = {name: ocp.args.StandardSave(tree) for name, tree in arrays.items()}
    with _manager(directory, max_to_keep) as mngr:
        mngr.save(step, args=ocp.args.Composite(
            **items, meta=ocp.args.JsonSave(meta), checksum=ocp.args.JsonSave(checksum)),
            force=True)
        mngr.wait_until_finished()
    write_file_digests(directory / str(step))
    return directory / str(step)


def _file_digests(folder: Path) -> dict[str, str]:
    """{path relative to the step folder: sha256} of every file of a step but FILES."""
    return {str(f.relative_to(folder)): hashlib.sha256(f.read_bytes()).hexdigest()
            for f in sorted(folder.rglob("*")) if f.is_file() and f.name != FILES}


def write_file_digests(folder: str | Path) -> Path:
    """Writes `folder`/files.json, the digests of every file of a complete step, atomically."""
    folder = Path(folder)
    tmp = folder / (FILES + ".tmp")
    tmp.write_text(json.dumps({"algorithm": "sha256", "files": _file_digests(folder)},
                              indent=1, sort_keys=True))
    tmp.replace(folder / FILES)
    return folder / FILES


def verify_files(folder: str | Path) -> None:
    """Checks a step's files against its files.json (none: nothing to check); a missing
    or changed file is a `CorruptCheckpointError` naming it."""
    folder = Path(folder)
    if not (folder / FILES).is_file():
        return
    try:
        listed = json.loads((folder / FILES).read_text())["files"]
    except (ValueError, KeyError, TypeError) as err:
        raise CorruptCheckpointError(f"checkpoint: {folder / FILES} is unreadable: "
                                     f"{_brief(err)}") from None
    for name, digest in listed.items():
        path = folder / name
        if not path.is_file():
            raise CorruptCheckpointError(f"checkpoint: {path} is missing (listed in {FILES})")
        if hashlib.sha256(path.read_bytes()).hexdigest() != digest:
            raise CorruptCheckpointError(f"checkpoint: {path} changed after the save (its "
                                         f"sha256 differs from {FILES}'s)")


def array_digest(tree: Any) -> str:
    """sha256 of every leaf's path, dtype, shape and bytes, leaves sorted by path: the
    same for a saved tree and its restored copy, whichever containers (dicts, structs)
    and devices either side uses."""
    flat, _ = jax.tree_util.tree_flatten_with_path(jax.device_get(tree))
    digest = hashlib.sha256()
    for name, x in sorted(((_path_name(p), np.asarray(x)) for p, x in flat),
                          key=lambda item: item[0]):
        digest.update(f"{name}|{x.dtype.name}|{x.shape}\n".encode())
        digest.update(np.ascontiguousarray(x).tobytes())
    return digest.hexdigest()


def _meta_digest(meta: Any) -> str:
    """sha256 of the canonical JSON of `meta` as it reads back (tuples as lists, keys
    as strings), so the digest of the saved and of the restored meta agree."""
    text = json.dumps(json.loads(json.dumps(meta)), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _path_name(path) -> str:
    """'a/b/0' for a key path, the same for a dict key, a struct field or a list index."""
    names = []
    for key in path:
        attr = next((a for a in ("key", "idx", "name") if hasattr(key, a)), None)
        names.append(str(getattr(key, attr)) if attr else str(key))
    return "/".join(names)


def restore_learner(run_dir: str | Path, target: Any,
                    step: int | None = None) -> tuple[Any, dict, int]:
    """Restores (learner, meta, step) into `target`'s structure (a learner of the same
    network sizes, e.g. `PPO.learner_state` of a fresh state); another structure or
    shape is an error naming the path."""
    directory = _existing(run_dir)
    abstract = jax.tree_util.tree_map(_abstract, target)
    with _manager(directory, create=False) as mngr:
        step = _resolve_step(mngr, run_dir, step)
        reader = _StepReader(mngr, run_dir, step)
        misfit = f"learner checkpoint: {run_dir} (step {step}) does not fit this network"
        learner = reader.arrays("learner", abstract, misfit)
        return learner, reader.meta(), step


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


def restore_state(run_dir: str | Path, target: Any,
                  step: int | None = None) -> tuple[Any, dict, int]:
    """Restores (state, meta, step); `target` is a state (or abstract state) of the same
    structure, whose shardings the restored arrays take."""
    directory = _existing(run_dir)
    abstract = _pack(jax.tree_util.tree_map(_abstract, target))
    with _manager(directory, create=False) as mngr:
        step = _resolve_step(mngr, run_dir, step)
        reader = _StepReader(mngr, run_dir, step)
        misfit = f"checkpoint: {reader.folder / 'state'} does not fit the state to restore"
        state = reader.arrays("state", abstract, misfit)
        return _unpack(state, target), reader.meta(), step


def restore_policy(run_dir: str | Path, step: int | None = None) -> tuple[dict, dict, int]:
    """Restores (policy params as numpy/jax arrays, meta, step) without the training state."""
    directory = _existing(run_dir)
    with _manager(directory, create=False) as mngr:
        step = _resolve_step(mngr, run_dir, step)
        reader = _StepReader(mngr, run_dir, step)
        policy = reader.arrays("policy")
        meta = reader.meta()
    policy = jax.tree_util.tree_map(lambda x: jax.numpy.asarray(np.asarray(x)), policy)
    return policy, meta, step


def read_meta(run_dir: str | Path, step: int | None = None) -> dict:
    """The JSON meta of a checkpoint (newest step by default), read without its arrays
    (only the meta is verified against the checksum)."""
    directory = _existing(run_dir)
    with _manager(directory, create=False) as mngr:
        step = _resolve_step(mngr, run_dir, step)
        return _StepReader(mngr, run_dir, step).meta()


class _StepReader:
    """Reads the items of one checkpoint step and verifies each against the step's
    checksum. Every failure (a missing item or checksum, orbax/tensorstore errors on
    truncated or altered files, bad JSON, a digest mismatch) is a one-line
    `CheckpointError` naming the step folder and the item, raised without the
    library's traceback."""

    def __init__(self, mngr, run_dir: str | Path, step: int):
        self.mngr, self.run_dir, self.step = mngr, run_dir, step
        self.folder = checkpoint_dir(run_dir) / str(step)
        verify_files(self.folder)
        self.checksum = self._read_checksum()

    def meta(self) -> dict:
        meta = self._restore("meta", ocp.args.JsonRestore())
        self._verify("meta", _meta_digest(meta))
        return meta

    def arrays(self, name: str, abstract: Any = None, misfit: str = "") -> Any:
        """Array item `name`, restored into `abstract` (its structure and shardings; the
        dtypes are the stored ones, cast to the target's after verifying) or, without
        one, as stored, on this host's first device."""
        stored = self._stored_leaves(name)
        if abstract is None:
            abstract = jax.tree_util.tree_map(
                lambda m: _abstract(jax.ShapeDtypeStruct(m.shape, m.dtype)), stored)
            tree = self._restore(name, ocp.args.StandardRestore(abstract))
            self._verify(name, array_digest(tree))
            return tree
        as_stored = _fit(stored, abstract, misfit)
        tree = self._restore(name, ocp.args.StandardRestore(as_stored))
        self._verify(name, array_digest(tree))
        return jax.tree_util.tree_map(
            lambda x, t: x if x.dtype == t.dtype else x.astype(t.dtype), tree, abstract)

    def _read_checksum(self) -> dict:
        if not (self.folder / CHECKSUM).is_dir():
            raise MissingChecksumError(
                f"checkpoint: {self.folder} has no checksum (written before checksums "
                f"existed), so nothing vouches for its files; re-export it")
        checksum = self._restore(CHECKSUM, ocp.args.JsonRestore())
        if not isinstance(checksum, dict) or not isinstance(checksum.get("items"), dict):
            raise CorruptCheckpointError(f"checkpoint: {self.folder / CHECKSUM} is not a "
                                         f"checksum (no 'items' mapping)")
        return checksum

    def _require(self, name: str) -> None:
        if not (self.folder / name).is_dir():
            held = sorted(p.name for p in self.folder.iterdir() if p.is_dir())
            raise CheckpointError(f"checkpoint: {self.folder} has no '{name}' item "
                                  f"(it holds {', '.join(held)})")

    def _restore(self, name: str, args) -> Any:
        self._require(name)
        try:
            return self.mngr.restore(self.step, args=ocp.args.Composite(**{name: args}))[name]
        except Exception as err:  # tensorstore, orbax and JSON errors of damaged files
            raise CorruptCheckpointError(f"checkpoint: {self.folder / name} is unreadable "
                                         f"(truncated or corrupt): {_brief(err)}") from None

    def _stored_leaves(self, name: str) -> Any:
        """The stored tree of array item `name`: ArrayMetadata (shape, dtype) leaves."""
        self._require(name)
        handler = ocp.StandardCheckpointHandler()
        try:
            return handler.metadata((self.folder / name).resolve()).tree
        except Exception as err:
            raise CorruptCheckpointError(
                f"checkpoint: {self.folder / name} has unreadable metadata (truncated or "
                f"corrupt): {_brief(err)}") from None
        finally:
            handler.close()

    def _verify(self, name: str, digest: str) -> None:
        expected = self.checksum["items"].get(name)
        if expected is None:
            raise CorruptCheckpointError(f"checkpoint: {self.folder / CHECKSUM} has no "
                                         f"digest of '{name}'")
        if digest != expected:
            raise CorruptCheckpointError(f"checkpoint: {self.folder / name} does not match "
                                         f"its checksum (its files changed after the save)")


def _fit(stored: Any, abstract: Any, misfit: str) -> Any:
    """`abstract` with the stored dtypes, after checking that the stored leaves are the
    same paths and shapes (else `CheckpointError(misfit: ...)`)."""
    have = {_path_name(p): m for p, m in jax.tree_util.tree_flatten_with_path(stored)[0]}
    flat, treedef = jax.tree_util.tree_flatten_with_path(abstract)
    want = {_path_name(p): x for p, x in flat}
    if set(have) != set(want):
        extra, missing = sorted(set(have) - set(want)), sorted(set(want) - set(have))
        raise CheckpointError(f"{misfit}: leaves only in the checkpoint {extra[:3]}, only "
                              f"in the target {missing[:3]}")
    for name, x in want.items():
        if tuple(have[name].shape) != tuple(x.shape):
            raise CheckpointError(f"{misfit}: {name} has shape {tuple(have[name].shape)}, "
                                  f"the target {tuple(x.shape)}")
    return jax.tree_util.tree_unflatten(treedef, [
        jax.ShapeDtypeStruct(x.shape, have[_path_name(p)].dtype, sharding=x.sharding)
        for p, x in flat])


def _brief(err: Exception, limit: int = 200) -> str:
    """The first `limit` characters of an error, on one line."""
    text = " ".join(f"{type(err).__name__}: {err}".split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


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
