"""Balance-motion datasets: storage, loading and a trivial standing set for tests.

A `MotionSet` holds M clips of F frames at `fps` (50 Hz, the control rate),
padded to a common length:

  qpos    [M, F, 36] float32  root position (3, world), root quaternion (4, wxyz),
                              29 joint angles in `robot.constants.JOINTS` order
  length  [M] int32           valid frames of each clip (frames past it repeat the last)
  meta    dict of [M] or [M, k] arrays: per-motion metadata and difficulty
          descriptors (e.g. support_foot, target, pelvis_height, com_margin, ...)

Files are compressed `.npz`: `qpos`, `length`, `fps`, and `meta/<name>` entries.
`load` and `save` check all of the above (no pickles, dtypes, shapes, finite qpos,
lengths in 1..F, a positive finite fps, meta of M rows): a bad file is a
`MotionFileError` naming the file and the field, never a zip/pickle traceback or a
NaN that surfaces hours later in training.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from ressafe_jax.config import ConfigError
from ressafe_jax.robot.constants import JOINTS

NQ = 36  # qpos per frame: root position (3), root quaternion (4), 29 joints
ZIP_HEADERS = (b"PK\x03\x04", b"PK\x05\x06")  # a zip's first entry; an empty zip


class MotionFileError(ConfigError):
    """A motion file is unreadable or holds an invalid motion set (or `save` was given
    one); the message names the file and the field. A `ConfigError` (`ValueError`),
    as the CLIs that take a motion path report it."""


@struct.dataclass
class MotionSet:
    qpos: jax.Array
    length: jax.Array
    meta: dict = struct.field(default_factory=dict)
    fps: float = struct.field(pytree_node=False, default=50.0)

    @property
    def num_motions(self) -> int:
        return int(self.qpos.shape[0])

    @property
    def num_frames(self) -> int:
        return int(self.qpos.shape[1])

    def select(self, indices) -> "MotionSet":
        """A subset of the motions (e.g. one motion for single-motion training)."""
        idx = np.asarray(indices, dtype=np.int64).reshape(-1)
        return MotionSet(qpos=self.qpos[idx], length=self.length[idx],
                         meta={k: v[idx] for k, v in self.meta.items()}, fps=self.fps)


def save(path: str | Path, motions: MotionSet) -> Path:
    """Writes a motion set atomically (temp file + rename); the bytes depend only on the
    contents (fixed zip timestamps). An invalid set is refused, nothing written."""
    path = Path(path)
    qpos, length = np.asarray(motions.qpos), np.asarray(motions.length)
    meta = {k: np.asarray(v) for k, v in motions.meta.items()}
    problem = find_problem(qpos, length, np.asarray(motions.fps), meta)
    if problem:
        raise MotionFileError(f"motions: not writing {path}: {problem}")
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {"qpos": qpos.astype(np.float32), "length": length.astype(np.int32),
              "fps": np.asarray(motions.fps, np.float32)}
    arrays.update({f"meta/{k}": v for k, v in meta.items()})
    tmp = path.with_name(path.name + ".tmp.npz")
    _savez_deterministic(tmp, arrays)
    tmp.replace(path)
    return path


def _savez_deterministic(path: Path, arrays: dict) -> None:
    """Like np.savez_compressed (same format, read by np.load), but with fixed zip entry
    timestamps, so that equal motion sets give byte-identical files."""

    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, allowZip64=True) as zf:
        for name, arr in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            with zf.open(info, "w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.asanyarray(arr), allow_pickle=False)


def load(path: str | Path, as_jax: bool = True) -> MotionSet:
    """Reads a motion set written by `save`; a missing path is a FileNotFoundError, any
    other problem a `MotionFileError` naming the path and the field."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"motions: {path} does not exist")
    arrays = _read_npz(path)
    for field in ("qpos", "length"):
        if field not in arrays:
            raise MotionFileError(f"motions: {path} has no '{field}' array "
                                  f"(it holds {sorted(arrays) or 'none'})")
    qpos, length = arrays["qpos"], arrays["length"]
    fps = arrays.get("fps", np.asarray(50.0))
    meta = {k[len("meta/"):]: v for k, v in arrays.items() if k.startswith("meta/")}
    problem = find_problem(qpos, length, fps, meta)
    if problem:
        raise MotionFileError(f"motions: {path} {problem}")
    conv = jnp.asarray if as_jax else np.asarray
    return MotionSet(qpos=conv(qpos), length=conv(length),
                     meta={k: conv(v) for k, v in meta.items()}, fps=float(fps))


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    """Every array of an .npz file, read now (a truncated entry fails here, not later),
    without pickles; unreadable files and entries are `MotionFileError`s."""
    if path.is_dir():
        raise MotionFileError(f"motions: {path} is a directory, not an .npz file")
    try:
        with open(path, "rb") as fh:
            header = fh.read(4)
        if header not in ZIP_HEADERS:  # np.load would take it for a pickle
            raise MotionFileError(f"motions: {path} is not an .npz file (no zip header: "
                                  f"another format, or random bytes)")
        archive = np.load(path, allow_pickle=False)
    except MotionFileError:
        raise
    except Exception as err:  # a truncated or damaged zip, no permission
        raise MotionFileError(f"motions: {path} is unreadable (a truncated or damaged "
                              f".npz? {_brief(err)})") from None
    with archive:
        arrays = {}
        for name in archive.files:
            try:
                arrays[name] = archive[name]
            except Exception as err:  # a damaged entry, an object (pickled) array
                raise MotionFileError(f"motions: {path} array '{name}' is unreadable "
                                      f"({_brief(err)})") from None
    return arrays


def _brief(err: Exception, limit: int = 160) -> str:
    """The first `limit` characters of an error, on one line."""
    text = " ".join(f"{type(err).__name__}: {err}".split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


def find_problem(qpos: np.ndarray, length: np.ndarray, fps: np.ndarray,
                 meta: dict[str, np.ndarray]) -> str | None:
    """What is wrong with a motion set's arrays ("<field> ..."), or None: the checks
    `load` and `save` share. Bad values name the motion (and frame) they are in."""
    if not np.issubdtype(qpos.dtype, np.floating):
        return f"qpos has dtype {qpos.dtype}, expected floats"
    if qpos.ndim != 3 or qpos.shape[-1] != NQ or 0 in qpos.shape:
        return f"qpos has shape {list(qpos.shape)}, expected [M, F, {NQ}] with M, F >= 1"
    num, frames = qpos.shape[:2]
    finite = np.isfinite(qpos)
    if not finite.all():
        m, f, j = np.argwhere(~finite)[0]
        return f"qpos is not finite at motion {m}, frame {f} (entry {j} is {qpos[m, f, j]})"
    if not np.issubdtype(length.dtype, np.integer):
        return f"length has dtype {length.dtype}, expected integers (frames per motion)"
    if length.shape != (num,):
        return f"length has shape {list(length.shape)}, expected [{num}]"
    bad = np.flatnonzero((length < 1) | (length > frames))
    if bad.size:
        return (f"length of motion {bad[0]} is {length[bad[0]]}, expected 1..{frames} "
                f"(the frames in qpos)")
    kind = np.asarray(fps).dtype
    if np.ndim(fps) != 0 or not (np.issubdtype(kind, np.integer)
                                 or np.issubdtype(kind, np.floating)):
        return f"fps is {fps!r}, expected one real number"
    if not np.isfinite(fps) or fps <= 0:
        return f"fps is {float(fps)}, expected a positive finite number"
    for name, value in meta.items():
        if value.dtype.hasobject:
            return f"meta/{name} has dtype object, expected numbers or strings"
        if value.ndim == 0 or value.shape[0] != num:
            return f"meta/{name} has shape {list(value.shape)}, expected [{num}, ...]"
    return None


def standing_motions(home_qpos: np.ndarray, num_motions: int = 2, num_frames: int = 100,
                     sway: float = 0.2, fps: float = 50.0) -> MotionSet:
    """A trivial set for tests: stand at `home_qpos` while swinging the arms.

    home_qpos: [36]. Motion i swings both shoulder-pitch joints by
    sway * sin(2 pi t / 2 s + i) rad; the legs and root stay put.
    """

    t = np.arange(num_frames) / fps
    qpos = np.repeat(np.asarray(home_qpos, np.float32)[None, None], num_motions, 0)
    qpos = np.repeat(qpos, num_frames, 1)
    for name in ("left_shoulder_pitch_joint", "right_shoulder_pitch_joint"):
        j = 7 + JOINTS.index(name)
        for i in range(num_motions):
            qpos[i, :, j] += sway * np.sin(2 * np.pi * t / 2.0 + i)
    meta = {"support_foot": np.zeros(num_motions, np.int32)}
    return MotionSet(qpos=jnp.asarray(qpos), length=jnp.full((num_motions,), num_frames, jnp.int32),
                     meta={k: jnp.asarray(v) for k, v in meta.items()}, fps=fps)
