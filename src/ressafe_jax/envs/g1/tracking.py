"""G1 motion tracking in MJX: the env the reference (tracking) policy and the
safety filters are trained on.

Control: 4 MJX steps of 5 ms per policy step (50 Hz). Actions are joint
position targets as scaled offsets from the nominal pose (home.qpos[7:]):
target_j = default_j + joint_offset_j + scale_j * a_j, with scale_j =
0.25 * effort_j / kp_j (G1EnvConfig), sent as ctrl to MuJoCo's position
actuators (the PD). The action box is per joint, so that the reachable targets
are exactly the joint range.

Episodes: reset samples a motion uniformly and a start frame uniformly in
[0, length - 2] (or weighted towards where training falls: StartConfig), puts
the robot in that frame (qpos from the motion, qvel by finite differences),
samples the episode's randomisation and computes the kinematics
(kinematics.body_state). After k steps the robot tracks frame
start + k; the episode ends (done, info["time_out"] = 1) at the motion's
last valid frame, or on a fall (done, info["unsafe"]), or when the physics
produced NaN/inf (done, unsafe, metrics["nan"] = 1; the state is replaced by
the reference frame on a clean template, so nothing non-finite leaves `step`).

A time-out is not a failure: info["time_out"] says so, for a wrapper or
trainer that bootstraps at time limits (the EpisodeWrapper counts any env
`done` as a termination).

Per step: the push kick (if due), 4 x mjx.step (lax.scan) with this env's
randomised model, the NaN guard, then one batched kinematics pass for robot
and reference (the reference once per control step, never per substep).

Observations: observations.py (dims in its docstring). Reward: the default
`rewards.tracking_reward`; info["safety_terms"] holds the paper's residual
reward terms for the filters. Metrics: e_pos_l_mm (E_pos-l), e_pos_g_mm,
e_joint_rad, fall (and fall_<test>), nan, time_out, payload_mass (kg, total), push_forward
and push_left (the step's kick in the root's heading frame, m/s; 0 without one).

info (identical structure at reset and step):
  rng, motion, frame, step        env key; motion id; tracked frame; steps since reset
  last_action [29], proprio_prev [93]
  randomization                   {"model": per-env model fields, "joint_offset", "payload_mass"}
  unsafe (bool), time_out, safety_terms
  disturbed                       1.0 while a payload or a recent push acts (`_disturbed`)
  tracking                        robot and reference kinematics for tracking rewards:
      body_pos/quat/linvel/angvel [30, .] world frame (linvel at the body origin),
      ref_body_pos/quat/linvel/angvel, ref_qpos [36], ref_qvel [35],
      com / ref_com [3] (robot with its randomised masses; reference nominal),
      foot_contact [2] (left, right; a sole sphere within 5 mm of the floor)
state.data: the mjx.Data after the substeps, with the body poses (xpos, xquat,
xmat, xipos) set to match qpos; the other derived fields (geom/site poses,
cvel, forces, contacts) are those MJX computed in the last substep, i.e. one
substep old (at reset: not computed; mjx.step recomputes all of them from
qpos/qvel, so reset skips mjx.forward). Read current kinematics from info["tracking"].
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from ressafe_jax.config import ConfigError, check
from ressafe_jax.envs.base import Env, State
from ressafe_jax.envs.g1 import observations as O
from ressafe_jax.envs.g1 import randomize as R
from ressafe_jax.envs.g1 import rewards, start
from ressafe_jax.envs.g1.config import PARAM_NAMES, G1EnvConfig, default_params
from ressafe_jax.envs.g1.system import load_system
from ressafe_jax.motions.dataset import MotionSet
from ressafe_jax.robot import constants as C
from ressafe_jax.robot.kinematics import BodyState, body_state, center_of_mass, motion_state
from ressafe_jax.robot.rotations import heading_mat, quat_to_mat

FOOT_CONTACT_HEIGHT = 0.005  # m: a sole sphere this close to the floor counts as contact
MAX_QVEL = 1e4  # |qvel| above this (m/s, rad/s) counts as a blow-up, like NaN


def _tree_where(mask, x, y):
    return jax.tree_util.tree_map(lambda a, b: jnp.where(mask, a, b), x, y)


class G1TrackingEnv(Env):
    """Tracks the motions of a `MotionSet` (fps = 1 / control dt = 50).

    params: traced parameters (config.PARAM_NAMES); missing ones take
    `default_params(config)`.

    The motion arrays are closed over by reset/step, so they are constants of
    the compiled program: a 10,000-motion set (505 MB of qpos) compiles about as fast
    as 32 motions (BENCHMARKS.md).
    """

    def __init__(self, motions: MotionSet, config: G1EnvConfig = G1EnvConfig(),
                 params: dict[str, jax.Array] | None = None):
        self.config = config
        r = config.randomization
        self.system = sys_ = load_system(config.scene_xml, r.payload_bodies, r.com_bodies,
                                         config.termination.tilt_body)
        self.control_dt = sys_.dt * config.substeps
        check(abs(motions.fps * self.control_dt - 1.0) < 1e-6, "motions",
              f"fps {motions.fps} must be 1 / control dt = {1.0 / self.control_dt:g}")
        self.params = self._checked_params(params)
        self.motion_qpos = jnp.asarray(motions.qpos, jnp.float32)
        self.motion_length = jnp.asarray(motions.length, jnp.int32)
        self._init_start_sampling(motions.num_motions)
        self.fps = float(motions.fps)
        check(self.motion_qpos.ndim == 3 and self.motion_qpos.shape[-1] == 36, "motions",
              f"qpos must be [M, F, 36], got {self.motion_qpos.shape}")
        self._init_action_space()
        feet = [C.BODIES.index(C.FEET[side]) for side in ("left", "right")]
        self._feet = jnp.asarray(feet, jnp.int32)
        self._body_ids = jnp.asarray(sys_.body_ids)
        # The reference's CoM is the nominal model's (the reference carries no payload).
        self._nominal_mass = jnp.asarray(sys_.mj_model.body_mass, jnp.float32)
        self._nominal_ipos = jnp.asarray(sys_.mj_model.body_ipos, jnp.float32)
        self.push_interval = max(int(round(config.push.interval / self.control_dt)), 1)
        self._disturbed_steps = int(round(config.push.disturbed_window / self.control_dt))
        self._num_draws = R.num_draws(sys_, config.randomization)

    def _checked_params(self, params: dict | None) -> dict[str, jax.Array]:
        """The traced env params: the config's defaults, overridden by `params`."""
        unknown = sorted(set(params or {}) - set(PARAM_NAMES))
        if unknown:
            raise ConfigError(f"{unknown[0]}: unknown G1 env param "
                              f"(known: {', '.join(PARAM_NAMES)})")
        return {k: jnp.asarray(v, jnp.float32)
                for k, v in {**default_params(self.config), **(params or {})}.items()}

    def _init_start_sampling(self, num_motions: int) -> None:
        """Failure-weighted starts: the start-phase probabilities of every motion (and the
        motions' own), once per env build (a trainer rebuilds the env per update), not per
        reset; None where the config samples uniformly or no start_hazard is given."""
        config = self.config
        if "start_hazard" in self.params:
            want = (num_motions, config.start.bins)
            check(tuple(self.params["start_hazard"].shape) == want, "params.start_hazard",
                  f"must have shape [motions, start.bins] = {list(want)}, "
                  f"got {list(self.params['start_hazard'].shape)}")
        self._start_probs = None
        if config.start.sampling == "failures" and "start_hazard" in self.params:
            self._start_probs = jax.vmap(lambda h: start.start_probs(h, config.start))(
                self.params["start_hazard"])
        self._motion_probs = None
        if config.start.motions == "failures" and "start_hazard" in self.params:
            self._motion_probs = start.motion_probs(self.params["start_hazard"],
                                                    self.motion_length, config.start)

    def _init_action_space(self) -> None:
        """The per-joint action scale and the action box: every target in the joint range
        is reachable from the default pose, or (action_offset "reference") from any q_ref."""
        config, sys_ = self.config, self.system
        if config.action_scale_mode == "effort":
            scale = config.action_scale * sys_.effort / sys_.kp
        else:
            scale = np.full_like(sys_.kp, config.action_scale)
        self.action_scale = jnp.asarray(scale, jnp.float32)
        self.default_pose = jnp.asarray(sys_.default_pose)
        self._range = jnp.asarray(sys_.joint_range, jnp.float32)
        lo, hi = sys_.joint_range[:, 0], sys_.joint_range[:, 1]
        if config.action_offset == "reference":  # any target in range from any q_ref
            low, high = (lo - hi) / scale, (hi - lo) / scale
        else:
            low, high = (lo - sys_.default_pose) / scale, (hi - sys_.default_pose) / scale
        self._low, self._high = jnp.asarray(low, jnp.float32), jnp.asarray(high, jnp.float32)

    # --- interface ---------------------------------------------------------------------
    @property
    def action_size(self) -> int:
        return 29

    @property
    def action_bounds(self) -> tuple[jax.Array, jax.Array]:
        return self._low, self._high

    def reset(self, key: jax.Array) -> State:
        return self.reset_to(key)

    def reset_to(self, key: jax.Array, motion: jax.Array | None = None,
                 frame: jax.Array | None = None) -> State:
        """`reset` with the motion and/or start frame given (evaluation); None draws
        them as `reset` does (params["motion_id"] >= 0 pins the motion)."""
        cfg = self.config
        k_next, k_draw = jax.random.split(key)
        # One RNG call for everything reset draws (motion, frame, randomisation).
        u = jax.random.uniform(k_draw, (2 + self._num_draws,))
        num_motions = self.motion_qpos.shape[0]
        if motion is None:
            if self._motion_probs is not None:  # StartConfig.motions "failures"
                drawn = start.sample_index(u[0], self._motion_probs)
            else:
                drawn = jnp.minimum((u[0] * num_motions).astype(jnp.int32), num_motions - 1)
            pinned = jnp.clip(self.params["motion_id"], 0, num_motions - 1).astype(jnp.int32)
            motion = jnp.where(self.params["motion_id"] >= 0, pinned, drawn)
        motion = jnp.asarray(motion, jnp.int32)
        last = self.motion_length[motion] - 1
        if frame is not None:
            frame = jnp.clip(jnp.asarray(frame, jnp.int32), 0, jnp.maximum(last - 1, 0))
        elif cfg.random_start and self._start_probs is not None:  # StartConfig "failures"
            frame = start.sample_frame(u[1], self._start_probs[motion], last)
        elif cfg.random_start:  # uniform in [0, last - 1] (at least one step to go)
            span = jnp.maximum(last, 1)
            frame = jnp.minimum((u[1] * span).astype(jnp.int32), span - 1)
        else:
            frame = jnp.zeros((), jnp.int32)
        qpos, qvel = motion_state(self.motion_qpos, self.motion_length, self.fps, motion, frame)
        randomization = R.sample(None, self.system, cfg.randomization, self.params,
                                 uniforms=u[2:])

        # The robot starts exactly on the reference: one kinematics pass serves both.
        bodies = body_state(self.system, qpos, qvel)
        data = self._with_bodies(self.system.data.replace(
            qpos=qpos, qvel=qvel, ctrl=self.default_pose + randomization["joint_offset"]),
            bodies, randomization)
        zeros = jnp.zeros((29,), jnp.float32)
        proprio = O.proprio(data.qpos, data.qvel, zeros, self.default_pose)
        info = {"rng": k_next, "motion": motion, "frame": frame,
                "step": jnp.zeros((), jnp.int32), "randomization": randomization}
        return self._finish(data, info, bodies, bodies, qpos, qvel, action=zeros,
                            last_action=zeros, proprio=proprio, proprio_prev=proprio,
                            ok=jnp.ones((), bool))

    def step(self, state: State, action: jax.Array) -> State:
        cfg, sys_, info = self.config, self.system, state.info
        action = jnp.clip(action, self._low, self._high)
        rand = info["randomization"]
        k_push, k_next = jax.random.split(info["rng"])
        step = info["step"] + 1
        frame = self._advance(info["motion"], info["frame"], 1)
        ref_qpos, ref_qvel, ref_ok = self._reference_frame(info["motion"], frame,
                                                           state.data.qpos)
        base = ref_qpos[7:] if cfg.action_offset == "reference" else self.default_pose
        target = jnp.clip(base + rand["joint_offset"] + self.action_scale * action,
                          self._range[:, 0], self._range[:, 1])
        data, kick = self._simulate(state.data.replace(ctrl=target), rand, step, k_push)

        # Blow-up guard: a non-finite or absurd state is replaced by the reference
        # frame on the clean template data, so no NaN reaches obs, info or the batch.
        ok = (jnp.all(jnp.isfinite(data.qpos)) & jnp.all(jnp.isfinite(data.qvel))
              & jnp.all(jnp.abs(data.qvel) < MAX_QVEL) & ref_ok)
        safe = sys_.data.replace(qpos=ref_qpos, qvel=ref_qvel, ctrl=self.default_pose)
        data = _tree_where(ok, data, safe)
        action = jnp.where(ok, action, 0.0)

        # Robot and reference kinematics in one batched pass.
        bodies = jax.vmap(lambda q, v: body_state(sys_, q, v))(
            jnp.stack([data.qpos, ref_qpos]), jnp.stack([data.qvel, ref_qvel]))
        robot = jax.tree_util.tree_map(lambda x: x[0], bodies)
        ref = jax.tree_util.tree_map(lambda x: x[1], bodies)
        data = self._with_bodies(data, robot, rand)

        proprio = O.proprio(data.qpos, data.qvel, action, self.default_pose)
        new_info = {"rng": k_next, "motion": info["motion"], "frame": frame, "step": step,
                    "randomization": rand}
        return self._finish(data, new_info, robot, ref, ref_qpos, ref_qvel, action=action,
                            last_action=info["last_action"], proprio=proprio,
                            proprio_prev=info["proprio_prev"], ok=ok, kick=kick)

    def _reference_frame(self, motion, frame, robot_qpos):
        """(ref_qpos [36], ref_qvel [35], ok []): the motion's state at `frame`. A
        non-finite reference frame (a MotionSet that bypassed the file checks) ends the
        step like a blow-up (ok False); the robot's last pose stands in for it, so no NaN
        reaches the targets, the reward or the obs."""
        ref_qpos, ref_qvel = motion_state(self.motion_qpos, self.motion_length, self.fps,
                                          motion, frame)
        ok = jnp.all(jnp.isfinite(ref_qpos)) & jnp.all(jnp.isfinite(ref_qvel))
        return jnp.where(ok, ref_qpos, robot_qpos), jnp.where(ok, ref_qvel, 0.0), ok

    def _simulate(self, data: mjx.Data, rand: dict, step,
                  key: jax.Array) -> tuple[mjx.Data, jax.Array]:
        """One control step of physics in this episode's randomised model, after the push
        that falls due at this step, if any; and that push [2] (m/s) in the root's heading
        frame (forward, left), zero when none lands."""
        if not self.config.push.enabled:
            return self._physics(data, rand), jnp.zeros((2,), jnp.float32)
        kick = R.push_velocity(jax.random.uniform(key, (2,)), self.params["push_vmax"])
        kick = jnp.where(step % self.push_interval == 0, kick, 0.0)
        data = data.replace(qvel=data.qvel.at[:2].add(kick))
        heading = heading_mat(quat_to_mat(data.qpos[3:7]))[:2, :2]
        return self._physics(data, rand), heading.T @ kick

    def _disturbed(self, step: jax.Array, rand: dict) -> jax.Array:
        """1.0 on a step that a disturbance acts on, else 0.0: the episode carries a
        payload, or a push (v_max > 0) landed within the last push.disturbed_window
        seconds. Privileged: no observation holds it; a filter may read it (the
        residual's calm price and calm pull, filters/residual.py and filters/base.py)."""
        loaded = jnp.sum(rand["payload_mass"]) > 0
        if not self.config.push.enabled:
            return loaded.astype(jnp.float32)
        pushed = ((step >= self.push_interval)
                  & (step % self.push_interval < self._disturbed_steps)
                  & (self.params["push_vmax"] > 0))
        return (loaded | pushed).astype(jnp.float32)

    def _physics(self, data: mjx.Data, rand: dict) -> mjx.Data:
        """`substeps` MJX steps of the episode's model (fields `rand["model"]`); another
        simulator can stand in here (`workflows.transfer.NativeG1Env`)."""
        model = R.apply_fields(self.system.model, rand["model"])
        data, _ = jax.lax.scan(lambda d, _: (mjx.step(model, d), None), data, None,
                               length=self.config.substeps)
        return data

    # --- shared by reset and step ------------------------------------------------------
    def _advance(self, motion, frame, k):
        """The frame k steps after `frame`: clipped to the clip's last frame, or, with
        `config.loop`, wrapped to its start (the clips start and end in one pose, so
        frame `last` is frame 0 again)."""
        last = self.motion_length[motion] - 1
        ahead = frame + k
        if self.config.loop:
            return jnp.where(ahead >= last, ahead - last, ahead)
        return jnp.clip(ahead, 0, last)

    def _with_bodies(self, data, bodies: BodyState, randomization):
        """data with its body poses (xpos, xquat, xmat, xipos) set to `bodies`."""
        ids = self._body_ids
        ipos = randomization["model"]["body_ipos"][ids]
        xipos = bodies.pos + jnp.einsum("bij,bj->bi", bodies.mat, ipos)
        return data.replace(xpos=data.xpos.at[ids].set(bodies.pos),
                            xquat=data.xquat.at[ids].set(bodies.quat),
                            xmat=data.xmat.at[ids].set(bodies.mat),
                            xipos=data.xipos.at[ids].set(xipos))

    def _observations(self, robot: BodyState, motion, frame, action, proprio,
                      proprio_prev) -> dict:
        """The four observation groups (Tables 3-4) of the state at `frame`, made finite."""
        cfg = self.config
        # Command: reference joints at t+1..t+K and the reference root at t+1.
        k = jnp.arange(1, cfg.obs.command_frames + 1, dtype=jnp.int32)
        future = self.motion_qpos[motion, self._advance(motion, frame, k)]  # [K, 36]
        root_mat = robot.mat[0]
        ref_root_mat = quat_to_mat(future[0, 3:7])
        command = O.command(future[:, 7:], future[0, :3], ref_root_mat, root_mat,
                            self.default_pose)
        ref_root_local = (future[0, :3] - robot.pos[0]) @ root_mat
        bodies = O.body_features(robot, cfg.obs.body_frame)
        history = jnp.concatenate([proprio, proprio_prev])
        obs = {"actor": jnp.concatenate([proprio, command]),
               "critic": jnp.concatenate([bodies, history, command, ref_root_local]),
               "safety_actor": proprio,
               "safety_history": history,
               "safety_critic": jnp.concatenate([bodies, action, history])}
        return {k_: O.finite(v) for k_, v in obs.items()}

    def _tracking_signals(self, robot: BodyState, ref: BodyState, ref_qpos, ref_qvel,
                          rand) -> dict:
        """Robot and reference bodies, CoMs and foot contact: what rewards and filters read."""
        ids = self._body_ids
        return {
            "body_pos": robot.pos, "body_quat": robot.quat,
            "body_linvel": robot.linvel, "body_angvel": robot.angvel,
            "ref_body_pos": ref.pos, "ref_body_quat": ref.quat,
            "ref_body_linvel": ref.linvel, "ref_body_angvel": ref.angvel,
            "ref_qpos": ref_qpos, "ref_qvel": ref_qvel,
            "com": center_of_mass(robot, rand["model"]["body_mass"],
                                  rand["model"]["body_ipos"], ids),
            "ref_com": center_of_mass(ref, self._nominal_mass, self._nominal_ipos, ids),
            "foot_contact": (robot.feet.min(-1) < FOOT_CONTACT_HEIGHT).astype(jnp.float32),
        }

    def _finish(self, data, info, robot: BodyState, ref: BodyState, ref_qpos, ref_qvel,
                action, last_action, proprio, proprio_prev, ok, kick=None) -> State:
        """Errors, falls, reward, obs, metrics and info of the state at `info["frame"]`
        (at reset the history holds the first frame twice). `action` is the one just
        applied, `last_action` the one before it, `kick` the push of this step in the
        heading frame (`_simulate`; none at reset)."""
        kick = jnp.zeros((2,), jnp.float32) if kick is None else kick
        cfg, sys_ = self.config, self.system
        motion, frame = info["motion"], info["frame"]
        last = self.motion_length[motion] - 1

        errors = rewards.tracking_errors(robot, ref, data.qpos[7:], ref_qpos[7:])
        tests = rewards.fall_tests(robot, ref, cfg.termination, sys_.tilt_body)
        nan = ~ok
        fall = rewards.is_fall(tests) & ok
        # The end of the clip is a time limit, not a failure (unless it also fell);
        # a looping clip has no end (the trainer's time limit ends its episodes).
        time_out = (frame >= last) & ~fall & ~nan & (not cfg.loop)
        done = fall | nan | time_out

        obs = self._observations(robot, motion, frame, action, proprio, proprio_prev)
        rand = info["randomization"]
        tracking = self._tracking_signals(robot, ref, ref_qpos, ref_qvel, rand)
        f32 = lambda x: jnp.asarray(x, jnp.float32)
        safety = rewards.safety_terms(data.qpos, data.qvel, ref_qpos, ref_qvel, cfg.reward)
        reward, terms = rewards.tracking_reward({
            "robot": robot, "ref": ref, "q": data.qpos[7:], "q_ref": ref_qpos[7:],
            "joint_range": self._range, "com": tracking["com"], "ref_com": tracking["ref_com"],
            "foot_contact": tracking["foot_contact"],
            "ref_foot_contact": f32(ref.feet.min(-1) < cfg.reward.ref_contact_height),
            "sole_xy": robot.soles[..., :2], "foot_linvel": robot.linvel[self._feet],
            "action": action, "last_action": last_action, "torque": data.actuator_force,
            "fall": fall, "safety": safety}, cfg.reward, self.params["safety_weight"])
        reward = jnp.where(ok, reward, 0.0)
        metrics = {"e_pos_l_mm": 1e3 * errors["e_pos_l"], "e_pos_g_mm": 1e3 * errors["e_pos_g"],
                   "e_joint_rad": errors["e_joint"], "fall": f32(fall), "nan": f32(nan),
                   "time_out": f32(time_out), "payload_mass": rand["payload_mass"].sum(),
                   "push_forward": kick[0], "push_left": kick[1]}
        metrics.update({f"fall_{k_}": f32(v & ok) for k_, v in tests.items()})
        metrics.update({f"rew_{k_}": f32(v) for k_, v in terms.items()})
        metrics = {k_: jnp.where(ok, v, 0.0) if k_ not in ("nan", "fall") else v
                   for k_, v in metrics.items()}
        info = {**info, "last_action": action, "proprio_prev": proprio,
                "unsafe": fall | nan, "time_out": f32(time_out), "safety_terms": safety,
                "tracking": tracking, "disturbed": self._disturbed(info["step"], rand)}
        return State(data=data, obs=obs, reward=f32(reward), done=f32(done),
                     metrics=metrics, info=info)
