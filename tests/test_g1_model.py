"""Checks of the project's own G1 MJCF (g1_mjcf/scene.xml + g1.xml)."""

from __future__ import annotations

from pathlib import Path

import jax
import mujoco
import numpy as np
import pytest
from mujoco import mjx

SCENE = Path(__file__).parents[1] / "g1_mjcf" / "scene.xml"

LEG = ["hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll"]
ARM = ["shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow",
       "wrist_roll", "wrist_pitch", "wrist_yaw"]
JOINTS = ([f"left_{j}_joint" for j in LEG] + [f"right_{j}_joint" for j in LEG]
          + ["waist_yaw_joint", "waist_roll_joint", "waist_pitch_joint"]
          + [f"left_{j}_joint" for j in ARM] + [f"right_{j}_joint" for j in ARM])

# Unitree G1 29-DoF rev 1.0 link masses (kg), as in the Unitree URDF / mjlab MJCF.
REF_MASS = {
    "pelvis": 3.813,
    "left_hip_pitch_link": 1.35, "left_hip_roll_link": 1.52,
    "left_hip_yaw_link": 1.702, "left_knee_link": 1.932,
    "left_ankle_pitch_link": 0.074, "left_ankle_roll_link": 0.608,
    "right_hip_pitch_link": 1.35, "right_hip_roll_link": 1.52,
    "right_hip_yaw_link": 1.702, "right_knee_link": 1.932,
    "right_ankle_pitch_link": 0.074, "right_ankle_roll_link": 0.608,
    "waist_yaw_link": 0.214, "waist_roll_link": 0.086, "torso_link": 7.818,
    "left_shoulder_pitch_link": 0.718, "left_shoulder_roll_link": 0.643,
    "left_shoulder_yaw_link": 0.734, "left_elbow_link": 0.6,
    "left_wrist_roll_link": 0.085445, "left_wrist_pitch_link": 0.48405,
    "left_wrist_yaw_link": 0.254576,
    "right_shoulder_pitch_link": 0.718, "right_shoulder_roll_link": 0.643,
    "right_shoulder_yaw_link": 0.734, "right_elbow_link": 0.6,
    "right_wrist_roll_link": 0.085445, "right_wrist_pitch_link": 0.48405,
    "right_wrist_yaw_link": 0.254576,
}
TOTAL_MASS = 33.34

# Nominal home pose (FACTS.md), in joint order.
HOME_POSE = np.array(
    [-0.1, 0, 0, 0.3, -0.2, 0] * 2 + [0, 0, 0]
    + [0.2, 0.2, 0, 1.28, 0, 0, 0] + [0.2, -0.2, 0, 1.28, 0, 0, 0])

FOOT_GEOMS = [f"{s}_foot_{i}" for s in ("left", "right") for i in range(1, 5)]
FALL_GEOMS = ["pelvis_collision", "torso_collision", "head_collision",
              "left_hand_collision", "right_hand_collision",
              "left_knee_collision", "right_knee_collision"]

OMEGA = 2 * np.pi * 10.0  # 10 Hz natural frequency
ZETA = 2.0


def _id(m, obj, name):
    i = mujoco.mj_name2id(m, obj, name)
    assert i >= 0, f"{name} not found"
    return i


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_path(str(SCENE))


@pytest.fixture(scope="module")
def home_rollout(model):
    """2 s of plain MuJoCo from the home keyframe, ctrl = keyframe ctrl."""
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, _id(model, mujoco.mjtObj.mjOBJ_KEY, "home"))
    z = []
    for _ in range(round(2.0 / model.opt.timestep)):
        mujoco.mj_step(model, d)
        z.append(d.qpos[2])
    return np.array(z), d


def test_sizes_and_names(model):
    assert (model.nq, model.nv, model.nu) == (36, 35, 29)
    assert model.nbody == 31  # world + pelvis + 29 links
    bodies = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, i)
              for i in range(1, model.nbody)}
    assert bodies == set(REF_MASS)
    assert model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, 0) == "floating_base_joint"
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
             for j in range(1, model.njnt)]
    assert names == JOINTS
    # actuator i drives joint i (joint order)
    assert list(model.actuator_trnid[:, 0]) == list(range(1, 30))
    assert model.opt.timestep == pytest.approx(0.005)


def test_mjx_put_model(model):
    mx = mjx.put_model(model)
    assert mx.nv == 35


def test_masses(model):
    assert model.body_subtreemass[0] == pytest.approx(TOTAL_MASS, rel=0.01)
    for name, ref in REF_MASS.items():
        mass = model.body_mass[_id(model, mujoco.mjtObj.mjOBJ_BODY, name)]
        assert mass == pytest.approx(ref, rel=0.01), name


def test_primitive_geometry_only(model):
    allowed = {mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_CAPSULE,
               mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_PLANE}
    assert model.nmesh == 0
    assert set(model.geom_type) <= {int(t) for t in allowed}
    robot = model.geom_bodyid > 0
    # no automatic collisions for robot geoms: only explicit pairs
    assert not model.geom_contype[robot].any()
    assert not model.geom_conaffinity[robot].any()
    visual = robot & (model.geom_group == 2)
    assert visual.sum() >= 30  # enough shapes to look like a humanoid


def test_contact_pairs(model):
    floor = _id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    partners = set()
    for g1, g2 in zip(model.pair_geom1, model.pair_geom2):
        assert floor in (g1, g2)
        other = g2 if g1 == floor else g1
        partners.add(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, other))
    assert partners == set(FOOT_GEOMS) | set(FALL_GEOMS)


ARMATURE = {  # joint -> (armature, effort limit)
    "left_hip_pitch_joint": (0.01017752, 88),
    "right_hip_roll_joint": (0.025101925, 139),
    "left_knee_joint": (0.025101925, 139),
    "right_ankle_pitch_joint": (0.00721945, 50),
    "waist_pitch_joint": (0.00721945, 50),
    "waist_yaw_joint": (0.01017752, 88),
    "left_shoulder_roll_joint": (0.003609725, 25),
    "right_elbow_joint": (0.003609725, 25),
    "left_wrist_roll_joint": (0.003609725, 25),
    "right_wrist_yaw_joint": (0.00425, 5),
}


@pytest.mark.parametrize("joint", sorted(ARMATURE))
def test_pd_gain_rule(model, joint):
    arm, effort = ARMATURE[joint]
    j = _id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
    a = int(np.nonzero(model.actuator_trnid[:, 0] == j)[0][0])
    assert model.dof_armature[model.jnt_dofadr[j]] == pytest.approx(arm, rel=1e-6)
    kp = model.actuator_gainprm[a, 0]
    assert kp == pytest.approx(arm * OMEGA**2, rel=1e-4)
    assert model.actuator_biasprm[a, 1] == pytest.approx(-kp)
    assert -model.actuator_biasprm[a, 2] == pytest.approx(2 * ZETA * arm * OMEGA, rel=1e-4)
    assert model.actuator_forcelimited[a]
    np.testing.assert_allclose(model.actuator_forcerange[a], [-effort, effort])
    np.testing.assert_allclose(model.actuator_ctrlrange[a], model.jnt_range[j])


def test_sites(model):
    for name in ("imu", "left_foot", "right_foot", "left_hand", "right_hand"):
        _id(model, mujoco.mjtObj.mjOBJ_SITE, name)
    for side in ("left", "right"):
        for part, body in (("shoulder", "shoulder_roll_link"), ("elbow", "elbow_link"),
                           ("wrist", "wrist_roll_link")):
            s = _id(model, mujoco.mjtObj.mjOBJ_SITE, f"{side}_{part}_payload")
            b = _id(model, mujoco.mjtObj.mjOBJ_BODY, f"{side}_{body}")
            assert model.site_bodyid[s] == b
            np.testing.assert_allclose(model.site_pos[s], model.body_ipos[b], atol=1e-9)


def test_home_keyframe_pose(model):
    key = _id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, key)
    np.testing.assert_allclose(d.qpos[7:], HOME_POSE, atol=1e-9)
    # ctrl = pose + gravity-compensation offsets (see scene.xml)
    assert np.abs(d.ctrl - HOME_POSE).max() < 0.25
    mujoco.mj_forward(model, d)
    foot_ids = [_id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in FOOT_GEOMS]
    bottoms = [d.geom_xpos[g][2] - model.geom_size[g][0] for g in foot_ids]
    assert -0.003 < min(bottoms) and max(bottoms) < 0.001  # soles on the floor
    for c in d.contact[:d.ncon]:
        names = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in c.geom}
        assert names & set(FOOT_GEOMS)


def test_home_holds_2s_mujoco(home_rollout):
    z, d = home_rollout
    assert np.isfinite(d.qpos).all()
    assert z.min() > 0.7
    assert abs(z[-1] - z[0]) < 0.01


def test_home_mjx_matches_mujoco(model, home_rollout):
    n = 20
    mx = mjx.put_model(model)
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, _id(model, mujoco.mjtObj.mjOBJ_KEY, "home"))
    dx = mjx.put_data(model, d)

    @jax.jit
    def rollout(dx):
        def body(c, _):
            c = mjx.step(mx, c)
            return c, c.qpos[2]
        return jax.lax.scan(body, dx, None, length=n)

    out, z = rollout(dx)
    z = np.asarray(z)
    assert np.isfinite(np.asarray(out.qpos)).all()
    assert np.isfinite(np.asarray(out.qvel)).all()
    assert z.min() > 0.7
    z_mj, _ = home_rollout
    np.testing.assert_allclose(z, z_mj[:n], atol=2e-3)
