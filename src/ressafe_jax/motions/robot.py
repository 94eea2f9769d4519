"""The G1 as the motion generator sees it: kinematics with the root pose solved from
the support foot, CoM, geom lowest points, capsule proxies, static holding torques.

The model's constants, kinematic tree and forward kinematics are `ressafe_jax.robot`'s
(shared with the env); this module adds the generator's view of them.

Support-foot anchoring: the IK variables are the 29 joint angles only. For given
angles, forward kinematics (`robot.kinematics.G1Kinematics.forward` on the model's
arrays, or `mjx.kinematics` itself) runs with the root at the origin (identity
orientation), which gives every body, geom and site in the pelvis frame. The root pose
is then the one that puts the support-foot site exactly at its pose in the `home`
keyframe:

    R_root = R_home_site @ R_site^T,   p_root = p_home_site - R_root @ p_site

so the support foot never slides or tilts (the issue's "support foot stays fixed
and flat" holds exactly for every frame, also between IK knots), and the root
quaternion is unit by construction. World = pelvis-frame quantities mapped by
(R_root, p_root). Frame 0 of every clip is therefore the `home` keyframe itself.

All ids are looked up by name from the compiled model (robot.constants).
"""

from __future__ import annotations

import contextlib
import functools
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from ressafe_jax.robot import constants as C
from ressafe_jax.robot.kinematics import LOWEST_POINT_TYPES, G1Kinematics, model_id
from ressafe_jax.robot.rotations import mat_to_quat

SIDES = ("left", "right")  # support_foot index: 0 left, 1 right

# Self-collision proxies: capsules (body, p0, p1 in the body frame, radius in m), fitted
# by hand around the visual geoms of g1_mjcf/g1.xml (the model itself has no robot-robot
# contacts). Only links that can plausibly meet in a balance pose get a proxy.
#   thigh   ~ hip_yaw_link capsule (-0.005,0,-0.02)-(-0.07,0,-0.165), r 0.052
#   shin    ~ knee_link capsule (0.008,0,-0.04)-(0,0,-0.26) r 0.04 + knee sphere r 0.05
#   foot    ~ ankle_roll_link box at (0.04,0,-0.024), half (0.095,0.036,0.013)
#   pelvis  ~ pelvis box at (0,0,-0.075), half (0.055,0.095,0.045)
#   torso   = torso_collision capsule z 0.09..0.25, r 0.09
#   forearm ~ elbow_link capsule (0.01,0,-0.005)-(0.095,0,-0.01), r 0.03
#   hand    ~ wrist_yaw_link hand capsule x 0.0..0.13, r 0.035
_LIMB_PROXIES = {
    "thigh": ("{s}_hip_yaw_link", (-0.005, 0.0, -0.02), (-0.07, 0.0, -0.165), 0.052),
    "shin": ("{s}_knee_link", (0.012, 0.0, -0.01), (0.0, 0.0, -0.26), 0.042),
    "foot": ("{s}_ankle_roll_link", (-0.03, 0.0, -0.022), (0.11, 0.0, -0.022), 0.03),
    "forearm": ("{s}_elbow_link", (0.01, 0.0, -0.005), (0.095, 0.0, -0.01), 0.03),
    "hand": ("{s}_wrist_yaw_link", (0.0, 0.0, 0.0), (0.13, 0.0, 0.0), 0.035),
}
_BODY_PROXIES = {
    "pelvis": ("pelvis", (0.0, -0.05, -0.07), (0.0, 0.05, -0.07), 0.06),
    "torso": ("torso_link", (0.0, 0.0, 0.09), (0.0, 0.0, 0.25), 0.09),
}


def _proxy_pairs() -> tuple[tuple[str, str], ...]:
    """Pairs checked, with F = floating side, S = support side, L/R = both arms.
    Adjacent links (which touch at their joint) are never paired."""
    pairs = [
        # floating leg vs support leg (the floating leg moves, the support leg carries the body)
        ("F_foot", "S_foot"), ("F_foot", "S_shin"), ("F_foot", "S_thigh"),
        ("F_shin", "S_foot"), ("F_shin", "S_shin"), ("F_shin", "S_thigh"), ("F_thigh", "S_thigh"),
        # floating leg vs torso (high front kicks)
        ("F_foot", "torso"), ("F_shin", "torso"),
        ("L_hand", "R_hand"), ("L_hand", "R_forearm"), ("L_forearm", "R_hand"),
        ("L_forearm", "R_forearm"),
    ]
    for a in ("L", "R"):
        for part in ("hand", "forearm"):
            pairs += [(f"{a}_{part}", "torso"), (f"{a}_{part}", "pelvis"),
                      (f"{a}_{part}", "L_thigh"), (f"{a}_{part}", "R_thigh"),
                      (f"{a}_{part}", "L_shin"), (f"{a}_{part}", "R_shin"),
                      (f"{a}_{part}", "F_foot")]
    # A forearm and the torso meet at the shoulder only through the upper arm; keep the pair
    # (elbows driven into the ribs are a real failure), the margin is 0.05 m at home.
    return tuple(pairs)


PROXY_PAIRS = _proxy_pairs()


class Frame(NamedTuple):
    """World-frame kinematics of one pose (support foot anchored at home)."""
    root_pos: jax.Array  # [3]
    root_rot: jax.Array  # [3, 3]
    com: jax.Array  # [3] whole-body centre of mass
    xpos: jax.Array  # [nbody, 3] body frames
    xmat: jax.Array  # [nbody, 3, 3]
    xipos: jax.Array  # [nbody, 3] body centres of mass
    geom_pos: jax.Array  # [ngeom, 3]
    geom_rot: jax.Array  # [ngeom, 3, 3]
    site_pos: jax.Array  # [nsite, 3]
    site_rot: jax.Array  # [nsite, 3, 3]


class Robot:
    """Static description of the G1 for the generator. Arrays are numpy (static
    data baked into the jitted functions); ids are looked up by name."""

    def __init__(self, xml_path: str | Path = C.SCENE_XML):
        m = mujoco.MjModel.from_xml_path(str(xml_path))
        self.mj_model = m
        self._mx = None
        self._data0 = None
        self.tree = G1Kinematics(m)  # checks qpos = [root 7, constants.JOINTS]
        jnt = self._read_ids_and_limits(m)
        floor = self._check_floor(m)
        self._read_home_pose(m)
        self._read_floor_check_geoms(m, floor)
        self._build_proxies(m)
        self._build_holding_torques(m, jnt)
        # Highest reachable pelvis: both legs straight (all leg joints 0), feet flat at home.
        q = self.q_home.copy()
        q[:12] = 0.0
        self.pelvis_height_max = float(_pelvis_height_np(m, self, q))

    def _read_ids_and_limits(self, m: mujoco.MjModel) -> list[int]:
        """Home pose, joint limits, masses, body/site/geom ids; returns the joint ids."""
        name2id = lambda obj, n: model_id(m, obj, n)  # noqa: E731
        key = name2id(mujoco.mjtObj.mjOBJ_KEY, "home")
        self.qpos_home = m.key_qpos[key].astype(np.float64)
        jnt = [name2id(mujoco.mjtObj.mjOBJ_JOINT, j) for j in C.JOINTS]
        self.q_home = self.qpos_home[7:].copy()
        self.q_lo = m.jnt_range[jnt, 0].copy()
        self.q_hi = m.jnt_range[jnt, 1].copy()
        self.upper_idx = np.array([C.JOINTS.index(j) for j in C.UPPER_BODY_JOINTS])
        self.body_mass = m.body_mass.copy()
        self.total_mass = float(m.body_mass.sum())
        self.pelvis = name2id(mujoco.mjtObj.mjOBJ_BODY, C.ROOT_BODY)
        self.torso = name2id(mujoco.mjtObj.mjOBJ_BODY, C.TORSO_BODY)
        self.foot_site = np.array([name2id(mujoco.mjtObj.mjOBJ_SITE, C.FOOT_SITES[s])
                                   for s in SIDES])
        self.foot_body = np.array([name2id(mujoco.mjtObj.mjOBJ_BODY, C.FEET[s]) for s in SIDES])
        self.sole_geoms = np.array([[name2id(mujoco.mjtObj.mjOBJ_GEOM, g) for g in C.FOOT_GEOMS[s]]
                                    for s in SIDES])
        return jnt

    def _check_floor(self, m: mujoco.MjModel) -> int:
        """The floor geom's id; the floor must be the world plane through the origin."""
        floor = model_id(m, mujoco.mjtObj.mjOBJ_GEOM, C.FLOOR_GEOM)
        self.floor_z = 0.0  # the floor plane of scene.xml passes through the origin
        if m.geom_bodyid[floor] != 0 or np.any(m.geom_pos[floor] != 0):
            raise ValueError("motions: expected the floor plane at the world origin")

        return floor

    def _read_home_pose(self, m: mujoco.MjModel) -> None:
        """Foot poses, CoM and the soles' support rectangles at the home keyframe."""
        # Home keyframe, CPU MuJoCo: foot poses, CoM.
        d = mujoco.MjData(m)
        d.qpos[:] = self.qpos_home
        mujoco.mj_kinematics(m, d)
        self.foot_home_pos = d.site_xpos[self.foot_site].copy()  # [2, 3]
        self.foot_home_rot = d.site_xmat[self.foot_site].reshape(2, 3, 3).copy()
        self.com_home = (m.body_mass[:, None] * d.xipos).sum(0) / self.total_mass
        # home CoM ground projection in each foot's site frame [2 sides, 2]
        self.com_home_foot = np.stack([((self.com_home - self.foot_home_pos[s])
                                        @ self.foot_home_rot[s])[:2] for s in range(2)])

        # Support polygon of one foot, in its site frame: the rectangle spanned by the sole
        # spheres' contact points (sphere centres projected on the sole plane).
        sphere_local = []
        for s in range(2):
            R, p = self.foot_home_rot[s], self.foot_home_pos[s]
            sphere_local.append((d.geom_xpos[self.sole_geoms[s]] - p) @ R)
        sphere_local = np.stack(sphere_local)  # [2, 4, 3]
        self.sole_rect = np.stack([sphere_local[..., 0].min(1), sphere_local[..., 0].max(1),
                                   sphere_local[..., 1].min(1), sphere_local[..., 1].max(1)], 1)


    def _read_floor_check_geoms(self, m: mujoco.MjModel, floor: int) -> None:
        # Robot geoms for the floor check: everything but the floor; lowest point by type.
        self.geom_ids = np.array([g for g in range(m.ngeom) if g != floor])
        bad = sorted(set(m.geom_type[self.geom_ids].tolist()) - LOWEST_POINT_TYPES)
        if bad:
            raise ValueError(f"motions: geom types {bad} have no lowest-point rule")
        self.geom_body = m.geom_bodyid[self.geom_ids].copy()
        # floating-foot geoms (per support side: the other foot's body geoms); all foot geoms
        self.float_geom_mask = np.stack([self.geom_body == self.foot_body[1 - s] for s in range(2)])
        # fall detectors (pelvis, torso, head, hands, knees): their floor contact is a fall
        fall = [model_id(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in C.FALL_GEOMS]
        self.fall_geom_mask = np.isin(self.geom_ids, fall)


    def _build_proxies(self, m: mujoco.MjModel) -> None:
        # Proxies and the pair table per support side.
        names, bodies, p0, p1, rad = [], [], [], [], []
        for part, (body, a, b, r) in _LIMB_PROXIES.items():
            for s in SIDES:
                names.append(f"{s[0].upper()}_{part}")
                bodies.append(model_id(m, mujoco.mjtObj.mjOBJ_BODY, body.format(s=s)))
                p0.append(a), p1.append(b), rad.append(r)
        for part, (body, a, b, r) in _BODY_PROXIES.items():
            names.append(part)
            bodies.append(model_id(m, mujoco.mjtObj.mjOBJ_BODY, body))
            p0.append(a), p1.append(b), rad.append(r)
        self.proxy_names = tuple(names)
        self.proxy_body = np.array(bodies)
        self.proxy_p0 = np.array(p0, np.float64)
        self.proxy_p1 = np.array(p1, np.float64)
        # Limb proxies of the right side are the mirror images (y -> -y) of the left ones.
        for i, n in enumerate(names):
            if n.startswith("R_"):
                self.proxy_p0[i, 1] *= -1
                self.proxy_p1[i, 1] *= -1
        self.proxy_radius = np.array(rad, np.float64)
        pair_idx = []
        for s in range(2):
            sub = {"F": "LR"[1 - s], "S": "LR"[s]}
            rows = []
            for a, b in PROXY_PAIRS:
                ra = sub.get(a[0], a[0]) + a[1:] if a[1:2] == "_" else a
                rb = sub.get(b[0], b[0]) + b[1:] if b[1:2] == "_" else b
                rows.append((names.index(ra), names.index(rb)))
            pair_idx.append(rows)
        self.pair_idx = np.array(pair_idx)  # [2, npairs, 2]


    def _build_holding_torques(self, m: mujoco.MjModel, jnt: list[int]) -> None:
        # Static holding torques (robot.static_torques): per hinge its peak torque and, per
        # support side, which bodies' weight it carries (the hinge axes: self.tree).
        self.jnt_body = self.tree.jnt_body
        act_of_joint = {int(m.actuator_trnid[a, 0]): a for a in range(m.nu)}
        self.peak_torque = np.array([m.actuator_forcerange[act_of_joint[j], 1]
                                     if j in act_of_joint else np.inf for j in jnt])
        subtree = np.zeros((len(jnt), m.nbody), bool)
        for i, b in enumerate(self.jnt_body):
            for c in range(m.nbody):
                a = c
                while a > 0 and a != b:
                    a = m.body_parentid[a]
                subtree[i, c] = a == b
        carried = []
        for s_ in range(2):
            on_path = subtree[:, self.foot_body[s_]]  # joint between the pelvis and this foot
            # joints on the support path carry everything but their distal part (the support
            # foot is the base); all others carry their subtree
            carried.append(np.where(on_path[:, None], ~subtree, subtree))
        carried = np.stack(carried)
        carried[..., 0] = False  # world body
        self.torque_mask = carried  # [2, 29, nbody]


    # -- kinematics ----------------------------------------------------------------------

    @property
    def mx(self) -> mjx.Model:
        """The mjx.Model (JAX implementation), made on first use: the generator's default
        kinematics ("lean") reads the MjModel's arrays and does not need it."""
        if self._mx is None:
            with jax.ensure_compile_time_eval():  # concrete arrays even when asked in a trace
                self._mx = mjx.put_model(self.mj_model, impl="jax")
        return self._mx

    @property
    def data0(self) -> mjx.Data:
        """An mjx.Data to fill with qpos (made on first use, like `mx`)."""
        if self._data0 is None:
            mx = self.mx
            with jax.ensure_compile_time_eval():
                self._data0 = mjx.make_data(mx)
        return self._data0

    def local_kinematics(self, q: jax.Array, impl: str = "lean") -> dict:
        """Bodies, geoms and sites in the pelvis frame (root at the origin, identity
        orientation) for joint angles q [29]. impl: "lean" (G1Kinematics, the default of
        the generator: same numbers as MJX, 3x faster to compile) or "mjx"
        (mjx.kinematics itself)."""
        if impl == "mjx":
            root = jnp.array([0, 0, 0, 1, 0, 0, 0], q.dtype)
            d = mjx.kinematics(self.mx, self.data0.replace(qpos=jnp.concatenate([root, q])))
            return {k: getattr(d, k) for k in ("xpos", "xmat", "xipos", "geom_xpos", "geom_xmat",
                                               "site_xpos", "site_xmat")}
        if impl == "lean":
            return self.tree.forward(jnp.zeros(3, q.dtype), jnp.eye(3, dtype=q.dtype), q)
        raise ValueError(f"kinematics: unknown impl '{impl}' (lean, mjx)")

    def kinematics(self, q: jax.Array, support: jax.Array, impl: str = "lean") -> Frame:
        """World kinematics of joint angles q [29] with the `support` foot (0 left,
        1 right, traced) at its home pose. Differentiable in q."""
        dtype = q.dtype
        d = self.local_kinematics(q, impl)
        site = jnp.asarray(self.foot_site)[support]
        R_s, p_s = d["site_xmat"][site], d["site_xpos"][site]
        R_t = jnp.asarray(self.foot_home_rot, dtype)[support]
        p_t = jnp.asarray(self.foot_home_pos, dtype)[support]
        R = R_t @ R_s.T
        p = p_t - R @ p_s
        pt = lambda x: x @ R.T + p  # noqa: E731
        rot = lambda M: jnp.einsum("ij,...jk->...ik", R, M)  # noqa: E731
        mass = jnp.asarray(self.body_mass, dtype)
        com_local = (mass[:, None] * d["xipos"]).sum(0) / self.total_mass
        return Frame(root_pos=p, root_rot=R, com=pt(com_local), xpos=pt(d["xpos"]),
                     xmat=rot(d["xmat"]), xipos=pt(d["xipos"]), geom_pos=pt(d["geom_xpos"]),
                     geom_rot=rot(d["geom_xmat"]),
                     site_pos=pt(d["site_xpos"]), site_rot=rot(d["site_xmat"]))

    def static_torques(self, f: Frame, support) -> jax.Array:
        """[29] joint torques (N m) that hold the pose still against gravity with the support
        foot as the base (quasi-static single support, no contact at the other foot)."""
        dt = f.xpos.dtype
        anchor, axis = self.tree.hinge_axes(f.xpos, f.xmat)
        w = jnp.asarray(self.body_mass, dt)[:, None] * jnp.array([0.0, 0.0, -9.81], dt)  # [nb, 3]
        arm = f.xipos[None] - anchor[:, None]  # [29, nb, 3]
        mom = jnp.cross(arm, w[None])  # moment of each body's weight about each joint
        mask = jnp.asarray(self.torque_mask)[support]
        return jnp.einsum("jbk,jk->j", mom * mask[..., None], axis)

    def qpos(self, frame: Frame, q: jax.Array) -> jax.Array:
        """[36] qpos (root position, unit quaternion wxyz, joints) of a frame."""
        return jnp.concatenate([frame.root_pos, mat_to_quat(frame.root_rot), q])

    # -- geometry on a Frame -------------------------------------------------------------

    def geom_lowest(self, f: Frame) -> jax.Array:
        """[ngeom_robot] lowest world z of every robot geom (robot.kinematics.geom_lowest)."""
        pos, rot = f.geom_pos[self.geom_ids], f.geom_rot[self.geom_ids]
        return self.tree.lowest(self.geom_ids, pos[:, 2], rot[:, 2, :])

    def proxy_clearance(self, f: Frame, support: jax.Array) -> jax.Array:
        """[npairs] surface distance between the proxy capsules of each checked pair
        (negative = overlap)."""
        R = f.xmat[self.proxy_body]
        x = f.xpos[self.proxy_body]
        a = x + jnp.einsum("pij,pj->pi", R, jnp.asarray(self.proxy_p0, x.dtype))
        b = x + jnp.einsum("pij,pj->pi", R, jnp.asarray(self.proxy_p1, x.dtype))
        idx = jnp.asarray(self.pair_idx)[support]
        i, j = idx[:, 0], idx[:, 1]
        dist = segment_distance(a[i], b[i], a[j], b[j])
        r = jnp.asarray(self.proxy_radius, x.dtype)
        return dist - r[i] - r[j]


def _pelvis_height_np(m, robot: Robot, q: np.ndarray) -> float:
    """Pelvis height with the left foot at its home pose (CPU MuJoCo)."""
    d = mujoco.MjData(m)
    d.qpos[:] = 0
    d.qpos[3] = 1
    d.qpos[7:] = q
    mujoco.mj_kinematics(m, d)
    s = robot.foot_site[0]
    R = robot.foot_home_rot[0] @ d.site_xmat[s].reshape(3, 3).T
    p = robot.foot_home_pos[0] - R @ d.site_xpos[s]
    return (R @ d.xpos[robot.pelvis] + p)[2]


@functools.lru_cache(maxsize=4)
def load_robot(xml_path: str | None = None) -> Robot:
    """The generator's robot (cached per path)."""
    return Robot(C.SCENE_XML if xml_path is None else xml_path)


def full_precision():
    """Context for tracing: float32 matrix products at full precision (GPUs default to TF32,
    which leaves mm errors in the kinematics; the matrices are 3x3, so this costs nothing)."""
    ctx = getattr(jax, "default_matmul_precision", None)
    return ctx("highest") if ctx is not None else contextlib.nullcontext()


# -- small geometry helpers (pure jnp) ----------------------------------------------------

def segment_distance(p1, q1, p2, q2, eps: float = 1e-9):
    """Distance between segments p1-q1 and p2-q2 ([..., 3] each), closed form:
    minimise |p1 + s d1 - p2 - t d2| over s, t in [0, 1] (clamp s, solve t, re-clamp s)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = jnp.maximum((d1 * d1).sum(-1), eps)
    e = jnp.maximum((d2 * d2).sum(-1), eps)
    b = (d1 * d2).sum(-1)
    c = (d1 * r).sum(-1)
    f = (d2 * r).sum(-1)
    denom = a * e - b * b
    s = jnp.where(denom > eps * a * e,
                  jnp.clip((b * f - c * e) / jnp.maximum(denom, eps), 0, 1), 0.0)
    t = (b * s + f) / e
    s = jnp.where(t < 0, jnp.clip(-c / a, 0, 1), jnp.where(t > 1, jnp.clip((b - c) / a, 0, 1), s))
    t = jnp.clip(t, 0, 1)
    diff = p1 + s[..., None] * d1 - p2 - t[..., None] * d2
    return jnp.sqrt((diff * diff).sum(-1) + 1e-12)
