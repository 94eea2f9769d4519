"""Writes g1_mjcf/scene_variant.xml: the project's G1 with what matters for transfer
changed (g1_mjcf/README.md, "The variant model"), for `python -m ressafe_jax.transfer`.

    python scripts/make_variant_model.py        # from the repository root

- Whole-body collision with self-collision: the visual shapes (group 2) collide with the
  floor and with each other, but for the body pairs that already touch in the home pose
  or along the motions (excluded, as a real robot's covers do not collide there).
- Another integrator and solver: implicitfast, elliptic friction cones, the CG solver
  with 20 iterations (the project: Euler, pyramidal cones, Newton with 5).
- Other joint armature (x 1.3) and damping (0.5 N m s / rad; the project: 0).
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from ressafe_jax.motions import load_default

SRC, OUT = Path("g1_mjcf/scene.xml"), Path("g1_mjcf/scene_variant.xml")
ARMATURE_SCALE, DAMPING = 1.3, 0.5


def touching_body_pairs(model: mujoco.MjModel, poses: np.ndarray) -> set[tuple[str, str]]:
    """Body pairs of the robot whose geoms collide in any of `poses` (qpos rows)."""
    data, pairs = mujoco.MjData(model), set()
    for qpos in poses:
        data.qpos[:] = qpos
        mujoco.mj_forward(model, data)
        for c in data.contact[:data.ncon]:
            b1, b2 = model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]
            if 0 not in (b1, b2):
                names = sorted(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b)
                               for b in (b1, b2))
                pairs.add(tuple(names))
    return pairs


def variant() -> mujoco.MjSpec:
    spec = mujoco.MjSpec.from_file(str(SRC))
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.solver, spec.option.iterations = mujoco.mjtSolver.mjSOL_CG, 20
    for joint in spec.joints:
        if joint.type == mujoco.mjtJoint.mjJNT_HINGE:
            joint.armature *= ARMATURE_SCALE
            joint.damping = [DAMPING, 0.0, 0.0]
    for geom in spec.geoms:
        if geom.group == 2:  # the visual shapes: the whole body
            geom.contype, geom.conaffinity = 1, 1
    model = spec.compile()
    motions = load_default(as_jax=False)
    poses = np.concatenate([model.key("home").qpos[None]] +
                           [np.asarray(motions.qpos[i, :motions.length[i]])
                            for i in range(motions.num_motions)])
    for b1, b2 in sorted(touching_body_pairs(model, poses[::5])):
        spec.add_exclude(bodyname1=b1, bodyname2=b2)
    return spec


if __name__ == "__main__":
    spec = variant()
    spec.compile()
    OUT.write_text(spec.to_xml())
    print(f"wrote {OUT}")
