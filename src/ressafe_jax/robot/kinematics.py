"""The one forward kinematics of the G1, shared by the motion generator and the MJX env.

`G1Kinematics(mj_model)` reads the kinematic tree from the compiled MJCF (`g1_mjcf/`,
via mujoco): body offsets and rotations, hinge axes, anchors and reference angles, the
inertial, geom and site frames attached to each body, and the named bodies and geoms of
`constants` (BODIES, JOINTS, FALL_GEOMS, FOOT_GEOMS). `G1Kinematics.forward` is the
forward kinematics, with options for what it computes besides the body frames:

  generator (motions.robot.Robot)  every body CoM, geom and site frame (the IK costs and
                                   checks), root at the origin, then re-anchored at the
                                   support foot; differentiated by the IK
  env (`body_state`)               body velocities from qvel and the floor clearances of
                                   the fall-detector geoms and sole spheres only

Conventions: `rotations` (quaternions w, x, y, z; v_world = R v_body). `forward`'s arrays
are in model body order (row 0 = the world body, row 1 = the pelvis, the free root);
`body_state` gives constants.BODIES order (pelvis first, 30 bodies); hinge j (0..28) is
constants.JOINTS[j], qpos[7 + j], qvel[6 + j].

Tree pass: the bodies of one tree depth are processed together, each depth with a single
batched 3x4 matrix product [R | x] = R_parent @ [R_body(q) | t]; the hinge rotation
enters elementwise (R_body(q) = Rb + sin(a) Rb K + (1 - cos(a)) Rb K^2, K = skew(axis)).
It computes the same xpos, xmat, xipos, geom and site poses as `mjx.kinematics` (float32
differences ~4e-7; tests compare them and MuJoCo's) with a much smaller program: on a
2-core CPU the generator compiles in 14 s instead of 48 s with mjx.kinematics' generic
tree scan (which XLA compiles into many small matrix products), and a pose's kinematics
+ gradient takes 50 instead of 80 us; on GPU it is fewer kernels per IK iteration.

Velocities without a tree pass: with the hinge world axes a_j, anchors x_j and rates
qd_j, and the 0/1 ancestor matrix A[b, j] (hinge j moves body b),

    omega_b = omega_root + sum_j A[b, j] a_j qd_j
    v_b     = v_root + omega_root x (p_b - p_root) + sum_j A[b, j] qd_j a_j x (p_b - x_j)

(world frame, v_b at the body frame's origin p_b): two small matrix products.

Floor clearance of a geom (`geom_lowest`): the lowest world z of its shape (sphere,
capsule, box, cylinder; an ellipsoid's largest semi-axis, conservative).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct

from ressafe_jax.robot import constants as C
from ressafe_jax.robot.rotations import (
    mat_to_quat,
    quat_conj,
    quat_mul,
    quat_to_mat,
    quat_to_rotvec,
)

ALL = "all"  # forward(geoms=ALL, sites=ALL): every geom / site of the model

# Geom types with a lowest-point rule (geom_lowest).
LOWEST_POINT_TYPES = frozenset(int(t) for t in (
    mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_BOX,
    mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_ELLIPSOID))


def model_id(m: mujoco.MjModel, obj: mujoco.mjtObj, name: str) -> int:
    """Id of a named object of the model; a ValueError naming it if there is none."""
    i = mujoco.mj_name2id(m, obj, name)
    if i < 0:
        raise ValueError(f"g1 model: no {obj.name[6:].lower()} named {name!r}")
    return int(i)


def quats_to_mats(quat: np.ndarray) -> np.ndarray:
    """[n, 4] quaternions (host, normalised first) -> [n, 3, 3] rotation matrices."""
    out = np.zeros((len(quat), 9))
    for i, qv in enumerate(quat):
        mujoco.mju_quat2Mat(out[i], qv / np.linalg.norm(qv))
    return out.reshape(-1, 3, 3)


def geom_lowest(geom_type: np.ndarray, geom_size: np.ndarray, z: jax.Array,
                rz: jax.Array) -> jax.Array:
    """[n] lowest world z of n geoms of (static) types [n] (LOWEST_POINT_TYPES) and sizes
    [n, 3], from their centres' heights z [n] and the z rows rz [n, 3] of their world
    frames (rot[:, 2, :]: the z components of the geom's local axes)."""
    size = jnp.asarray(geom_size, z.dtype)
    rz = jnp.abs(rz)
    t = geom_type
    sphere = size[:, 0]
    capsule = rz[:, 2] * size[:, 1] + size[:, 0]
    box = (rz * size).sum(-1)
    cylinder = rz[:, 2] * size[:, 1] + size[:, 0] * jnp.sqrt(jnp.clip(1 - rz[:, 2] ** 2, 1e-12))
    ellipsoid = size.max(-1)  # conservative
    ext = jnp.select([t == mujoco.mjtGeom.mjGEOM_SPHERE, t == mujoco.mjtGeom.mjGEOM_CAPSULE,
                      t == mujoco.mjtGeom.mjGEOM_BOX, t == mujoco.mjtGeom.mjGEOM_CYLINDER],
                     [sphere, capsule, box, cylinder], ellipsoid)
    return z - ext


def _check_tree(m: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """(parent [nbody], joint [nbody], -1 where none) of a free-floating root with one
    hinge per body and qpos = [root 7, one angle per hinge]; anything else is an error."""
    nb = m.nbody
    parent = m.body_parentid.copy()
    joint = np.full(nb, -1)
    for b in range(1, nb):
        (jids,) = np.nonzero(m.jnt_bodyid == b)
        if len(jids) > 1:
            raise ValueError(f"G1Kinematics: body {b} has {len(jids)} joints (max 1)")
        if len(jids):
            joint[b] = int(jids[0])
    free, hinge = int(mujoco.mjtJoint.mjJNT_FREE), int(mujoco.mjtJoint.mjJNT_HINGE)
    if nb < 2 or joint[1] < 0 or m.jnt_type[joint[1]] != free or parent[1] != 0:
        raise ValueError("G1Kinematics: expected body 1 to be the free-floating root")
    for b in range(2, nb):
        if parent[b] == 0:
            raise ValueError("G1Kinematics: only the root may attach to the world")
        if joint[b] >= 0 and m.jnt_type[joint[b]] != hinge:
            raise ValueError(f"G1Kinematics: joint {joint[b]} is not a hinge")
    if m.nq != 7 + int(np.sum(joint[2:] >= 0)):
        raise ValueError("G1Kinematics: qpos must be [root 7, one angle per hinge]")
    return parent, joint


def _levels(m: mujoco.MjModel, parent: np.ndarray, joint: np.ndarray) -> tuple[list, list]:
    """The tree by depth (>= 1): per level its bodies, their parents' rows in the level
    before and the constant matrices of the pass; and the bodies in level order."""
    nb = m.nbody
    depth = np.zeros(nb, int)
    for b in range(2, nb):
        depth[b] = depth[parent[b]] + 1
    body_rot = quats_to_mats(m.body_quat)
    axis = m.jnt_axis / np.maximum(np.linalg.norm(m.jnt_axis, axis=1, keepdims=True), 1e-12)
    levels, prev, order = [], np.array([1]), [1]
    for dpt in range(1, depth.max() + 1):
        bodies = np.array([b for b in range(2, nb) if depth[b] == dpt])
        prow = np.array([int(np.nonzero(prev == parent[b])[0][0]) for b in bodies])
        Rb = body_rot[bodies]
        K = np.zeros((len(bodies), 3, 3))
        qidx = np.zeros(len(bodies), int)
        has = np.zeros(len(bodies))
        jpos = np.zeros((len(bodies), 3))
        for i, b in enumerate(bodies):
            j = joint[b]
            if j >= 0:
                a = axis[j]
                K[i] = [[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]]
                qidx[i] = m.jnt_qposadr[j] - 7
                has[i] = 1.0
                jpos[i] = m.jnt_pos[j]
        levels.append(dict(
            bodies=bodies, prow=prow, qidx=qidx, has=has,
            Rb=Rb, RbK=Rb @ K, RbK2=Rb @ K @ K, pos=m.body_pos[bodies],
            qpos0=m.qpos0[7 + qidx] * has, jpos=jpos, any_jpos=bool(np.any(jpos != 0))))
        order.extend(bodies.tolist())
        prev = bodies
    return levels, order


class G1Kinematics:
    """The G1's kinematic tree (numpy, host side: static data baked into jitted functions)
    and its forward kinematics. Ids are looked up by name (constants)."""

    def __init__(self, m: mujoco.MjModel):
        nb = m.nbody
        self.nbody, self.ngeom, self.nsite = nb, m.ngeom, m.nsite
        parent, joint = _check_tree(m)
        self.levels, order = _levels(m, parent, joint)
        # stacked level rows -> body order (world body 0 at row -1, see bodies())
        rows = np.empty(nb, int)
        rows[np.array(order)] = np.arange(len(order))
        rows[0] = len(order)
        self.rows = rows
        self.ipos = m.body_ipos.copy()
        self.geom_body, self.geom_pos = m.geom_bodyid.copy(), m.geom_pos.copy()
        self.geom_rot = quats_to_mats(m.geom_quat)
        self.site_body, self.site_pos = m.site_bodyid.copy(), m.site_pos.copy()
        self.site_rot = quats_to_mats(m.site_quat)
        self.geom_type, self.geom_size = m.geom_type.copy(), m.geom_size.copy()
        self._hinges(m, parent)
        self._named_sets(m)

    def _hinges(self, m: mujoco.MjModel, parent: np.ndarray) -> None:
        """Hinges in qpos order (constants.JOINTS): their body, axis and anchor (body
        frame), and ancestors[b - 1, j]: hinge j lies on the path from body b to the root."""
        jnt = np.array([model_id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in C.JOINTS])
        if not (np.array_equal(m.jnt_qposadr[jnt], 7 + np.arange(C.NUM_JOINTS))
                and np.array_equal(m.jnt_dofadr[jnt], 6 + np.arange(C.NUM_JOINTS))):
            raise ValueError("G1Kinematics: expected qpos = [root 7, joints in constants.JOINTS"
                             " order], qvel = [root 6, the same joints]")
        self.jnt_body = m.jnt_bodyid[jnt].copy()
        self.jnt_axis = m.jnt_axis[jnt].copy()
        self.jnt_pos = m.jnt_pos[jnt].copy()
        anc = np.zeros((m.nbody - 1, len(jnt)))
        hinge_of = {int(b): k for k, b in enumerate(self.jnt_body)}
        for b in range(1, m.nbody):
            node = b
            while node > 1:
                if node in hinge_of:
                    anc[b - 1, hinge_of[node]] = 1.0
                node = parent[node]
        self.ancestors = anc

    def _named_sets(self, m: mujoco.MjModel) -> None:
        """The env's bodies (constants.BODIES) and its floor-clearance geoms."""
        B, G = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_GEOM
        self.body_ids = np.array([model_id(m, B, b) for b in C.BODIES])
        contiguous = np.array_equal(self.body_ids, np.arange(1, m.nbody))
        self.body_index = slice(1, m.nbody) if contiguous else self.body_ids
        self.fall_geoms = np.array([model_id(m, G, g) for g in C.FALL_GEOMS])
        self.sole_geoms = np.array([[model_id(m, G, g) for g in C.FOOT_GEOMS[s]]
                                    for s in ("left", "right")])  # [2, 4]
        self.clearance_geoms = np.concatenate([self.fall_geoms, self.sole_geoms.ravel()])
        bad = sorted(set(self.geom_type[self.clearance_geoms].tolist()) - LOWEST_POINT_TYPES)
        if bad:
            raise ValueError(f"G1Kinematics: fall/sole geom types {bad} have no lowest-point rule")

    # -- the forward kinematics ---------------------------------------------------------

    def bodies(self, root_pos: jax.Array, root_rot: jax.Array, q: jax.Array):
        """xpos [nbody, 3], xmat [nbody, 3, 3] (world body at the origin) of the root pose
        (world) and the hinge angles q [29]: the tree pass."""
        dt = q.dtype
        c = lambda a: jnp.asarray(a, dt)  # noqa: E731
        xs, Rs = [root_pos[None]], [root_rot[None]]
        for lv in self.levels:
            angle = (q[lv["qidx"]] - c(lv["qpos0"])) * c(lv["has"])
            sn, cs = jnp.sin(angle)[:, None, None], (1.0 - jnp.cos(angle))[:, None, None]
            M = c(lv["Rb"]) + sn * c(lv["RbK"]) + cs * c(lv["RbK2"])  # local rotation
            if lv["any_jpos"]:  # hinge off the body origin: x = anchor - R jpos
                t = c(lv["pos"]) + jnp.einsum("nij,nj->ni", c(lv["Rb"]) - M, c(lv["jpos"]))
            else:
                t = c(lv["pos"])
            Rp, xp = Rs[-1][lv["prow"]], xs[-1][lv["prow"]]
            out = jnp.einsum("nij,njk->nik", Rp, jnp.concatenate([M, t[:, :, None]], -1))
            Rs.append(out[..., :3])
            xs.append(xp + out[..., 3])
        xs.append(jnp.zeros((1, 3), dt))
        Rs.append(jnp.eye(3, dtype=dt)[None])
        xpos, xmat = jnp.concatenate(xs)[self.rows], jnp.concatenate(Rs)[self.rows]
        return xpos, xmat

    def forward(self, root_pos: jax.Array, root_rot: jax.Array, q: jax.Array,
                qvel: jax.Array | None = None, *, com: bool = True, geoms=ALL, sites=ALL,
                clearance=None) -> dict:
        """Forward kinematics of the root pose (world position [3], rotation [3, 3]) and
        the hinge angles q [29] (qpos[7:]), in model order (row 0 = the world body).

        Always xpos, xmat [nbody, ...] (body frames). Options (static):
          com        xipos [nbody, 3]: body CoMs (the model's nominal body_ipos)
          geoms      ALL, None or geom ids -> geom_xpos [n, 3], geom_xmat [n, 3, 3]
          sites      ALL, None or site ids -> site_xpos [n, 3], site_xmat [n, 3, 3]
          clearance  None or geom ids -> clearance_pos [n, 3] (centres) and clearance [n]
                     (lowest z, geom_lowest), without their full frames
          qvel       [35] (MuJoCo's: root linear world, root angular in the root frame,
                     the hinge rates) -> linvel, angvel [nbody, 3]: world velocities of the
                     body frames' origins (zero for the world body)
        Keys are mjx.Data's field names where mjx has one. Differentiable.
        """
        dt = q.dtype
        c = lambda a: jnp.asarray(a, dt)  # noqa: E731
        xpos, xmat = self.bodies(root_pos, root_rot, q)
        out = {"xpos": xpos, "xmat": xmat}
        g, s = _ids(geoms, self.ngeom), _ids(sites, self.nsite)
        cl = _ids(clearance, self.ngeom)
        # all attached points with one product, all attached frames with another
        nb, ng, ns = (self.nbody if com else 0), len(g), len(s)
        pbody = np.concatenate([np.arange(nb), self.geom_body[g], self.site_body[s],
                                self.geom_body[cl]])
        plocal = np.concatenate([self.ipos[:nb], self.geom_pos[g], self.site_pos[s],
                                 self.geom_pos[cl]])
        fbody = np.concatenate([self.geom_body[g], self.site_body[s]])
        flocal = np.concatenate([self.geom_rot[g], self.site_rot[s]])
        pts = (xpos[pbody] + jnp.einsum("nij,nj->ni", xmat[pbody], c(plocal)) if len(pbody)
               else jnp.zeros((0, 3), dt))
        frames = (jnp.einsum("nij,njk->nik", xmat[fbody], c(flocal)) if len(fbody)
                  else jnp.zeros((0, 3, 3), dt))
        if com:
            out["xipos"] = pts[:nb]
        if geoms is not None:
            out["geom_xpos"], out["geom_xmat"] = pts[nb:nb + ng], frames[:ng]
        if sites is not None:
            out["site_xpos"], out["site_xmat"] = pts[nb + ng:nb + ng + ns], frames[ng:]
        if clearance is not None:
            centre = pts[nb + ng + ns:]
            # z rows of the geom frames (all geom_lowest needs): xmat_body[2, :] @ geom_rot
            rz = jnp.einsum("nj,njk->nk", xmat[self.geom_body[cl], 2], c(self.geom_rot[cl]))
            out["clearance_pos"] = centre
            out["clearance"] = self.lowest(cl, centre[:, 2], rz)
        if qvel is not None:
            out["linvel"], out["angvel"] = self.velocities(xpos, xmat, qvel)
        return out

    def hinge_axes(self, xpos: jax.Array, xmat: jax.Array) -> tuple[jax.Array, jax.Array]:
        """World anchors and axes [29, 3] of the hinges (constants.JOINTS order) from the
        body frames xpos [nbody, 3], xmat [nbody, 3, 3]."""
        dt = xpos.dtype
        axis = jnp.einsum("jik,jk->ji", xmat[self.jnt_body], jnp.asarray(self.jnt_axis, dt))
        anchor = xpos[self.jnt_body]
        if np.any(self.jnt_pos != 0):  # (the G1's hinges sit at their body origins)
            anchor = anchor + jnp.einsum("jik,jk->ji", xmat[self.jnt_body],
                                         jnp.asarray(self.jnt_pos, dt))
        return anchor, axis

    def velocities(self, xpos: jax.Array, xmat: jax.Array,
                   qvel: jax.Array) -> tuple[jax.Array, jax.Array]:
        """Linear and angular world velocities [nbody, 3] of the body frames' origins (see
        the module docstring; zero for the world body)."""
        anchor, axis = self.hinge_axes(xpos, xmat)
        anc = jnp.asarray(self.ancestors, qvel.dtype)  # [nbody - 1, 29]
        spin = axis * qvel[6:, None]  # [29, 3] a_j qd_j
        pos, root_pos = xpos[1:], xpos[1]
        w_root = xmat[1] @ qvel[3:6]
        w_chain = anc @ spin  # [nbody - 1, 3]
        angvel = w_root + w_chain
        linvel = (qvel[:3] + jnp.cross(w_root, pos - root_pos) + jnp.cross(w_chain, pos)
                  - anc @ jnp.cross(spin, anchor))
        zero = jnp.zeros((1, 3), qvel.dtype)
        return jnp.concatenate([zero, linvel]), jnp.concatenate([zero, angvel])

    def lowest(self, geoms: np.ndarray, z: jax.Array, rz: jax.Array) -> jax.Array:
        """[n] lowest world z of the geoms with ids `geoms` [n] (geom_lowest)."""
        return geom_lowest(self.geom_type[geoms], self.geom_size[geoms], z, rz)


def _ids(which, n: int) -> np.ndarray:
    if which is None:
        return np.zeros(0, int)
    if isinstance(which, str):
        if which != ALL:
            raise ValueError(f"G1Kinematics.forward: geoms/sites must be 'all', None or ids, "
                             f"got {which!r}")
        return np.arange(n)
    return np.asarray(which, int).reshape(-1)


# --- the env's view: body states -----------------------------------------------------------

@struct.dataclass
class BodyState:
    """World-frame state of the 30 bodies (constants.BODIES order).

    pos [30, 3] m, quat [30, 4] (w >= 0), mat [30, 3, 3], linvel [30, 3] m/s (of the body
    frame's origin), angvel [30, 3] rad/s, plus floor clearances (m, lowest point of the
    geom above z = 0): fall [G] of the fall detectors (constants.FALL_GEOMS), feet [2, 4]
    of the sole spheres (left, right), whose centres (world) are soles [2, 4, 3].
    """

    pos: jax.Array
    quat: jax.Array
    mat: jax.Array
    linvel: jax.Array
    angvel: jax.Array
    fall: jax.Array
    feet: jax.Array
    soles: jax.Array


def body_state(kin, qpos: jax.Array, qvel: jax.Array) -> BodyState:
    """Kinematics of one configuration (qpos [36], qvel [35]): `forward` with the
    velocities and the clearance geoms only. kin: a G1Kinematics, or anything that carries
    one as `.kinematics` (envs.g1.system.G1System). Masses and CoMs do not move body
    frames, so randomised models share it."""
    kin = getattr(kin, "kinematics", kin)
    f = kin.forward(qpos[:3], quat_to_mat(qpos[3:7]), qpos[7:], qvel, com=False, geoms=None,
                    sites=None, clearance=kin.clearance_geoms)
    b, n, sole_shape = kin.body_index, len(kin.fall_geoms), kin.sole_geoms.shape
    mat = f["xmat"][b]
    return BodyState(pos=f["xpos"][b], quat=mat_to_quat(mat), mat=mat,
                     linvel=f["linvel"][b], angvel=f["angvel"][b],
                     fall=f["clearance"][:n], feet=f["clearance"][n:].reshape(sole_shape),
                     soles=f["clearance_pos"][n:].reshape(*sole_shape, 3))


def center_of_mass(bodies: BodyState, body_mass: jax.Array, body_ipos: jax.Array,
                   body_ids: jax.Array) -> jax.Array:
    """Whole-body CoM [3] (world) from body frames and (possibly randomised)
    body_mass [nbody], body_ipos [nbody, 3] (body frame) of the model."""
    mass = body_mass[body_ids]
    xipos = bodies.pos + jnp.einsum("bij,bj->bi", bodies.mat, body_ipos[body_ids])
    return (mass[:, None] * xipos).sum(0) / mass.sum()


# --- qvel of a motion ----------------------------------------------------------------------

def differentiate_qpos(qa: jax.Array, qb: jax.Array, q: jax.Array, dt: jax.Array) -> jax.Array:
    """qvel [35] that moves qa to qb in dt, with the free joint's angular
    velocity expressed in the local frame of q (MuJoCo's qvel convention)."""
    lin = (qb[:3] - qa[:3]) / dt
    rel = quat_mul(quat_conj(qa[3:7]), qb[3:7])  # rotation qa -> qb in qa's frame
    ang_world = quat_to_mat(qa[3:7]) @ (quat_to_rotvec(rel) / dt)
    ang = ang_world @ quat_to_mat(q[3:7])
    joints = (qb[7:] - qa[7:]) / dt
    return jnp.concatenate([lin, ang, joints])


def motion_state(qpos: jax.Array, length: jax.Array, fps: float, motion: jax.Array,
                 frame: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(qpos [36], qvel [35]) of `motion` at `frame` (clipped to its valid frames);
    qvel by central differences (one-sided at the ends).

    qpos: [M, F, 36] motion set, length: [M] valid frames.
    """
    last = jnp.maximum(length[motion] - 1, 0)
    f = jnp.clip(frame, 0, last)
    lo, hi = jnp.maximum(f - 1, 0), jnp.minimum(f + 1, last)
    q, qa, qb = qpos[motion, f], qpos[motion, lo], qpos[motion, hi]
    dt = jnp.maximum(hi - lo, 1).astype(jnp.float32) / fps
    return q, differentiate_qpos(qa, qb, q, dt)
