"""Shrinks the GPU machine's MuJoCo/MJX wheels in .whl/ (from ../shared/device/wheels.sh)
so that more of the 64 MiB a device call carries is left for checkpoints: drops
MuJoCo's experimental viewer ("studio", 16 MB), its interactive viewer and Filament
renderer (2.2 MB; the classic offscreen renderer stays), its C headers and MJX's test
models (6 MB), which training, evaluation and rendering never import, and
PyOpenGL/ml_collections/jaxopt, which nothing here imports. Rewrites the wheels in place
(RECORD updated).

    python scripts/slim_wheels.py .whl
"""

import sys
import zipfile
from pathlib import Path

DROP_DIRS = ("mujoco/experimental/", "mujoco/mjx/test_data/", "mujoco/include/",
             "mujoco/_render_filament", "mujoco/mjrf.py", "mujoco/_simulate",
             "mujoco/viewer.py")
DROP_WHEELS = ("pyopengl-", "ml_collections-", "jaxopt-")


def slim(path: Path) -> None:
    with zipfile.ZipFile(path) as src:
        keep = [i for i in src.infolist() if not i.filename.startswith(DROP_DIRS)]
        if len(keep) == len(src.infolist()):
            return
        tmp = path.with_suffix(".tmp")
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
            for info in keep:
                data = src.read(info)
                if info.filename.endswith(".dist-info/RECORD"):
                    lines = data.decode().splitlines()
                    kept = (line for line in lines if not line.startswith(DROP_DIRS))
                    data = ("\n".join(kept) + "\n").encode()
                dst.writestr(info, data)
    tmp.replace(path)
    print(f"slimmed {path.name}: {path.stat().st_size / 1e6:.1f} MB")


def main(folder: str) -> None:
    for path in sorted(Path(folder).glob("*.whl")):
        if path.name.lower().startswith(DROP_WHEELS):
            path.unlink()
            print(f"removed {path.name}")
        else:
            slim(path)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else ".whl")
