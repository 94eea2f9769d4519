"""Configuration of the G1 tracking env: frozen dataclasses with the defaults in one place.

Numbers a trainer may want to trace (sweep with `jax.vmap`, or update from a
curriculum) are not read from here at run time but from the env's `params`
dict; `default_params(config)` gives their initial values:

  params["push_vmax"]         m/s, upper end of the push speed U(0, v_max) (curriculum)
  params["payload_max_mass"]  kg, upper end of the added mass U(0, m_max) per payload link
  params["payload_prob"]      the share of episodes that carry the payloads
  params["safety_weight"]     w of the reward's safety cost (RewardConfig; 0 = none)
  params["motion_id"]         >= 0: every episode plays this motion (single-motion
                              training); < 0: motions are drawn uniformly (default)
  params["start_hazard"]      [motions, StartConfig.bins] per-step fall rates by clip
                              phase, for failure-weighted start frames (optional:
                              absent or all 0 = uniform starts; `start.init_hazard`,
                              updated by `start.update_hazard`)

Where a value comes from:
  - paper (ResSafe, Table "Domain-randomization settings"): push interval 4 s,
    v_max 0 -> 0.5 m/s in steps of 0.01 (episode length > 300 up, < 250 down),
    payload U(0, 3) kg on L/R wrist, elbow, shoulder; residual reward sigmas
    sigma_lin = 0.3 m/s, sigma_ang = 1.2 rad/s.
  - HuB-style dynamics randomisation: the paper uses HuB's without listing its
    ranges; the ranges below are the usual ones of G1 sim-to-real tracking work
    (friction 0.4-1.2, +-10 % masses and gains, 2 cm CoM, 0.01 rad joint offsets).
  - action scale 0.25 * effort / kp: BeyondMimic's rule for these (10 Hz) gains.
"""

from __future__ import annotations

import dataclasses

from ressafe_jax.config import ConfigError, check
from ressafe_jax.robot import constants as C


def _check_range(rng: tuple[float, float], name: str, low: float | None = None) -> None:
    check(len(rng) == 2, name, f"needs (lo, hi), got {rng}")
    check(rng[0] <= rng[1], name, f"needs lo <= hi, got {rng}")
    if low is not None:
        check(rng[0] >= low, name, f"needs lo >= {low}, got {rng}")


@dataclasses.dataclass(frozen=True)
class RandomizationConfig:
    """Per-episode model randomisation (resampled at every reset).

    dynamics: HuB-style terms, each off when its range is the identity
      (scale (1, 1), offset 0):
      friction_range        sliding friction of the 8 sole-floor pairs, U(lo, hi) (absolute)
      mass_scale_range      every link's mass and inertia x U(lo, hi), per link
      com_offset            m, CoM (body_ipos) shift U(-a, a) per axis of `com_bodies`
      kp_scale_range        actuator stiffness kp x U(lo, hi), per joint
      kv_scale_range        actuator damping kv x U(lo, hi), per joint (g1_mjcf/README.md:
                            keep hi below ~1.6 with the Euler integrator)
      strength_scale_range  actuator force limit x U(lo, hi), per joint (motor strength)
      joint_offset          rad, PD set-point offset U(-a, a) per joint (calibration error)
    payload: added point masses U(0, params["payload_max_mass"]) kg, one per
      `payload_bodies` link, at the link's payload site (g1_mjcf: its CoM); body
      mass, CoM and inertia are updated consistently. Off = the paper's Baseline,
      on = Baseline*. payload_prob: the chance that an episode carries them at
      all (else every link gets 0 kg); the initial params["payload_prob"], which a
      grid may trace where this share is below 1 (a share of 1 draws no share at
      all: the program of earlier versions); 1 (default) is the paper's setting, where
      arms with no load are rare (the six links' summed load is 9 +- 2.1 kg).
    """

    dynamics: bool = True
    friction_range: tuple[float, float] = (0.4, 1.2)
    mass_scale_range: tuple[float, float] = (0.9, 1.1)
    com_offset: float = 0.02
    com_bodies: tuple[str, ...] = (C.ROOT_BODY, C.TORSO_BODY)
    kp_scale_range: tuple[float, float] = (0.9, 1.1)
    kv_scale_range: tuple[float, float] = (0.9, 1.1)
    strength_scale_range: tuple[float, float] = (0.9, 1.1)
    joint_offset: float = 0.01
    payload: bool = True
    payload_max_mass: float = 3.0  # kg (paper); initial params["payload_max_mass"]
    payload_prob: float = 1.0  # initial params["payload_prob"]
    payload_bodies: tuple[str, ...] = C.PAYLOAD_BODIES

    def __post_init__(self):
        _check_range(self.friction_range, "randomization.friction_range", 0.0)
        _check_range(self.mass_scale_range, "randomization.mass_scale_range", 1e-3)
        _check_range(self.kp_scale_range, "randomization.kp_scale_range", 1e-3)
        _check_range(self.kv_scale_range, "randomization.kv_scale_range", 0.0)
        _check_range(self.strength_scale_range, "randomization.strength_scale_range", 1e-3)
        check(self.com_offset >= 0, "randomization.com_offset",
              f"must be >= 0, got {self.com_offset}")
        check(self.joint_offset >= 0, "randomization.joint_offset",
              f"must be >= 0, got {self.joint_offset}")
        check(self.payload_max_mass >= 0, "randomization.payload_max_mass",
              f"must be >= 0, got {self.payload_max_mass}")
        check(0 <= self.payload_prob <= 1, "randomization.payload_prob",
              f"must be in [0, 1], got {self.payload_prob}")
        for name in self.com_bodies:
            check(name in C.BODIES, "randomization.com_bodies", f"unknown body {name!r}")
        for name in self.payload_bodies:
            check(name in C.BODIES, "randomization.payload_bodies", f"unknown body {name!r}")


@dataclasses.dataclass(frozen=True)
class PushConfig:
    """Random pushes: every `interval` seconds of an episode the base's horizontal
    velocity gets a kick of speed U(0, params["push_vmax"]) in a random direction
    (added to qvel[0:2]). v_max follows the paper's curriculum
    (`update_push_curriculum`): + vmax_step when the mean episode length is above
    `length_up` steps, - vmax_step below `length_down`, within [0, vmax_limit].

    curriculum: the measure a trainer's curriculum hook (`randomize.push_curriculum`)
      follows: "episode_length" (the paper's rule above, for the safety filters,
      whose episodes are long), "fall_rate" (+ step when fewer than
      `fall_rate_up` of the finished episodes fell, - step above `fall_rate_down`;
      for tracking policies, whose episodes end with their motion clip, so that
      episode length says little), or "off" (v_max stays at its value).
    disturbed_window: the seconds after a push (v_max > 0) during which the env
      reports its steps as disturbed (info["disturbed"]; `G1TrackingEnv._disturbed`).
    """

    enabled: bool = True
    interval: float = 4.0  # s
    vmax_init: float = 0.0  # m/s, initial params["push_vmax"]
    vmax_limit: float = 0.5  # m/s
    vmax_step: float = 0.01  # m/s
    length_up: float = 300.0  # steps (6 s at 50 Hz)
    length_down: float = 250.0  # steps
    curriculum: str = "episode_length"
    fall_rate_up: float = 0.05
    fall_rate_down: float = 0.15
    disturbed_window: float = 1.0  # s after a push that info["disturbed"] reports

    def __post_init__(self):
        check(self.disturbed_window >= 0, "push.disturbed_window",
              f"must be >= 0, got {self.disturbed_window}")
        check(self.curriculum in ("episode_length", "fall_rate", "off"), "push.curriculum",
              f"must be 'episode_length', 'fall_rate' or 'off', got {self.curriculum!r}")
        check(0 <= self.fall_rate_up <= self.fall_rate_down <= 1, "push.fall_rate_up",
              f"needs 0 <= fall_rate_up <= fall_rate_down <= 1, got "
              f"{self.fall_rate_up}, {self.fall_rate_down}")
        check(self.interval > 0, "push.interval", f"must be positive, got {self.interval}")
        check(0 <= self.vmax_init <= self.vmax_limit, "push.vmax_init",
              f"must lie in [0, vmax_limit={self.vmax_limit}], got {self.vmax_init}")
        check(self.vmax_step >= 0, "push.vmax_step", f"must be >= 0, got {self.vmax_step}")
        check(self.length_down <= self.length_up, "push.length_down",
              f"must be <= length_up={self.length_up}, got {self.length_down}")


@dataclasses.dataclass(frozen=True)
class StartConfig:
    """Where episodes start in their motion (with `random_start`; `envs/g1/start.py`).

    sampling: "uniform" (every frame alike) or "failures": the clip is cut into
      `bins` equal phases and a start phase b is drawn with probability
          p_b = (1 - uniform_mix) * s_b / sum(s) + uniform_mix / bins,
          s_b = sum_{k=0..lookahead} decay^k * h_{b+k},
      where h_b = params["start_hazard"][motion, b] is the training's falls per
      step in phase b (an EMA over PPO updates, rate `ema`). So episodes start
      more often in, and just before, the phases the policy falls in, as
      BeyondMimic's adaptive sampling does (ours weights fall rates rather than
      fall counts, so that a phase is not favoured only for being visited often).
      With no falls seen yet (h = 0) the starts are uniform.
    motions: which motion an episode plays, when the env is not pinned to one
      (params["motion_id"] < 0): "uniform", or "failures": motion m is drawn with
      probability
          q_m = (1 - motion_mix) * c_m / sum(c) + motion_mix / M,
          c_m = length_m * mean_b h[m, b],
      c_m being clip m's hazard summed over its frames (falls per step times
      steps); so the general policy trains more on the clips it falls on (the
      motion-level half of BeyondMimic's adaptive sampling). It reads the same
      hazard table, which the trainer keeps when either field is "failures".
    """

    sampling: str = "uniform"
    bins: int = 20
    uniform_mix: float = 0.2
    lookahead: int = 2
    decay: float = 0.5
    ema: float = 0.05
    motions: str = "uniform"
    motion_mix: float = 0.5

    def __post_init__(self):
        check(self.sampling in ("uniform", "failures"), "start.sampling",
              f"must be 'uniform' or 'failures', got {self.sampling!r}")
        check(self.bins >= 1, "start.bins", f"must be >= 1, got {self.bins}")
        check(0.0 <= self.uniform_mix <= 1.0, "start.uniform_mix",
              f"must be in [0, 1], got {self.uniform_mix}")
        check(self.lookahead >= 0, "start.lookahead", f"must be >= 0, got {self.lookahead}")
        check(0.0 <= self.decay <= 1.0, "start.decay", f"must be in [0, 1], got {self.decay}")
        check(0.0 < self.ema <= 1.0, "start.ema", f"must be in (0, 1], got {self.ema}")
        check(self.motions in ("uniform", "failures"), "start.motions",
              f"must be 'uniform' or 'failures', got {self.motions!r}")
        check(0.0 <= self.motion_mix <= 1.0, "start.motion_mix",
              f"must be in [0, 1], got {self.motion_mix}")

    @property
    def uses_hazard(self) -> bool:
        """Whether resets read params["start_hazard"] (so a trainer must keep it)."""
        return self.sampling == "failures" or self.motions == "failures"


@dataclasses.dataclass(frozen=True)
class TerminationConfig:
    """What counts as a fall (info["unsafe"]); each test can be switched off.

    height:  pelvis z < min_height (0.3 m; standing 0.79 m) or more than
             max_height_drop (0.25 m) below the reference pelvis.
    tilt:    angle between the robot's and the reference's `tilt_body` up axes
             > max_tilt (1.0 rad). Relative to the reference, so that motions
             that lean far (balance poses) are not cut short.
    anchor:  pelvis position error to the reference (world frame) > max_anchor_error (0.5 m).
    contact: any fall-detector geom (constants.FALL_GEOMS: pelvis, torso, head,
             hands, knees) reaching the floor, i.e. its lowest point below
             contact_margin (0 m).
    """

    height: bool = True
    min_height: float = 0.3  # m
    max_height_drop: float = 0.25  # m
    tilt: bool = True
    tilt_body: str = C.TORSO_BODY
    max_tilt: float = 1.0  # rad
    anchor: bool = True
    max_anchor_error: float = 0.5  # m
    contact: bool = True
    contact_margin: float = 0.0  # m

    def __post_init__(self):
        for name in ("max_height_drop", "max_tilt", "max_anchor_error"):
            check(getattr(self, name) > 0, f"termination.{name}",
                  f"must be positive, got {getattr(self, name)}")
        check(self.tilt_body in C.BODIES, "termination.tilt_body",
              f"unknown body {self.tilt_body!r}")


@dataclasses.dataclass(frozen=True)
class ObservationConfig:
    """Observation options (layout and dims: `envs/g1/observations.py`).

    command_frames: K, reference frames t+1..t+K whose joint positions the actor sees.
    body_frame:     frame of the critic's rigid-body features: "heading" (the
                    root's yaw-only frame, so the root's own rotation and
                    velocity carry its tilt) or "root" (the full root frame).
    """

    command_frames: int = 2
    body_frame: str = "heading"

    def __post_init__(self):
        check(self.command_frames >= 1, "obs.command_frames",
              f"must be >= 1, got {self.command_frames}")
        check(self.body_frame in ("heading", "root"), "obs.body_frame",
              f"must be 'heading' or 'root', got {self.body_frame!r}")


@dataclasses.dataclass(frozen=True)
class RewardConfig:
    """The tracking reward (`rewards.tracking_reward`): named terms, each logged as
    metrics["rew_<term>"]; r = sum of the terms. A term is off when its weight is 0.

    Tracking, exp kernels w * exp(-e^2 / sigma^2) (BeyondMimic/HuB style):
      body_pos      e^2 = mean over bodies of |local_b - local_b^ref|^2, root-relative
                    positions in each one's root frame (the E_pos-l positions), m
      body_rot      e^2 = mean over bodies of the angle(R_b^T R_b^ref)^2, each body's
                    orientation relative to its root (robot vs reference), rad
      body_lin_vel  e^2 = mean over bodies of |v_b - v_b^ref|^2 (world), m/s
      body_ang_vel  e^2 = mean over bodies of |w_b - w_b^ref|^2 (world), rad/s
      anchor_pos    e^2 = |p_root - p_root^ref|^2 (world), m
      anchor_rot    e^2 = angle(R_root^T R_root^ref)^2, rad
      joint_pos     e^2 = mean over joints of (q - q_ref)^2, rad
    HuB balance shaping:
      com           w * exp(-|c_xy - c_xy^ref|^2 / sigma^2): the robot's CoM (its
                    randomised masses) near the reference's
      support       w * d: d (m) = how far the CoM's ground projection lies outside
                    the support polygon (convex hull of the sole spheres in contact);
                    a penalty (w < 0)
      foot_contact  w * fraction of feet whose contact (sole within 5 mm of the
                    floor) matches the reference's (reference sole within
                    ref_contact_height)
      stance_slip   w * sum over the reference's stance feet of |v_foot,xy|^2; a
                    penalty: the stance foot stays put
    Regularisers (penalties, w < 0):
      action_rate   w * |a_t - a_{t-1}|^2 (env action units)
      joint_limit   w * sum_j of the excursion (rad) beyond the soft limits, the
                    middle soft_limit fraction of each joint range
      torque        w * |tau|^2, actuator forces (N m)
    Other:
      alive         w per step (0 by default: the positive tracking terms already
                    make surviving worth it)
    Safety cost (the paper's "Baseline* + Safety(w)"): with w = params["safety_weight"]
    (traced, default 0), the reward also gets

      - w * safety_scale * (termination * fall + lin_vel * (1 - s_lin) + ang_vel * (1 - s_ang))

    with the residual's safety terms (Table "Reward components"): the termination
    penalty (60) and the base linear/angular velocity stabilisation kernels
    s_lin = exp(-|v_xy|^2 / 0.3^2), s_ang = exp(-|w|^2 / 1.2^2) with their weights
    2.5 and 4, written as costs (0 for a still, standing robot). safety_scale = 1/100,
    so Safety(100) adds the residual's own safety terms at full weight.
    """

    alive: float = 0.0
    body_pos: float = 1.0
    body_pos_sigma: float = 0.1  # m
    body_rot: float = 0.5
    body_rot_sigma: float = 0.4  # rad
    body_lin_vel: float = 0.5
    body_lin_vel_sigma: float = 1.0  # m/s
    body_ang_vel: float = 0.5
    body_ang_vel_sigma: float = 3.14  # rad/s
    anchor_pos: float = 0.5
    anchor_pos_sigma: float = 0.3  # m
    anchor_rot: float = 0.5
    anchor_rot_sigma: float = 0.4  # rad
    joint_pos: float = 1.0
    joint_pos_sigma: float = 0.3  # rad
    com: float = 0.5
    com_sigma: float = 0.05  # m
    support: float = -10.0  # per m outside the support polygon
    foot_contact: float = 0.5
    ref_contact_height: float = 0.02  # m
    stance_slip: float = -1.0
    action_rate: float = -0.05
    joint_limit: float = -10.0
    soft_limit: float = 0.98  # the generated motions stay inside 98 % of every range
    torque: float = -1e-5
    # safety cost (scaled by params["safety_weight"] * safety_scale)
    safety_scale: float = 0.01
    safety_termination: float = 60.0  # paper: termination -60
    safety_lin_vel: float = 2.5  # paper: base linear velocity stabilisation 2.5
    safety_ang_vel: float = 4.0  # paper: base angular velocity stabilisation 4
    lin_vel_sigma: float = 0.3  # m/s (paper)
    ang_vel_sigma: float = 1.2  # rad/s (paper)

    def __post_init__(self):
        for name in ("body_pos_sigma", "body_rot_sigma", "body_lin_vel_sigma",
                     "body_ang_vel_sigma", "anchor_pos_sigma", "anchor_rot_sigma",
                     "joint_pos_sigma", "com_sigma", "lin_vel_sigma", "ang_vel_sigma",
                     "ref_contact_height"):
            check(getattr(self, name) > 0, f"reward.{name}",
                  f"must be positive, got {getattr(self, name)}")
        check(0.0 < self.soft_limit <= 1.0, "reward.soft_limit",
              f"must be in (0, 1], got {self.soft_limit}")
        for name in ("support", "stance_slip", "action_rate", "joint_limit", "torque"):
            check(getattr(self, name) <= 0, f"reward.{name}",
                  f"is a penalty weight and must be <= 0, got {getattr(self, name)}")
        check(self.safety_scale >= 0, "reward.safety_scale",
              f"must be >= 0, got {self.safety_scale}")


@dataclasses.dataclass(frozen=True)
class G1EnvConfig:
    """The G1 motion-tracking env.

    substeps:      physics steps of the model's dt (0.005 s) per policy step; 4 -> 50 Hz.
    action_scale:  target = default_pose + scale_j * action, with
                   scale_j = action_scale * effort_j / kp_j when
                   action_scale_mode = "effort" (BeyondMimic's rule; 0.08-0.55 rad
                   per unit here), or scale_j = action_scale rad when "constant".
    action bounds: per joint, so that the reachable targets are exactly the joint
                   (= ctrl) range: low_j = (range_lo - default_j) / scale_j, high_j alike.
    action_offset: what the scaled action is added to: "default" (the nominal pose,
                   as above; HuB/BeyondMimic) or "reference" (the reference motion's
                   joint angles at the tracked frame: target = q_ref + scale * a,
                   clipped to the joint range; the action box is then
                   +-(range width) / scale). "reference" makes a = 0 a PD tracker of
                   the motion, so a policy learns the corrections only: far fewer
                   samples for the same tracking (what the reference policies use).
    random_start:  start each episode at a random frame of the motion (else frame 0),
                   drawn as `start` says (uniform by default).
    loop:          play the clip over and over: after its last frame the tracked frame
                   wraps to the start (every shipped clip starts and ends in the same
                   standing pose, at rest), and the clip end is no time limit, so the
                   trainer's time limit sets the episode length. The safety filters
                   train this way: their episodes must be long for the paper's push
                   curriculum (v_max rises at a mean length > 300 steps), while
                   clips are 351 frames and random starts halve that. Evaluation
                   plays each clip once, from frame 0.
    scene_xml:     the MJCF to load ("" = constants.SCENE_XML).
    """

    substeps: int = 4
    action_scale: float = 0.25
    action_scale_mode: str = "effort"
    action_offset: str = "default"
    random_start: bool = True
    loop: bool = False
    start: StartConfig = StartConfig()
    scene_xml: str = ""
    randomization: RandomizationConfig = RandomizationConfig()
    push: PushConfig = PushConfig()
    termination: TerminationConfig = TerminationConfig()
    obs: ObservationConfig = ObservationConfig()
    reward: RewardConfig = RewardConfig()

    def __post_init__(self):
        check(self.substeps >= 1, "substeps", f"must be >= 1, got {self.substeps}")
        check(self.action_scale > 0, "action_scale", f"must be positive, got {self.action_scale}")
        check(self.action_offset in ("default", "reference"), "action_offset",
              f"must be 'default' or 'reference', got {self.action_offset!r}")
        check(self.action_scale_mode in ("effort", "constant"), "action_scale_mode",
              f"must be 'effort' or 'constant', got {self.action_scale_mode!r}")


PARAM_NAMES = ("push_vmax", "payload_max_mass", "payload_prob", "safety_weight", "motion_id",
               "start_hazard")


def default_params(config: G1EnvConfig) -> dict[str, float]:
    """Initial values of the env's traced parameters (see module docstring)."""
    return {"push_vmax": float(config.push.vmax_init),
            "payload_max_mass": float(config.randomization.payload_max_mass),
            "payload_prob": float(config.randomization.payload_prob),
            "safety_weight": 0.0, "motion_id": -1.0}


def split_env_overrides(items: list[str] | tuple[str, ...]) -> tuple[list[str], dict[str, float]]:
    """Positional `env.` overrides ("name=value"): those that name a traced param
    (PARAM_NAMES) set its default for every member, as `--grid env.<name>` does for one
    member; the rest override the static config (dotted names, e.g.
    randomization.payload_max_mass, which is also the traced param's default)."""
    static, traced = [], {}
    for item in items:
        name, sep, value = (x.strip() for x in item.partition("="))
        if sep and name in PARAM_NAMES:
            try:
                traced[name] = float(value)
            except ValueError:
                raise ConfigError(f"env.{name}: expected a number, got {value!r}") from None
        else:
            static.append(item)
    return static, traced


def set_traced_defaults(env_hparams: dict, traced: dict, settable: tuple) -> None:
    """Positional env.<traced param> overrides as every member's default."""
    for name, value in traced.items():
        if name not in settable:
            raise ConfigError(f"env.{name}: a traced param this task sets itself (settable: "
                              f"{', '.join(f'env.{n}' for n in settable)})")
        env_hparams[name] = value
    check_env_hparams(env_hparams)


def check_env_hparams(env: dict, config: G1EnvConfig | None = None) -> None:
    """The G1 env's traced params a member may set: masses and weights >= 0, shares in
    [0, 1]; with the static `config`, payload params that it would ignore are refused too
    (`check_share_drawn`)."""
    for name in ("payload_max_mass", "safety_weight", "push_vmax"):
        if name in env and float(env[name]) < 0:
            raise ConfigError(f"env.{name}: must be >= 0, got {float(env[name])}")
    if "payload_prob" in env and not 0.0 <= float(env["payload_prob"]) <= 1.0:
        raise ConfigError(f"env.payload_prob: must be in [0, 1], got {float(env['payload_prob'])}")
    if config is not None:
        check_share_drawn(env, config)


def check_share_drawn(env: dict, config: G1EnvConfig) -> None:
    """Payload params that the static config would ignore are refused, naming the fix:
    episodes draw the loaded share only where the static randomization.payload_prob is
    below 1 (`randomize.sample_payload`), and no payload at all with randomization.payload
    off, where a member's payload params must stay the config's own."""
    if not config.randomization.payload:
        own = default_params(config)
        for name in ("payload_max_mass", "payload_prob"):
            if name in env and float(env[name]) != own[name]:
                raise ConfigError(f"env.{name}: {float(env[name]):g} would be ignored: "
                                  f"env.randomization.payload is off (no episode is loaded)")
        return
    share = float(env.get("payload_prob", 1.0))
    if config.randomization.payload_prob >= 1.0 and share < 1.0:
        raise ConfigError(
            f"env.payload_prob: {share:g} would be ignored: episodes draw the loaded share "
            f"only where env.randomization.payload_prob is below 1 (it is "
            f"{config.randomization.payload_prob:g} here); pass "
            f"env.randomization.payload_prob={share:g} for every member, or a value below 1 "
            f"beside the --grid / --point")
