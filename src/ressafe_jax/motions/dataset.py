"""Balance-motion datasets: storage, loading and a trivial standing set for tests.

A `MotionSet` holds M clips of F frames at `fps` (50 Hz, the control rate),
padded to a common length:

  qpos    [M, F, 36] float32  root position (3, world), root quaternion (4, wxyz),
                              29 joint angles in `envs.g1.constants.JOINTS` order
  length  [M] int32           valid frames of each clip (frames past it repeat the last)
  meta    dict of [M] or [M, k] arrays: per-motion metadata and difficulty
          descriptors (e.g. support_foot, target, pelvis_height, com_margin, ...)

Files are compressed `.npz`: `qpos`, `length`, `fps`, and `meta/<name>` entries.
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct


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
    contents (fixed zip timestamps)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {"qpos": np.asarray(motions.qpos, np.float32),
              "length": np.asarray(motions.length, np.int32),
              "fps": np.asarray(motions.fps, np.float32)}
    arrays.update({f"meta/{k}": np.asarray(v) for k, v in motions.meta.items()})
    tmp = path.with_name(path.name + ".tmp.npz")
    _savez_deterministic(tmp, arrays)
    tmp.replace(path)
    return path


def _savez_deterministic(path: Path, arrays: dict) -> None:
    """Like np.savez_compressed (same format, read by np.load), but with fixed zip entry
    timestamps, so that equal motion sets give byte-identical files."""
    import zipfile

    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, allowZip64=True) as zf:
        for name, arr in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            with zf.open(info, "w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.asanyarray(arr), allow_pickle=False)


def load(path: str | Path, as_jax: bool = True) -> MotionSet:
    """Reads a motion set written by `save`; errors name the path and the field."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"motions: {path} does not exist")
    with np.load(path) as f:
        for field in ("qpos", "length"):
            if field not in f:
                raise ValueError(f"motions: {path} has no '{field}' array")
        qpos, length = f["qpos"], f["length"]
        fps = float(f["fps"]) if "fps" in f else 50.0
        meta = {k[len("meta/"):]: f[k] for k in f.files if k.startswith("meta/")}
    if qpos.ndim != 3 or qpos.shape[-1] != 36:
        raise ValueError(f"motions: {path} qpos has shape {qpos.shape}, expected [M, F, 36]")
    if length.shape != (qpos.shape[0],):
        raise ValueError(f"motions: {path} length has shape {length.shape}, "
                         f"expected [{qpos.shape[0]}]")
    conv = jnp.asarray if as_jax else np.asarray
    return MotionSet(qpos=conv(qpos), length=conv(length),
                     meta={k: conv(v) for k, v in meta.items()}, fps=fps)


def standing_motions(home_qpos: np.ndarray, num_motions: int = 2, num_frames: int = 100,
                     sway: float = 0.2, fps: float = 50.0) -> MotionSet:
    """A trivial set for tests: stand at `home_qpos` while swinging the arms.

    home_qpos: [36]. Motion i swings both shoulder-pitch joints by
    sway * sin(2 pi t / 2 s + i) rad; the legs and root stay put.
    """
    from ressafe_jax.envs.g1.constants import JOINTS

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
