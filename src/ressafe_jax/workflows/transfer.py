"""Sim-to-sim transfer: a tracking policy or a safety filter evaluated in native MuJoCo
(C, float64, `mujoco.mj_step`) on any MJCF of the G1, each episode paired with the same
episode in MJX on the project's model. `python -m ressafe_jax.transfer`
(`cli/transfer.py`) is its command line.

`NativeG1Env` is the project's G1 env with its physics replaced: every control step the
env's state (qpos, qvel, the PD targets) goes to native MuJoCo on the given model, which
takes `substeps` mj_step of its own timestep and options and returns the new state. All
else is the env's own, on the same keys as in MJX: the clip, the start, the payload
draws and the HuB-style randomisation (each episode's masses, CoMs, inertias, gains,
force limits and floor friction written into the native model by name), the pushes,
the observations, the fall tests and E_pos-l (from the state, by the project's
kinematics). So on the project's own model the two differ only by the simulators
(float64 C against float32 MJX), and on another model by what that model changes.

A model must name the G1's 29 hinge joints and 30 bodies as `robot/constants.py` does,
carry a free joint on the pelvis, and drive each hinge with one position servo (fixed
gain, affine bias); anything missing is refused in one line naming it. Floor friction is
randomised through the sole spheres' floor pairs (`<foot geom>_floor`) where the model
has them.
"""

from __future__ import annotations

import functools
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from ressafe_jax.config import ConfigError
from ressafe_jax.envs.g1 import G1TrackingEnv
from ressafe_jax.envs.g1.system import load_system
from ressafe_jax.robot import constants as C
from ressafe_jax.workflows.evaluate import evaluate_dirs


class NativeModel:
    """A G1 MJCF in native MuJoCo, checked, with the index maps from the project's model
    (by name) that the native step needs. One MjData serves every env and step: reset
    before each env's step, so that nothing of the env stepped before stays in it (the
    solver's warm start is each env's own, carried in its state)."""

    def __init__(self, path: str | Path, project_xml: str = ""):
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"--model: {self.path} does not exist")
        try:
            self.model = mujoco.MjModel.from_xml_path(str(self.path))
        except ValueError as err:
            raise ConfigError(f"--model: {self.path} does not compile: {err}") from None
        self.data = mujoco.MjData(self.model)
        check_model(self.model, self.path)
        self._maps(load_system(project_xml).mj_model)

    def _maps(self, project: mujoco.MjModel) -> None:
        m, J = self.model, mujoco.mjtObj.mjOBJ_JOINT
        joints = [mujoco.mj_name2id(m, J, n) for n in C.JOINTS]
        free = m.body_jntadr[_body(m, C.ROOT_BODY)]
        self.qpos_idx = np.concatenate([np.arange(7) + m.jnt_qposadr[free],
                                        m.jnt_qposadr[joints]])
        self.qvel_idx = np.concatenate([np.arange(6) + m.jnt_dofadr[free], m.jnt_dofadr[joints]])
        self.act_idx = np.array([_servo(m, j) for j in joints])
        names = [mujoco.mj_id2name(project, mujoco.mjtObj.mjOBJ_BODY, b)
                 for b in range(1, project.nbody)]
        self.body_src = np.arange(1, project.nbody)
        self.body_dst = np.array([_body(m, n) for n in names])
        P = mujoco.mjtObj.mjOBJ_PAIR
        pairs = [(i, mujoco.mj_name2id(m, P, mujoco.mj_id2name(project, P, i)))
                 for i in range(project.npair)]
        self.pair_src = np.array([i for i, k in pairs if k >= 0], int)
        self.pair_dst = np.array([k for _, k in pairs if k >= 0], int)
        self.substeps = max(int(round(C.CONTROL_DT / m.opt.timestep)), 1)

    def step(self, qpos, qvel, ctrl, warmstart, fields: dict) -> tuple[np.ndarray, ...]:
        """One control step of one env: its fields written in, `substeps` mj_step;
        (qpos [36], qvel [35], actuator force [29], the solver's warm start qacc [35]) in
        the project's order, float32."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        m.body_mass[self.body_dst] = fields["body_mass"][self.body_src]
        m.body_ipos[self.body_dst] = fields["body_ipos"][self.body_src]
        m.body_inertia[self.body_dst] = fields["body_inertia"][self.body_src]
        m.pair_friction[self.pair_dst] = fields["pair_friction"][self.pair_src]
        a, kp, kv = self.act_idx, fields["kp"], fields["kv"]
        m.actuator_gainprm[a, 0], m.actuator_biasprm[a, 1] = kp, -kp
        m.actuator_biasprm[a, 2] = -kv
        m.actuator_forcerange[a] = np.stack([-fields["force_limit"], fields["force_limit"]], -1)
        d.qpos[self.qpos_idx], d.qvel[self.qvel_idx], d.ctrl[a] = qpos, qvel, ctrl
        d.qacc_warmstart[self.qvel_idx] = warmstart
        mujoco.mj_step(m, d, nstep=self.substeps)
        return tuple(x.astype(np.float32) for x in (
            d.qpos[self.qpos_idx], d.qvel[self.qvel_idx], d.actuator_force[a],
            d.qacc_warmstart[self.qvel_idx]))

    def step_batch(self, qpos, qvel, ctrl, warmstart, fields: dict):
        """`step` over the leading batch axes that a pure_callback broadcasts to every
        argument alike."""
        batch = np.shape(qpos)[:-1]
        n = int(np.prod(batch))
        flat = lambda x: np.asarray(x).reshape((n,) + np.shape(x)[len(batch):])
        state = [flat(x) for x in (qpos, qvel, ctrl, warmstart)]
        f = {k: flat(x) for k, x in fields.items()}
        out = [self.step(*(x[i] for x in state), {k: x[i] for k, x in f.items()})
               for i in range(n)]
        return tuple(np.stack(o).reshape(batch + o[0].shape) for o in zip(*out))


FIELDS = ("pair_friction", "body_mass", "body_ipos", "body_inertia", "kp", "kv", "force_limit")


def _body(m: mujoco.MjModel, name: str) -> int:
    i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
    if i < 0:
        raise ConfigError(f"--model: no body {name!r} (the G1's bodies are named as in "
                          "robot/constants.py)")
    return i


def _servo(m: mujoco.MjModel, joint: int) -> int:
    """The one position servo (fixed gain, affine bias) on `joint`."""
    ids = [a for a in range(m.nu) if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
           and m.actuator_trnid[a, 0] == joint]
    name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, joint)
    if len(ids) != 1 or m.actuator_gaintype[ids[0]] != mujoco.mjtGain.mjGAIN_FIXED or \
            m.actuator_biastype[ids[0]] != mujoco.mjtBias.mjBIAS_AFFINE:
        raise ConfigError(f"--model: joint {name!r} needs exactly one position servo, has "
                          f"{len(ids)} actuator(s)")
    return ids[0]


def check_model(m: mujoco.MjModel, path: Path) -> None:
    """The names and structure a transfer needs (module docstring), or one ConfigError."""
    J = mujoco.mjtObj.mjOBJ_JOINT
    missing = [n for n in C.JOINTS if mujoco.mj_name2id(m, J, n) < 0]
    if missing:
        raise ConfigError(f"--model: {path} has no joint {missing[0]!r} ({len(missing)} of "
                          "the G1's 29 hinges missing)")
    for name in C.JOINTS:
        if m.jnt_type[mujoco.mj_name2id(m, J, name)] != mujoco.mjtJoint.mjJNT_HINGE:
            raise ConfigError(f"--model: {path}: joint {name!r} is not a hinge")
    for name in C.BODIES:
        _body(m, name)
    root = _body(m, C.ROOT_BODY)
    if m.body_jntnum[root] != 1 or m.jnt_type[m.body_jntadr[root]] != mujoco.mjtJoint.mjJNT_FREE:
        raise ConfigError(f"--model: {path}: body {C.ROOT_BODY!r} needs one free joint")
    for name in C.JOINTS:
        _servo(m, mujoco.mj_name2id(m, J, name))


class NativeG1Env(G1TrackingEnv):
    """`G1TrackingEnv` whose physics is native MuJoCo on `native` (module docstring)."""

    def __init__(self, motions, config, params=None, *, native: NativeModel):
        super().__init__(motions, config, params)
        self.native = native

    def _physics(self, data: mjx.Data, rand: dict) -> mjx.Data:
        fields = {k: rand["model"][k] for k in FIELDS}
        state = (data.qpos, data.qvel, data.ctrl, data.qacc_warmstart)
        shapes = tuple(jax.ShapeDtypeStruct(x.shape, jnp.float32) for x in state)
        qpos, qvel, force, warm = jax.pure_callback(self.native.step_batch, shapes, *state,
                                                    fields, vmap_method="broadcast_all")
        return data.replace(qpos=qpos, qvel=qvel, actuator_force=force, qacc_warmstart=warm)


def native_env(model_path: str | Path, project_xml: str = ""):
    """An env class for `evaluation.g1` (`env_class=`): G1TrackingEnv's signature, native
    MuJoCo physics on `model_path`."""
    return functools.partial(NativeG1Env, native=NativeModel(model_path, project_xml))


MJX = "mjx"  # the simulator every episode is paired with: MJX on the project's model


def transfer(policies: list[str], models: list[str | Path], episodes: int, seed: int,
             conditions, references: list | None = None, with_reference: bool = True
             ) -> list[dict]:
    """Result rows of `policies` (evaluate's) in MJX on the project's model and in native
    MuJoCo on each of `models`, on the same episodes; every native row also says how
    its episodes pair with MJX's (`pairing`). Rows carry "model" and "simulator"."""
    run = lambda env_class: evaluate_dirs(
        policies, episodes, seed=seed, conditions=conditions, references=references,
        with_reference=with_reference, env_class=env_class, per_episode=True)
    mjx_rows = [{**r, "model": "project", "simulator": MJX} for r in run(G1TrackingEnv)]
    rows = list(mjx_rows)
    for model in models:
        rows += [{**r, "model": str(model), "simulator": "mujoco",
                  "pairing": pairing(r, m, conditions)}
                 for r, m in zip(run(native_env(model)), mjx_rows)]
    return rows


def pairing(native: dict, mjx_row: dict, conditions) -> dict:
    """Per condition: the episodes whose fall agrees with MJX's, and the mean absolute
    per-episode E_pos-l difference (mm)."""
    out = {}
    for c in conditions:
        a, b = native[c]["episodes_list"], mjx_row[c]["episodes_list"]
        out[c] = {"same_fall": int(np.sum(np.equal(a["fell"], b["fell"]))),
                  "episodes": len(a["fell"]),
                  "e_pos_l_mm_abs_diff": float(np.mean(np.abs(
                      np.subtract(a["e_pos_l_mm"], b["e_pos_l_mm"]))))}
    return out


def table(rows: list[dict], conditions) -> str:
    """Falls, E_pos-l and the correction per policy, model and condition, with the
    native rows' agreement with MJX."""
    head = ["policy", "model", "simulator"]
    head += [f"falls {c} (%)" for c in conditions] + [f"E_pos-l {c} (mm)" for c in conditions]
    head += [f"mean ‖Δ‖ {c}" for c in conditions] + ["same falls as MJX"]
    lines = ["| " + " | ".join(head) + " |", "| --- " * len(head) + "|"]
    for r, name in zip(rows, policy_names(rows)):
        pairs = [r["pairing"][c] for c in conditions] if "pairing" in r else []
        agree = ", ".join(f"{p['same_fall']}/{p['episodes']}" for p in pairs)
        cells = [name, Path(r["model"]).name, r["simulator"]]
        cells += [f"{r[c]['fall_rate_pct']:.1f}" for c in conditions]
        cells += [f"{r[c]['e_pos_l_mm_mean']:.1f}" for c in conditions]
        cells += [f"{r[c]['delta_norm_mean']:.3f}" for c in conditions] + [agree]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def policy_names(rows: list[dict]) -> list[str]:
    """Each row's label, prefixed by its policy folder's name where rows of other folders
    carry the same label (two runs' members are both `s0`)."""
    folders: dict[str, set] = {}
    for r in rows:
        folders.setdefault(r["label"], set()).add(r["policy"])
    return [f"{Path(r['policy']).name}: {r['label']}" if len(folders[r["label"]]) > 1
            else r["label"] for r in rows]
