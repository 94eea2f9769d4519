"""Recomputes the `home` keyframe of scene.xml: pelvis pose and PD targets.

The joint angles of `home` are the nominal pose.  This script solves for the
pelvis height/tilt and the 29 position targets (ctrl) for which that pose is at
rest (qacc = 0 at qvel = 0) under the model's own PD gains and floor contacts,
and prints the `qpos`/`ctrl` strings to paste into scene.xml.

    python g1_mjcf/balance_home.py
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

SCENE = Path(__file__).parent / "scene.xml"


def solve(model: mujoco.MjModel, iters: int = 30) -> tuple[np.ndarray, np.ndarray]:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    qpos, ctrl = data.qpos.copy(), data.ctrl.copy()
    qpos[3:7] = [1, 0, 0, 0]

    def residual(q, u):
        data.qpos[:], data.qvel[:], data.ctrl[:] = q, 0.0, u
        mujoco.mj_forward(model, data)
        force = np.zeros(model.nv)
        mujoco.mj_mulM(model, data, force, data.qacc)
        return force

    def move_base(q, dbase):
        dq = np.zeros(model.nv)
        dq[:6] = dbase
        q = q.copy()
        mujoco.mj_integratePos(model, q, dq, 1.0)
        return q

    eps = 1e-7
    for _ in range(iters):
        r = residual(qpos, ctrl)
        if np.abs(r).max() < 1e-10:
            break
        jac = np.zeros((model.nv, 6 + model.nu))
        for k in range(6):
            e = np.zeros(6)
            e[k] = eps
            jac[:, k] = (residual(move_base(qpos, e), ctrl) - r) / eps
        for k in range(model.nu):
            u = ctrl.copy()
            u[k] += eps
            jac[:, 6 + k] = (residual(qpos, u) - r) / eps
        step = np.linalg.lstsq(jac, -r, rcond=1e-10)[0]
        qpos, ctrl = move_base(qpos, step[:6]), ctrl + step[6:]
    print(f"residual force {np.abs(residual(qpos, ctrl)).max():.2e}")
    return qpos, ctrl


if __name__ == "__main__":
    m = mujoco.MjModel.from_xml_path(str(SCENE))
    q, u = solve(m)
    print('qpos base: "0 0 %.7f  %.9f %.9f %.9f %.9f"' % tuple(q[2:7]))
    rows, i = [], 0
    for n in (6, 6, 3, 7, 7):
        rows.append(" ".join(f"{v:.6f}".replace("-0.000000", "0.000000") for v in u[i:i + n]))
        i += n
    print("ctrl:\n" + "\n".join(rows))
