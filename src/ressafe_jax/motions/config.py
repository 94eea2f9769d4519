"""Configuration of the balance-motion generator (issue 3 section 2, after AMS).

AMS = Pan et al. 2025 (cite key pan2025agility in the paper), whose balance-motion
synthesis this generator follows as the issue describes it: sample a support foot,
a floating-foot target, a pelvis height and upper-body offsets, then solve
whole-body IK with the support foot fixed and the centre of mass (CoM) over the
support foot.

All numbers below are defaults; where one comes from the issue text it says
"(issue)", from the G1 model "(model)", otherwise it is this module's own
choice with the reason next to it. Every config is a frozen dataclass: derive
variants with `dataclasses.replace` or `GeneratorConfig.override("a.b=1")`,
never mutate a shared default.

Which numbers are static (change shapes, recompile) and which are traced:
`TimingConfig` and `SolverConfig.iterations` are static; `CostWeights`,
`RejectConfig`, `SamplingConfig` and the solver's learning rates enter the
jitted function as arrays, so changing them reuses the compiled function.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from ressafe_jax.config import override

Range = tuple[float, float]


@dataclass(frozen=True)
class SamplingConfig:
    """Per-motion task sampling. Lengths in m, world frame with the support foot
    at its `home` location; y is measured away from the support side."""

    float_x: Range = (-0.4, 0.6)  # floating-foot target x offset from the support foot (issue)
    float_y: Range = (0.1, 0.4)  # |y| offset, towards the floating foot's own side (issue)
    float_z: Range = (0.1, 1.0)  # target height above the ground (issue)
    pelvis_height: Range = (0.30, 0.80)  # pelvis-origin height target (issue)
    # The sampled pelvis height is clamped to [pelvis_height[0], h_max - pelvis_height_margin],
    # h_max = pelvis height with the support leg straight (model, about 0.79 m): above it the
    # target is unreachable by construction.
    pelvis_height_margin: float = 0.02
    # Reach clamp of the target (clamp rather than reject what the leg cannot reach): targets
    # farther than max_reach from the floating hip are pulled onto that sphere. Hip estimate:
    # pelvis over the support foot at the sampled height, hip_offset to the floating side
    # (model: hip pitch joint at y 0.064 + roll 0.052), hip_drop below the pelvis origin
    # (model: 0.103 + 0.030). Leg length hip -> sole centre is 0.69 m (model); 0.62 leaves room
    # for the knee and the foot's level orientation.
    hip_offset: float = 0.116
    hip_drop: float = 0.133
    max_reach: float = 0.62
    # Upper-body (waist + arms) offsets from `home`: uniform in +-fraction * half the joint
    # range (issue: "random within a fraction of the joint ranges"); 0.25 keeps the arms in
    # front of / beside the body most of the time, the collision terms handle the rest.
    upper_body_fraction: float = 0.25
    p_left_support: float = 0.5  # probability that the left foot is the support foot


@dataclass(frozen=True)
class TimingConfig:
    """Clip shape at `fps` (issue): stand -> shift weight -> reach -> hold -> return ->
    shift back -> stand. The return is the approach played backwards. Durations in s."""

    fps: float = 50.0  # control rate of the environments (robot.constants.CONTROL_DT)
    stand: float = 0.5  # still at `home`, at the start and at the end
    shift: float = 1.0  # CoM from between the feet to over the support foot, both feet down
    reach: float = 1.5  # floating foot from the ground to the target
    hold: float = 1.0  # issue: hold about 1 s
    # Interior collocation knots where the whole-body costs are also enforced (besides the
    # keyframes); corrections are splined between them. With 3 reach knots the foot's sole
    # box dipped up to 5 mm into the floor just after lift-off (between K1 and the first
    # knot); 4 puts a knot at 20 % of the reach.
    knots_shift: int = 3
    knots_reach: int = 7


@dataclass(frozen=True)
class CostWeights:
    """Weights of the IK costs (squared errors in m, rad; hinge terms are hinge-squared).

    The support foot is not a cost here: the root pose is computed from the joint
    angles so that the support foot sits exactly at its home pose (an exact
    constraint, see robot.py); the issue's weights for it (60 position, 30
    orientation) are used for the floating foot while both feet must stay down.
    """

    # Floating foot at its home pose while both feet must stay down (the shift). The issue's
    # 60 / 30 left 3-8 mm of slide at the knots (measured, 16 motions); this is a constraint,
    # so 1000 / 100 (slide < 1.5 mm).
    feet_down_pos: float = 1000.0
    feet_down_rot: float = 100.0  # squared Frobenius norm of R - R_home
    target_pos: float = 10.0  # floating foot to its target (issue: 10)
    target_tilt: float = 2.0  # floating foot level: |z_foot - z_world|^2 (issue: 2)
    # CoM ground projection inside the support box, hinge-squared (issue: "heavy, 100+").
    # 1e4 so that the leftover of an unreachable target (|e| ~ 0.3 m at weight 10) pushes
    # the CoM < 1 mm out of the box; the solver ramps it in (SolverConfig.com_ramp_*).
    com_box: float = 10000.0
    com_center: float = 10.0  # mild pull to the box centre at the keyframes (margin, own choice)
    # Pelvis height target (issue; weight own choice). At 20 the pelvis stayed >= 0.44 m for
    # targets down to 0.30; 50 reaches 0.35 m in pistol-squat poses (measured).
    pelvis_height: float = 50.0
    upper_body: float = 0.5  # waist + arm joints to their sampled offsets (issue); the arms may
    # still move to help balance
    # torso z axis towards world z (own choice). Deep single-leg squats and leg raises need a
    # torso lean: at 1.0 acceptance was 64 % with a median hold tilt of 0.32 rad, at 0.1 75 %
    # but with half the torsos at the tilt cap; 0.5: 72 %, median 0.62 rad (64 motions each,
    # measured). Without tilt_limit the torso pitched past horizontal for high targets.
    upright: float = 0.5
    tilt_limit: float = 1000.0  # hinge on cos(tilt) beyond SolverConfig.max_torso_tilt
    joint_limit: float = 100.0  # hinge on a soft band inside the limits (issue)
    ground: float = 1000.0  # hinge on any geom going below the floor (rejection otherwise)
    collision: float = 300.0  # hinge on the capsule-proxy clearance (rejection otherwise)
    # |K1 - K0|^2 + |K2 - K1|^2 over all joints (issue: smoothness). 0.1 outweighed the
    # pelvis-height and target terms (measured); 0.01 only breaks ties.
    keyframe_smooth: float = 0.01
    # CoM at the interior knots on the keyframes' min-jerk blend of their CoMs (costs.py says
    # why); 1 cm off costs 0.1
    com_path: float = 1000.0
    # floating-foot geoms above solver.lift_clearance at the reach knots (and min_lift + 1 cm
    # at K2), hinge: keeps the splined frames between knots off the floor (own choice)
    lift: float = 1000.0
    knot_deviation: float = 1.0  # |delta_j|^2: knot corrections stay small
    knot_smooth: float = 5.0  # |delta_j - delta_{j-1}|^2: corrections vary smoothly in time


@dataclass(frozen=True)
class SolverConfig:
    """Adam on the joint angles (issue: gradient-based IK with optax, fixed iterations)."""

    iterations: int = 400  # static: length of the lax.scan
    # rad per step at the start (Adam steps are about lr per coordinate). 0.1 rather than
    # 0.05: the same 400 iterations end at ~40 % lower cost, acceptance 45 % -> 72 % (measured)
    lr: float = 0.1
    lr_end: float = 0.002  # cosine decay to this, for a precise final solution
    adam_b2: float = 0.99  # faster second-moment adaptation than 0.999: the CoM weight ramps
    adam_eps: float = 1e-8  # optax default
    com_ramp_start: float = 0.01  # CoM-box weight starts at this fraction (solver.py says why)
    com_ramp_fraction: float = 0.6  # ... and reaches its full value after this fraction
    limit_margin: float = 0.01  # projection onto [lo + m, hi - m] after every step (rad)
    soft_limit_band: float = 0.05  # the joint_limit hinge acts inside this band (rad)
    collision_margin: float = 0.02  # proxies are pushed apart up to this clearance (m)
    lift_clearance: float = 0.03  # floating foot above the floor at the reach knots (m)
    max_torso_tilt: float = 1.0  # rad (57 deg) from vertical, torso z axis (tilt_limit hinge)
    ground_slack: float = 0.001  # foot geoms may sink this much before the ground term acts (m);
    # home has the soles 0.6 mm into the floor (g1_mjcf/README.md)
    # the fall-detector geoms (constants.FALL_GEOMS) stay this high above the floor (m): the
    # envs count their floor contact as a fall, and a weak upright term let the head reach the
    # floor in deep forward leans (measured)
    body_clearance: float = 0.08


@dataclass(frozen=True)
class RejectConfig:
    """A generated motion is dropped if any check fails (checked on every frame)."""

    max_penetration: float = 0.005  # m below the floor for any geom (issue: ~5 mm)
    min_body_clearance: float = 0.05  # m above the floor for the fall-detector geoms
    max_torso_tilt: float = 1.1  # rad, torso z axis from vertical, any frame
    min_clearance: float = 0.0  # m between self-collision proxies (see robot.PROXY_PAIRS)
    joint_limit_tol: float = 1e-3  # rad beyond the model's joint range
    max_support_drift: float = 1e-3  # m, support-foot site vs home (exact by construction)
    max_support_tilt: float = 1e-2  # rad
    max_com_outside: float = 0.005  # m outside the support box, shift end .. return start
    max_feet_down_error: float = 0.005  # m, floating foot vs home during the shift phase
    min_lift: float = 0.05  # m, lowest floating-foot sole point above the floor at the hold
    # Reachability: targets/heights the IK could not get near are dropped (clamp/reject).
    max_target_error: float = 0.25  # m, floating-foot site vs target at the hold
    max_pelvis_error: float = 0.15  # m, pelvis height vs target at the hold


@dataclass(frozen=True)
class GeneratorConfig:
    sampling: SamplingConfig = field(default_factory=SamplingConfig)
    timing: TimingConfig = field(default_factory=TimingConfig)
    weights: CostWeights = field(default_factory=CostWeights)
    solver: SolverConfig = field(default_factory=SolverConfig)
    reject: RejectConfig = field(default_factory=RejectConfig)
    # Support box: CoM ground projection must lie within +-half-size (x, y) of the support
    # foot site (issue: about 0.06 x 0.03). y is 0.02 here: the sole's contact points span only
    # +-0.027 m (sole spheres at y +-0.027, g1_mjcf/README.md), so 0.03 would admit a CoM
    # outside the support polygon.
    support_box: Range = (0.06, 0.02)
    # Kinematics inside the generator: "lean" (ressafe_jax.robot.kinematics.G1Kinematics on
    # the model's arrays, equal to mjx.kinematics to 1e-6; the generator compiles in 14 s on
    # a 2-core CPU) or "mjx" (mjx.kinematics itself; 48 s, and 1.6x slower per IK iteration
    # on that CPU).
    kinematics: str = "lean"
    # Candidates per motion asked for before giving up (oversampling guard).
    max_candidates_factor: float = 20.0

    def override(self, *assignments: str) -> "GeneratorConfig":
        """New config with dotted `key=value` overrides, e.g. `solver.iterations=100`,
        `sampling.float_z=0.1,0.5` (the project's one parser, `config.override`); errors
        name the key."""
        return override(self, list(assignments))


def traced_params(config: GeneratorConfig) -> dict:
    """The numeric fields that enter the jitted generator as arrays (floats only;
    static shapes stay in the config). Nested dict of python floats / tuples."""
    out = {}
    for group in ("sampling", "weights", "reject"):
        out[group] = {k: v for k, v in dataclasses.asdict(getattr(config, group)).items()}
    solver = config.solver
    out["solver"] = {f.name: getattr(solver, f.name) for f in dataclasses.fields(solver)
                     if f.name != "iterations"}
    out["support_box"] = config.support_box
    return out


def describe(config: GeneratorConfig) -> str:
    """One line per field, for logs and `bench`."""
    lines = []
    for f in dataclasses.fields(config):
        v = getattr(config, f.name)
        if dataclasses.is_dataclass(v):
            for g in dataclasses.fields(v):
                lines.append(f"{f.name}.{g.name} = {getattr(v, g.name)}")
        else:
            lines.append(f"{f.name} = {v}")
    return "\n".join(lines)


__all__ = ["SamplingConfig", "TimingConfig", "CostWeights", "SolverConfig", "RejectConfig",
           "GeneratorConfig", "traced_params", "describe"]
