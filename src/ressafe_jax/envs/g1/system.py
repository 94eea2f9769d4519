"""The compiled G1 model and everything looked up from it by name, once, on the host.

The kinematic tree and the bodies and geoms the kinematics needs are read by
`robot.kinematics.G1Kinematics` (shared with the motion generator); this module adds what
the env needs besides (actuators, payload links, contact pairs, the mjx.Model).

`load_system(path)` is cached: envs are rebuilt inside traces (the trainer's
`env_fn(hparams["env"])`), and parsing the MJCF each time would be slow. The
cached `mjx.Model` is made under `jax.ensure_compile_time_eval()`, so that a
first call inside a trace still leaves concrete arrays (never tracers) in the cache.
"""

from __future__ import annotations

import dataclasses
import functools
import warnings
from pathlib import Path

import jax
import mujoco
import numpy as np
from mujoco import mjx

from ressafe_jax.robot import constants as C
from ressafe_jax.robot.kinematics import G1Kinematics
from ressafe_jax.robot.kinematics import model_id as _id


@dataclasses.dataclass(frozen=True, eq=False)
class G1System:
    """Static facts of the model (numpy, host side) and the nominal mjx.Model.

    Index conventions: `body_ids` [30] are the model ids of constants.BODIES
    (pelvis first); joint j (0..28) is hinge joint j+1, qpos index 7+j,
    dof 6+j and actuator j.
    """

    mj_model: mujoco.MjModel
    model: mjx.Model
    data: mjx.Data                 # template mjx.Data of the nominal model
    kinematics: G1Kinematics       # the kinematic tree and its forward kinematics
    home_qpos: np.ndarray          # [36] home keyframe qpos
    default_pose: np.ndarray       # [29] nominal joint pose (home.qpos[7:])
    joint_range: np.ndarray        # [29, 2] rad (= actuator ctrlrange)
    kp: np.ndarray                 # [29] N m/rad
    kv: np.ndarray                 # [29] N m s/rad
    effort: np.ndarray             # [29] N m, actuator force limit
    body_ids: np.ndarray           # [30] model ids of constants.BODIES
    payload_body_ids: np.ndarray   # [P] body ids of the payload links
    payload_points: np.ndarray     # [P, 3] payload site positions in their body's frame
    com_body_ids: np.ndarray       # body ids whose CoM is randomised
    foot_pair_ids: np.ndarray      # [8] contact pairs of the sole spheres with the floor
    fall_geom_ids: np.ndarray      # [G] fall-detector geoms (constants.FALL_GEOMS)
    foot_geom_ids: np.ndarray      # [2, 4] sole spheres (left, right)
    foot_geom_radius: np.ndarray   # [2, 4]
    tilt_body: int                 # index into BODIES of the termination's tilt body

    @property
    def dt(self) -> float:
        return float(self.mj_model.opt.timestep)


@functools.lru_cache(maxsize=8)
def _check_actuation(m: mujoco.MjModel, path: str) -> None:
    """The G1's 29 hinges, in C.JOINTS order, each driven by a <position> actuator."""
    J = mujoco.mjtObj.mjOBJ_JOINT
    if (m.nq, m.nv, m.nu) != (7 + C.NUM_JOINTS, 6 + C.NUM_JOINTS, C.NUM_JOINTS):
        raise ValueError(f"g1 model {path}: expected nq 36, nv 35, nu 29, "
                         f"got {m.nq}, {m.nv}, {m.nu}")
    for j, name in enumerate(C.JOINTS):
        if _id(m, J, name) != j + 1 or m.actuator_trnid[j, 0] != j + 1:
            raise ValueError(f"g1 model {path}: joint/actuator {j} is not {name}")
    if not ((m.actuator_gaintype == mujoco.mjtGain.mjGAIN_FIXED).all()
            and (m.actuator_biastype == mujoco.mjtBias.mjBIAS_AFFINE).all()):
        raise ValueError(f"g1 model {path}: expected <position> actuators "
                         "(fixed gain, affine bias)")


def _check_one_joint_per_body(m: mujoco.MjModel, body_ids: np.ndarray, path: str) -> None:
    """BODIES[k] (k >= 1) carries exactly hinge k-1; the root carries the free joint."""
    if not (np.array_equal(m.jnt_bodyid[1:], body_ids[1:]) and m.jnt_bodyid[0] == body_ids[0]
            and (m.body_jntnum[body_ids] == 1).all()):
        raise ValueError(f"g1 model {path}: expected one joint per body, in BODIES order")


def _payload_sites(m: mujoco.MjModel, payload_bodies: tuple[str, ...], path: str
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(body ids, [k, 3] points in each body's frame) where the payloads hang: each payload
    body's `*_payload` site."""
    site_body = {int(m.site_bodyid[i]): i for i in range(m.nsite)
                 if mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SITE, i).endswith("_payload")}
    payload_ids = np.array([_id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in payload_bodies],
                           np.int64)
    missing = [b for b, i in zip(payload_bodies, payload_ids) if int(i) not in site_body]
    if missing:
        raise ValueError(f"g1 model {path}: payload bodies without a *_payload site: {missing}")
    payload_points = np.array([m.site_pos[site_body[int(i)]] for i in payload_ids],
                              np.float32).reshape(-1, 3)
    return payload_ids, payload_points


def _load(path: str, payload_bodies: tuple[str, ...], com_bodies: tuple[str, ...],
          tilt_body: str) -> G1System:
    m = mujoco.MjModel.from_xml_path(path)
    B = mujoco.mjtObj.mjOBJ_BODY
    _check_actuation(m, path)
    kin = G1Kinematics(m)  # the tree; raises on a model it cannot handle
    body_ids = kin.body_ids
    _check_one_joint_per_body(m, body_ids, path)
    payload_ids, payload_points = _payload_sites(m, payload_bodies, path)

    P = mujoco.mjtObj.mjOBJ_PAIR
    foot_pairs = np.array([_id(m, P, f"{g}_floor") for side in ("left", "right")
                           for g in C.FOOT_GEOMS[side]])

    key = m.key("home")
    with jax.ensure_compile_time_eval(), warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        model = mjx.put_model(m, impl="jax")
        data = mjx.make_data(model, impl="jax")
    return G1System(
        mj_model=m, model=model, data=data, kinematics=kin,
        home_qpos=np.array(key.qpos, np.float32),
        default_pose=np.array(key.qpos[7:], np.float32),
        joint_range=np.array(m.jnt_range[1:], np.float32),
        kp=np.array(m.actuator_gainprm[:, 0], np.float32),
        kv=np.array(-m.actuator_biasprm[:, 2], np.float32),
        effort=np.array(m.actuator_forcerange[:, 1], np.float32),
        body_ids=body_ids,
        payload_body_ids=payload_ids, payload_points=payload_points,
        com_body_ids=np.array([_id(m, B, b) for b in com_bodies], np.int64),
        foot_pair_ids=foot_pairs,
        fall_geom_ids=kin.fall_geoms,
        foot_geom_ids=kin.sole_geoms,
        foot_geom_radius=np.array(m.geom_size[kin.sole_geoms, 0], np.float32),
        tilt_body=C.BODIES.index(tilt_body),
    )


def load_system(path: str | Path = "", payload_bodies: tuple[str, ...] = C.PAYLOAD_BODIES,
                com_bodies: tuple[str, ...] = (C.ROOT_BODY, C.TORSO_BODY),
                tilt_body: str = C.TORSO_BODY) -> G1System:
    """The G1 scene at `path` ("" = constants.SCENE_XML), compiled once per argument set."""
    path = str(Path(path).resolve()) if path else str(C.SCENE_XML)
    if not Path(path).exists():
        raise FileNotFoundError(f"scene_xml: {path} does not exist")
    return _load(path, tuple(payload_bodies), tuple(com_bodies), tilt_body)
