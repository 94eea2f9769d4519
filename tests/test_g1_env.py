"""The G1 tracking env (envs/g1): dims, reset, stepping, NaN guard, falls,
randomisation, pushes, and the trainer's wrapper stack.

MJX compiles are slow on a CPU, so one jitted, vmapped, auto-resetting step of
4 envs (module fixture) serves every stepping test; the rest are pure functions.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from ressafe_jax.config import ConfigError, override, replace
from ressafe_jax.envs.g1 import (
    G1EnvConfig,
    G1TrackingEnv,
    PushConfig,
    RandomizationConfig,
    TerminationConfig,
    obs_dims,
    rewards,
    update_push_curriculum,
)
from ressafe_jax.envs.g1 import randomize as R
from ressafe_jax.envs.g1.system import load_system
from ressafe_jax.envs.wrappers import wrap_for_training
from ressafe_jax.motions.dataset import standing_motions
from ressafe_jax.robot import constants as C
from ressafe_jax.robot import kinematics as K

NUM_ENVS = 4
FRAMES = 12  # short motions: every episode times out within 11 steps


@pytest.fixture(scope="module")
def system():
    return load_system()


@pytest.fixture(scope="module")
def fk(system):
    """Jitted kinematics of one configuration: (qpos [36], qvel [35]) -> BodyState."""
    return jax.jit(lambda q, v: K.body_state(system, q, v))


@pytest.fixture(scope="module")
def motions(system):
    return standing_motions(system.home_qpos, num_motions=2, num_frames=FRAMES)


@pytest.fixture(scope="module")
def env(motions):
    # Everything on; pushes every 2 steps so that the kick path runs.
    cfg = G1EnvConfig(push=PushConfig(interval=0.04))
    return G1TrackingEnv(motions, cfg, params={"push_vmax": 0.2})


@pytest.fixture(scope="module")
def stack(env):
    """(wrapped env, jitted reset, jitted step) of the trainer's stack."""
    wrapped = wrap_for_training(env, episode_length=1000)
    return wrapped, jax.jit(wrapped.reset), jax.jit(wrapped.step)


@pytest.fixture(scope="module")
def first(stack):
    _, reset, _ = stack
    return reset(jax.random.split(jax.random.PRNGKey(0), NUM_ENVS))


# --- dims and structure ------------------------------------------------------------------

def test_obs_dims(env, motions):
    sizes = env.observation_size
    assert sizes == {"actor": (158,), "critic": (701,), "safety_actor": (93,),
                     "safety_history": (186,), "safety_critic": (662,)}
    assert {k: v[0] for k, v in sizes.items()} == obs_dims(2)
    # The paper's residual: actor 93 + a_ref 29 = 122, critic 505 + 93 x 2 = 691.
    assert sizes["safety_actor"][0] + 29 == 122
    assert sizes["safety_critic"][0] + 29 == 691 == 505 + 93 * 2
    root = G1TrackingEnv(motions, replace(G1EnvConfig(), **{"obs.body_frame": "root",
                                                            "obs.command_frames": 3}))
    assert root.observation_size["actor"] == (158 + 29,)


def test_filter_obs_dims(env):
    from ressafe_jax.filters.reference import constant_policy
    from ressafe_jax.filters.residual import ResidualSafetyFilter
    filt = ResidualSafetyFilter(env, constant_policy(jnp.zeros(29)))
    assert filt.observation_size == {"actor": (122,), "critic": (691,)}
    history = ResidualSafetyFilter(env, constant_policy(jnp.zeros(29)), actor_obs="history")
    assert history.observation_size == {"actor": (93 * 2 + 29,), "critic": (691,)}


def test_reset_and_step_same_structure(env):
    s0 = jax.eval_shape(env.reset, jax.random.PRNGKey(0))
    s1 = jax.eval_shape(env.step, s0, jax.ShapeDtypeStruct((29,), jnp.float32))
    assert jax.tree_util.tree_structure(s0) == jax.tree_util.tree_structure(s1)
    for a, b in zip(jax.tree_util.tree_leaves(s0), jax.tree_util.tree_leaves(s1)):
        assert (a.shape, a.dtype, a.weak_type) == (b.shape, b.dtype, b.weak_type)
    assert s0.info["unsafe"].dtype == jnp.bool_
    assert set(s0.info["tracking"]) >= {"body_pos", "ref_body_pos", "ref_body_quat", "com",
                                        "foot_contact", "ref_qpos", "ref_qvel"}


def test_action_bounds_span_joint_range(env, system):
    low, high = env.action_bounds
    target_lo = system.default_pose + np.asarray(env.action_scale) * np.asarray(low)
    target_hi = system.default_pose + np.asarray(env.action_scale) * np.asarray(high)
    np.testing.assert_allclose(target_lo, system.joint_range[:, 0], atol=1e-5)
    np.testing.assert_allclose(target_hi, system.joint_range[:, 1], atol=1e-5)
    # scale = 0.25 effort / kp, e.g. knee 0.25 * 139 / 99.0984
    knee = C.JOINTS.index("left_knee_joint")
    assert float(env.action_scale[knee]) == pytest.approx(0.25 * 139 / 99.0984, rel=1e-4)


# --- kinematics --------------------------------------------------------------------------

def test_kinematics_matches_mujoco(system, fk):
    m = system.mj_model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    d.qpos[:] = system.home_qpos
    d.qpos[:3] += rng.normal(size=3) * 0.1
    quat = rng.normal(size=4)
    d.qpos[3:7] = quat / np.linalg.norm(quat)
    d.qpos[7:] += rng.normal(size=29) * 0.4
    d.qvel[:] = rng.normal(size=35)
    mujoco.mj_forward(m, d)
    bodies = fk(jnp.asarray(d.qpos, jnp.float32), jnp.asarray(d.qvel, jnp.float32))
    np.testing.assert_allclose(bodies.pos, d.xpos[system.body_ids], atol=1e-5)
    np.testing.assert_allclose(bodies.mat, d.xmat[system.body_ids].reshape(-1, 3, 3), atol=1e-5)
    for k, b in enumerate(system.body_ids):
        vel = np.zeros(6)  # [angular, linear] at the body frame origin, world frame
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, b, vel, 0)
        np.testing.assert_allclose(bodies.angvel[k], vel[:3], atol=1e-4)
        np.testing.assert_allclose(bodies.linvel[k], vel[3:], atol=1e-4)
    # Sole spheres' clearance = centre z - radius.
    feet = d.geom_xpos[system.foot_geom_ids][..., 2] - system.foot_geom_radius
    np.testing.assert_allclose(bodies.feet, feet, atol=1e-5)


def test_motion_velocity_by_differences():
    qa = jnp.asarray([0, 0, 0.8, 1, 0, 0, 0] + [0.0] * 29)
    angle = 0.02  # rad about z in 0.04 s -> 0.5 rad/s
    qb = qa.at[3:7].set(jnp.array([np.cos(angle / 2), 0, 0, np.sin(angle / 2)]))
    qb = qb.at[0].set(0.04).at[7].set(0.2)
    qvel = K.differentiate_qpos(qa, qb, qa, jnp.asarray(0.04))
    np.testing.assert_allclose(qvel[:6], [1.0, 0, 0, 0, 0, 0.5], atol=1e-5)
    assert float(qvel[6]) == pytest.approx(5.0)


# --- reset, stepping, auto-reset ------------------------------------------------------

def test_reset_puts_robot_at_motion_frame(first, motions):
    motion, frame = np.asarray(first.info["motion"]), np.asarray(first.info["frame"])
    expected = np.asarray(motions.qpos)[motion, frame]
    np.testing.assert_allclose(first.data.qpos, expected, atol=1e-6)
    assert (frame <= FRAMES - 2).all() and (frame >= 0).all()
    assert np.all(np.asarray(first.metrics["e_pos_l_mm"]) < 1e-3)
    assert np.all(np.asarray(first.metrics["e_joint_rad"]) < 1e-6)
    assert not np.asarray(first.info["unsafe"]).any()
    # Arms swing in the standing motions: qvel is the motion's finite difference.
    j = 6 + C.JOINTS.index("left_shoulder_pitch_joint")
    assert np.abs(np.asarray(first.data.qvel)[:, j]).max() > 0.05
    # The data's body poses match the tracking info.
    np.testing.assert_allclose(first.data.xpos[:, 1:], first.info["tracking"]["body_pos"],
                               atol=1e-6)


def test_zero_action_steps_and_auto_reset(stack, first):
    _, _, step = stack
    state, seen_timeout = first, np.zeros(NUM_ENVS, bool)
    zeros = jnp.zeros((NUM_ENVS, 29))
    for _ in range(FRAMES + 2):
        prev = state
        state = step(state, zeros)
        for name, value in state.obs.items():
            assert np.isfinite(np.asarray(value)).all(), name
        # The history: this step's deployable state, then the last step's (its own at a reset).
        done = np.asarray(state.done) > 0
        last = np.where(done[:, None], state.obs["safety_actor"], prev.obs["safety_actor"])
        np.testing.assert_array_equal(
            state.obs["safety_history"], np.concatenate([state.obs["safety_actor"], last], 1))
        assert np.isfinite(np.asarray(state.reward)).all()
        # The tracked frame advances by one, or restarts after a done.
        done = np.asarray(state.done) > 0
        frame, prev_frame = np.asarray(state.info["frame"]), np.asarray(prev.info["frame"])
        np.testing.assert_array_equal(frame[~done], prev_frame[~done] + 1)
        assert (np.asarray(state.info["step"])[done] == 0).all()
        timeout = np.asarray(state.metrics["time_out"]) > 0
        assert done[timeout].all()
        # A time-out happens exactly at the motion's last frame.
        np.testing.assert_array_equal(timeout, done & (prev_frame + 1 == FRAMES - 1))
        seen_timeout |= timeout
    assert seen_timeout.all()
    assert np.asarray(state.metrics["e_pos_l_mm"]).max() < 200.0
    assert (np.asarray(state.metrics["nan"]) == 0).all()


def test_nan_is_contained(stack, first):
    _, _, step = stack
    qpos = first.data.qpos.at[0, 10].set(jnp.nan)
    qvel = first.data.qvel.at[1, 3].set(jnp.inf)
    state = first.replace(data=first.data.replace(qpos=qpos, qvel=qvel))
    nxt = step(state, jnp.zeros((NUM_ENVS, 29)))
    nan = np.asarray(nxt.metrics["nan"])
    np.testing.assert_array_equal(nan, [1, 1, 0, 0])
    assert (np.asarray(nxt.done)[:2] == 1).all()
    for name, value in nxt.obs.items():
        assert np.isfinite(np.asarray(value)).all(), name
    for leaf in jax.tree_util.tree_leaves((nxt.data, nxt.info, nxt.metrics, nxt.reward)):
        if jnp.issubdtype(leaf.dtype, jnp.floating):
            assert np.isfinite(np.asarray(leaf)).all()
    # The next step from there is clean.
    again = step(nxt, jnp.zeros((NUM_ENVS, 29)))
    assert (np.asarray(again.metrics["nan"]) == 0).all()


def test_nan_reference_frame_is_contained(env, motions, first):
    """A NaN in one frame of an in-memory motion set (no file check on that path) is
    flagged like a physics blow-up, in the envs whose reference reads it, and
    reaches no obs, reward or info. `first` (4 envs of `env`) steps in an env that
    differs from `env` only in that frame."""
    motion, frame = int(first.info["motion"][0]), int(first.info["frame"][0]) + 1
    qpos = np.array(motions.qpos)
    qpos[motion, frame, 7 + C.JOINTS.index("left_knee_joint")] = np.nan
    bad = G1TrackingEnv(motions.replace(qpos=jnp.asarray(qpos)), env.config,
                        params={"push_vmax": 0.2})
    nxt = jax.jit(jax.vmap(bad.step))(first, jnp.zeros((NUM_ENVS, 29)))
    # Flagged: the envs whose next frame or its finite-difference neighbours hold the NaN.
    ref = [K.motion_state(jnp.asarray(qpos), motions.length, motions.fps, m, f + 1)
           for m, f in zip(np.asarray(first.info["motion"]), np.asarray(first.info["frame"]))]
    expected = np.array([not (np.isfinite(q).all() and np.isfinite(v).all()) for q, v in ref])
    assert expected[0]
    np.testing.assert_array_equal(np.asarray(nxt.metrics["nan"]) == 1, expected)
    np.testing.assert_array_equal(np.asarray(nxt.done) == 1, expected | (
        np.asarray(nxt.metrics["time_out"]) == 1))
    np.testing.assert_array_equal(np.asarray(nxt.info["unsafe"]), expected)
    for leaf in jax.tree_util.tree_leaves((nxt.obs, nxt.data, nxt.info, nxt.metrics,
                                           nxt.reward)):
        if jnp.issubdtype(leaf.dtype, jnp.floating):
            assert np.isfinite(np.asarray(leaf)).all()


def test_lying_robot_is_a_fall(stack, first, system, fk):
    _, _, step = stack
    # Lay the robot on its back, 1 cm above the floor at its lowest point.
    qpos = np.array(system.home_qpos)
    qpos[3:7] = [np.cos(np.pi / 4), 0, -np.sin(np.pi / 4), 0]  # -90 deg about y
    qpos[2] = 1.0
    bodies = fk(jnp.asarray(qpos, jnp.float32), jnp.zeros(35))
    qpos[2] -= min(float(bodies.fall.min()), float(bodies.feet.min())) - 0.01
    batch = first.data.qpos.at[0].set(jnp.asarray(qpos, jnp.float32))
    state = first.replace(data=first.data.replace(qpos=batch, qvel=first.data.qvel.at[0].set(0)))
    nxt = step(state, jnp.zeros((NUM_ENVS, 29)))
    assert float(nxt.metrics["fall"][0]) == 1.0
    assert float(nxt.metrics["fall_height"][0]) == 1.0
    assert float(nxt.metrics["fall_tilt"][0]) == 1.0
    assert float(nxt.done[0]) == 1.0
    assert (np.asarray(nxt.metrics["fall"])[1:] == 0).all()


def test_fall_tests(system, fk):
    home = fk(jnp.asarray(system.home_qpos), jnp.zeros(35))
    cfg = TerminationConfig()
    tests = rewards.fall_tests(home, home, cfg, system.tilt_body)
    assert not any(bool(v) for v in tests.values())
    low = home.replace(pos=home.pos.at[0, 2].set(0.5))  # 0.29 m below the reference
    out = rewards.fall_tests(low, home, cfg, system.tilt_body)
    assert bool(out["height"]) and not bool(out["contact"]) and not bool(out["tilt"])
    away = home.replace(pos=home.pos.at[0, 0].add(0.6))
    assert bool(rewards.fall_tests(away, home, cfg, system.tilt_body)["anchor"])
    touch = home.replace(fall=home.fall.at[0].set(-0.001))
    assert bool(rewards.fall_tests(touch, home, cfg, system.tilt_body)["contact"])
    off = TerminationConfig(height=False, tilt=False, anchor=False, contact=False)
    assert rewards.fall_tests(low, home, off, system.tilt_body) == {}
    assert not bool(rewards.is_fall({}))


# --- randomisation -----------------------------------------------------------------------

def _sample(system, cfg, keys, params):
    return jax.jit(jax.vmap(lambda k: R.sample(k, system, cfg, params)))(keys)


def test_payload_randomisation(system):
    cfg = RandomizationConfig(dynamics=False, payload=True)
    keys = jax.random.split(jax.random.PRNGKey(3), 64)
    out = _sample(system, cfg, keys, {"payload_max_mass": jnp.asarray(3.0)})
    nominal = R.nominal_fields(system)
    added = np.asarray(out["model"]["body_mass"]) - np.asarray(nominal["body_mass"])
    ids = np.asarray(system.payload_body_ids)
    others = np.setdiff1d(np.arange(added.shape[1]), ids)
    assert np.abs(added[:, others]).max() == 0.0
    assert added[:, ids].min() >= 0.0 and added[:, ids].max() <= 3.0
    assert added[:, ids].max() > 2.5 and added[:, ids].min() < 0.5  # spread over U(0, 3)
    np.testing.assert_allclose(added[:, ids], out["payload_mass"], atol=1e-5)
    # Points at the link CoMs: the CoM barely moves and the inertia is unchanged.
    dpos = np.asarray(out["model"]["body_ipos"]) - np.asarray(nominal["body_ipos"])
    assert np.abs(dpos).max() < 1e-6
    np.testing.assert_allclose(out["model"]["body_inertia"],
                               np.broadcast_to(nominal["body_inertia"], (64, 31, 3)), atol=1e-6)
    # The maximum is a traced parameter: 0 kg -> no payload.
    none = _sample(system, cfg, keys[:2], {"payload_max_mass": jnp.asarray(0.0)})
    np.testing.assert_array_equal(none["model"]["body_mass"][0], nominal["body_mass"])
    # payload_prob: a share of the episodes carries nothing at all; the rest as before.
    some = _sample(system, RandomizationConfig(dynamics=False, payload_prob=0.5), keys,
                   {"payload_max_mass": jnp.asarray(3.0)})
    loaded = np.asarray(some["payload_mass"]).sum(1) > 0
    assert 16 <= loaded.sum() <= 48
    assert np.all(np.asarray(some["payload_mass"])[~loaded] == 0.0)
    assert np.asarray(some["payload_mass"])[loaded].max() > 2.5
    never = _sample(system, RandomizationConfig(dynamics=False, payload_prob=0.0), keys[:4],
                    {"payload_max_mass": jnp.asarray(3.0)})
    assert np.all(np.asarray(never["payload_mass"]) == 0.0)
    with pytest.raises(ConfigError, match="randomization.payload_prob"):
        RandomizationConfig(payload_prob=1.5)
    # The share is traced (params["payload_prob"]): members of one vmapped program,
    # one compile, may each have their own, 0 and 1 included; the masses drawn are the
    # same numbers whatever the share.
    shares = jnp.asarray([0.0, 1.0, 0.5])
    by_share = jax.jit(jax.vmap(lambda p: jax.vmap(lambda k: R.sample(
        k, system, RandomizationConfig(dynamics=False, payload_prob=0.5),
        {"payload_max_mass": jnp.asarray(3.0), "payload_prob": p}))(keys)))(shares)
    masses = np.asarray(by_share["payload_mass"])
    assert np.all(masses[0] == 0.0) and np.all(masses[1].sum(1) > 0)
    np.testing.assert_array_equal(masses[2], np.asarray(some["payload_mass"]))
    np.testing.assert_array_equal(masses[1][loaded], np.asarray(some["payload_mass"])[loaded])


def test_evaluation_loads_every_payload_episode_whatever_training_used(system):
    """A filter trained with payload_prob < 1 (or a reference without payloads) is
    evaluated under the same "payload" condition as every other row: all episodes
    carry U(0, max) kg, none is left empty by the training share."""
    from ressafe_jax.evaluation.g1 import evaluation_config

    keys = jax.random.split(jax.random.PRNGKey(3), 64)
    for train in ({"randomization.payload_prob": 0.5}, {"randomization.payload": False}):
        cfg = evaluation_config(override(G1EnvConfig(), {"random_start": True, **train}))
        assert (cfg.random_start, cfg.loop) == (False, False)
        out = _sample(system, cfg.randomization, keys, {"payload_max_mass": jnp.asarray(3.0)})
        assert np.all(np.asarray(out["payload_mass"]).sum(1) > 0), train


def test_point_mass_parallel_axis():
    fields = {"body_mass": jnp.array([0.0, 1.0]), "body_ipos": jnp.zeros((2, 3)),
              "body_inertia": jnp.ones((2, 3))}
    iquat = jnp.array([[1.0, 0, 0, 0], [1.0, 0, 0, 0]])
    out = R.add_point_masses(fields, iquat, jnp.array([1]), jnp.array([1.0]),
                             jnp.array([[0.1, 0.0, 0.0]]))
    assert float(out["body_mass"][1]) == pytest.approx(2.0)
    np.testing.assert_allclose(out["body_ipos"][1], [0.05, 0, 0], atol=1e-7)
    # about the new CoM: each 1 kg part sits 0.05 m off along x
    np.testing.assert_allclose(out["body_inertia"][1], [1.0, 1.005, 1.005], atol=1e-6)


def test_randomisation_off_leaves_model_unchanged(system):
    cfg = RandomizationConfig(dynamics=False, payload=False)
    out = _sample(system, cfg, jax.random.split(jax.random.PRNGKey(0), 2),
                  {"payload_max_mass": jnp.asarray(3.0)})
    model = system.model
    one = jax.tree_util.tree_map(lambda x: x[0], out["model"])
    rebuilt = R.apply_fields(model, one)
    for name in ("pair_friction", "body_mass", "body_ipos", "body_inertia", "actuator_gainprm",
                 "actuator_biasprm", "actuator_forcerange"):
        np.testing.assert_array_equal(getattr(rebuilt, name), getattr(model, name), err_msg=name)
    assert np.abs(np.asarray(out["joint_offset"])).max() == 0.0


def test_dynamics_randomisation_ranges(system):
    cfg = RandomizationConfig(payload=False)
    out = _sample(system, cfg, jax.random.split(jax.random.PRNGKey(5), 32),
                  {"payload_max_mass": jnp.asarray(3.0)})
    nominal = R.nominal_fields(system)
    fric = np.asarray(out["model"]["pair_friction"])[:, system.foot_pair_ids, 0]
    assert fric.min() >= 0.4 and fric.max() <= 1.2 and fric.std() > 0.05
    for name in ("kp", "kv", "force_limit"):
        ratio = np.asarray(out["model"][name]) / np.asarray(nominal[name])
        assert ratio.min() >= 0.9 - 1e-6 and ratio.max() <= 1.1 + 1e-6, name
    mass = np.asarray(out["model"]["body_mass"])[:, 1:] / np.asarray(nominal["body_mass"])[1:]
    assert mass.min() >= 0.9 - 1e-6 and mass.max() <= 1.1 + 1e-6
    assert np.abs(np.asarray(out["joint_offset"])).max() <= 0.01
    # The fall detectors' friction stays nominal.
    fall_pairs = np.setdiff1d(np.arange(system.mj_model.npair), system.foot_pair_ids)
    np.testing.assert_array_equal(np.asarray(out["model"]["pair_friction"])[:, fall_pairs],
                                  np.broadcast_to(nominal["pair_friction"][fall_pairs],
                                                  (32, len(fall_pairs), 5)))


def test_randomised_fields_reach_the_env(first):
    fields = first.info["randomization"]["model"]
    masses = np.asarray(fields["body_mass"])
    assert not np.allclose(masses[0], masses[1])  # each env its own model
    assert np.asarray(first.metrics["payload_mass"]).min() > 0.0


# --- pushes -------------------------------------------------------------------------------

def test_push_curriculum():
    cfg = PushConfig()
    f = lambda v, n: float(update_push_curriculum(jnp.asarray(v), jnp.asarray(n), cfg))
    assert f(0.20, 301) == pytest.approx(0.21)
    assert f(0.20, 249) == pytest.approx(0.19)
    assert f(0.20, 275) == pytest.approx(0.20)
    assert f(0.20, 300) == pytest.approx(0.20) and f(0.20, 250) == pytest.approx(0.20)
    assert f(0.50, 400) == pytest.approx(0.50)  # capped at 0.5 m/s
    assert f(0.00, 100) == 0.0  # floored at 0
    assert f(0.495, 400) == pytest.approx(0.5)
    batch = update_push_curriculum(jnp.array([0.1, 0.1]), jnp.array([400.0, 10.0]), cfg)
    np.testing.assert_allclose(batch, [0.11, 0.09], atol=1e-7)


def test_disturbed_flags_loaded_episodes_and_the_steps_after_a_push(motions, first):
    """info["disturbed"] (privileged, for the residual's calm price): 1 throughout a
    loaded episode; unloaded, 1 for push.disturbed_window s from each push on, and
    never while v_max = 0 (no push lands)."""
    assert first.info["disturbed"].shape == (NUM_ENVS,)
    cfg = G1EnvConfig(push=PushConfig(interval=0.1, disturbed_window=0.04))  # 5 and 2 steps
    pushed = G1TrackingEnv(motions, cfg, params={"push_vmax": 0.2})
    unloaded = {"payload_mass": jnp.zeros(6)}
    loaded = {"payload_mass": jnp.full(6, 0.5)}
    flags = lambda env, rand: [float(env._disturbed(jnp.asarray(t), rand)) for t in range(12)]
    assert flags(pushed, unloaded) == [0, 0, 0, 0, 0, 1, 1, 0, 0, 0, 1, 1]
    assert flags(pushed, loaded) == [1.0] * 12
    still = G1TrackingEnv(motions, cfg, params={"push_vmax": 0.0})
    assert flags(still, unloaded) == [0.0] * 12
    with pytest.raises(ConfigError, match="push.disturbed_window"):
        PushConfig(disturbed_window=-1.0)


def test_push_metrics_are_the_kick_in_the_heading_frame(stack, first):
    """metrics push_forward / push_left: the step's kick (`R.push_velocity` of the step's
    push key) turned into the root's heading frame, the same speed; 0 between pushes (the
    fixture's env pushes every 2 steps at v_max 0.2)."""
    _, _, step = stack
    zeros = jnp.zeros((NUM_ENVS, 29))
    one = step(first, zeros)  # step 1: no push
    assert np.all(np.asarray(one.metrics["push_forward"]) == 0)
    assert np.all(np.asarray(one.metrics["push_left"]) == 0)
    two = step(one, zeros)  # step 2: a push lands
    keys = jax.vmap(lambda k: jax.random.split(k)[0])(one.info["rng"])
    world = jax.vmap(lambda k: R.push_velocity(jax.random.uniform(k, (2,)),
                                               jnp.asarray(0.2)))(keys)
    yaw = jax.vmap(lambda q: jnp.arctan2(2 * (q[0] * q[3] + q[1] * q[2]),
                                         1 - 2 * (q[2] ** 2 + q[3] ** 2)))(one.data.qpos[:, 3:7])
    forward = np.cos(yaw) * world[:, 0] + np.sin(yaw) * world[:, 1]
    left = -np.sin(yaw) * world[:, 0] + np.cos(yaw) * world[:, 1]
    ok = np.asarray(two.metrics["nan"]) == 0
    assert ok.any() and np.abs(np.asarray(yaw)).max() > 0.0
    np.testing.assert_allclose(np.asarray(two.metrics["push_forward"])[ok], forward[ok], atol=1e-5)
    np.testing.assert_allclose(np.asarray(two.metrics["push_left"])[ok], left[ok], atol=1e-5)
    assert 0 < np.hypot(forward, left).max() <= 0.2 + 1e-6


def test_push_velocity():
    u = jax.random.uniform(jax.random.PRNGKey(0), (256, 2))
    kicks = jax.vmap(lambda x: R.push_velocity(x, jnp.asarray(0.5)))(u)
    speed = np.linalg.norm(np.asarray(kicks), axis=-1)
    assert speed.max() <= 0.5 + 1e-6 and speed.max() > 0.45
    assert np.asarray(kicks)[:, 0].min() < -0.3 and np.asarray(kicks)[:, 1].max() > 0.3


# --- config -----------------------------------------------------------------------------

def test_config_errors_name_the_field(motions):
    with pytest.raises(ConfigError, match="^substeps"):
        G1EnvConfig(substeps=0)
    with pytest.raises(ConfigError, match="randomization.friction_range"):
        RandomizationConfig(friction_range=(1.0, 0.5))
    with pytest.raises(ConfigError, match="push.vmax_init"):
        PushConfig(vmax_init=0.8)
    # A range from the command line: "lo,hi", "(lo, hi)" or "[lo, hi]".
    for text in ("3.6,4.4", "(3.6, 4.4)", "[3.6, 4.4]"):
        cfg = override(G1EnvConfig(), [f"randomization.kp_scale_range={text}"])
        assert cfg.randomization.kp_scale_range == (3.6, 4.4)
    with pytest.raises(ConfigError, match="randomization.kp_scale_range"):
        override(G1EnvConfig(), ["randomization.kp_scale_range=[3.6, x]"])
    with pytest.raises(ConfigError, match="obs.body_frame"):
        replace(G1EnvConfig(), **{"obs.body_frame": "world"})
    with pytest.raises(ConfigError, match="push_max"):
        G1TrackingEnv(motions, params={"push_max": 1.0})
    with pytest.raises(ConfigError, match="motions"):
        G1TrackingEnv(motions, G1EnvConfig(substeps=2))  # 100 Hz control vs 50 fps


def test_loop_wraps_the_clip_instead_of_ending_it(motions):
    """G1EnvConfig.loop: after the last frame the clip starts over (frame `last` is
    frame 0 again: the clips start and end in one pose); without it frames clip."""
    last = FRAMES - 1
    loop = G1TrackingEnv(motions, G1EnvConfig(loop=True))
    assert [int(loop._advance(0, f, 1)) for f in (last - 2, last - 1)] == [last - 1, 0]
    assert int(loop._advance(0, last - 2, 3)) == 1
    once = G1TrackingEnv(motions, G1EnvConfig())
    assert int(once._advance(0, last - 1, 3)) == last
