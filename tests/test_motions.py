"""Balance-motion generator (ressafe_jax.motions): config, timeline, kinematics, IK,
checks, determinism, storage, CLI, default set. Tiny configs keep it fast on a CPU:
one generator compile (TINY) and one replay compile are shared by the tests."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ressafe_jax.cli.motions import main
from ressafe_jax.motions import DEFAULT_PATH, GeneratorConfig, dataset, load_default
from ressafe_jax.motions.checks import REASONS, check_motions, polygon_margin, reason_names
from ressafe_jax.motions.timeline import PHASES, hermite_matrix, make_timeline

# Short clip, few knots and iterations; checks that need a converged solve are loosened
# (the feet-down slide between knots, reachability). Support foot, CoM box, floor,
# self-collision and joint limits keep their default tolerances.
TINY = GeneratorConfig().override(
    "solver.iterations=150", "timing.knots_shift=2", "timing.knots_reach=4",
    "timing.shift=0.6", "timing.reach=0.8", "timing.hold=0.2", "timing.stand=0.1",
    "reject.max_feet_down_error=0.02", "reject.max_target_error=1.0",
    "reject.max_pelvis_error=1.0", "reject.max_torso_tilt=1.5")
NUM, SEED, BATCH = 4, 3, 8


@pytest.fixture(scope="module")
def generated():
    from ressafe_jax.motions.generator import generate
    stats = {}
    m = generate(NUM, seed=SEED, config=TINY, batch=BATCH, progress=False, stats=stats)
    return m, stats


@pytest.fixture(scope="module")
def replay(generated):
    return check_motions(generated[0], config=TINY, impl="mjx")


# -- no compile ------------------------------------------------------------------------

def test_config_override_names_the_field():
    cfg = GeneratorConfig().override("solver.iterations=7", "sampling.float_z=0.2,0.5")
    assert cfg.solver.iterations == 7 and cfg.sampling.float_z == (0.2, 0.5)
    assert GeneratorConfig().solver.iterations != 7  # the default is untouched
    for bad, word in [("solver.iterationz=1", "iterationz"), ("solver.iterations=x", "iterations"),
                      ("weights=1", "weights"), ("nokey", "key=value")]:
        with pytest.raises(ValueError, match=word):
            GeneratorConfig().override(bad)
    hash(cfg)  # frozen and hashable: one compiled generator per config


def test_timeline_layout_and_spline():
    tl = make_timeline(GeneratorConfig().timing)
    assert tl.num_frames == 351 and len(PHASES) == len(tl.phase_start)
    assert tl.clip_index[0] == 0 and tl.clip_index[-1] == 0  # starts and ends at home
    hold = tl.clip_index[tl.phase_start[3]:tl.phase_start[4] + 1]
    assert (hold == tl.n_approach).all() and len(hold) == tl.n_hold + 1
    # the return is the approach backwards
    back = tl.clip_index[tl.phase_start[4]:tl.phase_start[6]]
    assert (back == np.arange(tl.n_approach, -1, -1)).all()
    # base weights blend the keyframes; the spline interpolates the knots, zero tangent at stops
    assert np.allclose(tl.base.sum(1), 1.0)
    assert np.allclose(tl.correction[tl.knot_frames], np.eye(len(tl.knot_frames)))
    W = hermite_matrix(np.array([0.0, 1.0, 2.0]), np.array([0.999, 1.0, 1.001]), stops=(1,))
    v = W @ np.array([0.0, 1.0, 3.0])
    assert abs(v[0] - 1.0) < 1e-5 and abs(v[2] - 1.0) < 1e-5  # flat at the stop


def test_polygon_margin_signed():
    rect = jnp.array([-0.085, 0.085, -0.027, 0.027])
    assert float(polygon_margin(jnp.array([0.0, 0.0]), rect)) == pytest.approx(0.027)
    assert float(polygon_margin(jnp.array([0.0, 0.037]), rect)) == pytest.approx(-0.010, abs=1e-6)


def test_lean_kinematics_matches_mjx():
    from ressafe_jax.motions.robot import load_robot
    r = load_robot()
    rng = np.random.default_rng(0)
    lean = jax.jit(lambda x: r.local_kinematics(x, "lean"))
    ref = jax.jit(lambda x: r.local_kinematics(x, "mjx"))
    for _ in range(2):
        q = jnp.asarray(r.q_lo + rng.uniform(size=29) * (r.q_hi - r.q_lo), jnp.float32)
        a, b = lean(q), ref(q)
        for k in a:
            np.testing.assert_allclose(a[k], b[k], atol=2e-5, err_msg=k)

    @jax.jit
    def anchored(q, side):
        f = r.kinematics(q, side)
        dV = jax.grad(lambda x: r.kinematics(x, side).com[2])(q) * r.total_mass * 9.81
        return r.qpos(f, q), r.static_torques(f, side), dV

    # static holding torques = gradient of the potential energy with the support foot fixed
    q = jnp.asarray(np.clip(r.q_home + 0.3 * rng.uniform(-1, 1, size=29), r.q_lo, r.q_hi),
                    jnp.float32)
    _, tau, dV = anchored(q, jnp.int32(1))
    np.testing.assert_allclose(np.abs(tau), np.abs(dV), atol=1e-3)
    # anchoring on either foot at home gives the home keyframe's root
    q = jnp.asarray(r.q_home, jnp.float32)
    for side in (0, 1):
        np.testing.assert_allclose(anchored(q, jnp.int32(side))[0], r.qpos_home, atol=2e-6)


def test_one_robot_module_for_generator_and_env():
    """The generator and the env share ressafe_jax.robot: one G1Kinematics, the same poses;
    neither ressafe_jax.robot nor the generator imports ressafe_jax.envs (no cycle)."""
    import subprocess
    import sys

    code = ("import sys, ressafe_jax.robot.kinematics, ressafe_jax.motions.generator, "
            "ressafe_jax.motions.checks; "
            "print(sorted(m for m in sys.modules if m.startswith('ressafe_jax.envs')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]"

    from ressafe_jax.envs.g1.system import load_system
    from ressafe_jax.motions.robot import load_robot
    from ressafe_jax.robot.kinematics import G1Kinematics, body_state
    r, system = load_robot(), load_system()
    assert type(r.tree) is G1Kinematics and type(system.kinematics) is G1Kinematics
    # the generator's home frame (support foot anchored) is the env's home keyframe
    q = jnp.asarray(r.q_home, jnp.float32)
    f = r.kinematics(q, jnp.int32(0))
    bodies = body_state(system, jnp.asarray(r.qpos_home, jnp.float32), jnp.zeros(35))
    np.testing.assert_allclose(f.xpos[system.body_ids], bodies.pos, atol=2e-6)
    np.testing.assert_allclose(f.xmat[system.body_ids], bodies.mat, atol=2e-6)


def test_load_default():
    m = load_default()
    assert DEFAULT_PATH.exists() and DEFAULT_PATH.stat().st_size <= 5e6
    assert m.num_motions == 32 and m.qpos.shape[2] == 36 and m.fps == 50.0
    length = np.asarray(m.length)
    assert ((length > 0) & (length <= m.num_frames)).all()
    q = np.asarray(m.qpos)
    assert np.isfinite(q).all()
    np.testing.assert_allclose(np.linalg.norm(q[..., 3:7], axis=-1), 1.0, atol=1e-5)
    assert set(np.unique(np.asarray(m.meta["support_foot"]))) <= {0, 1}
    for k in ("com_margin", "float_height", "pelvis_height", "peak_joint_speed", "target",
              "seed", "index"):
        assert np.asarray(m.meta[k]).shape[0] == 32, k
    assert (np.asarray(m.meta["seed"]) == 0).all()


def test_cli_refuses_bad_input(tmp_path, capsys):
    out = tmp_path / "m.npz"
    out.write_bytes(b"keep")
    assert main(["generate", "--num", "1", "--out", str(out)]) == 2
    assert "--out" in capsys.readouterr().err and out.read_bytes() == b"keep"
    assert main(["generate", "--num", "1", "--out", str(tmp_path / "m.txt")]) == 2
    assert "--out" in capsys.readouterr().err
    assert main(["generate", "--num", "1", "--out", str(tmp_path / "x.npz"),
                 "--set", "solver.nope=1"]) == 2
    assert "nope" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["generate", "--num", "-5", "--out", str(tmp_path / "y.npz")])
    assert "--num" in capsys.readouterr().err
    assert main(["info", str(tmp_path / "missing.npz")]) == 2
    assert not (tmp_path / "x.npz").exists() and not (tmp_path / "y.npz").exists()


def _motion_arrays(num=2, frames=6, seed=0):
    """A valid (physically meaningless) motion set's arrays, for the file checks."""
    qpos = np.random.default_rng(seed).normal(size=(num, frames, 36)).astype(np.float32)
    return {"qpos": qpos, "length": np.full(num, frames, np.int32),
            "fps": np.asarray(50.0, np.float32), "meta/support_foot": np.zeros(num, np.int32)}


def _refused(path, capsys, *words):
    """`dataset.load` and `motions info` both refuse `path` with one message that names
    the file (and `words`), the CLI as `error: ...` with exit status 2."""
    with pytest.raises(dataset.MotionFileError) as err:
        dataset.load(path)
    message = str(err.value)
    assert str(path) in message and len(message.splitlines()) == 1, message
    for word in words:
        assert word in message, (word, message)
    assert err.value.__cause__ is None
    assert main(["info", str(path)]) == 2
    cli = capsys.readouterr().err
    assert cli.startswith("error: motions: ") and str(path) in cli and "Traceback" not in cli
    return message


def test_load_refuses_unreadable_files(tmp_path, capsys):
    good = tmp_path / "good.npz"
    np.savez(good, **_motion_arrays(num=4, frames=50))
    assert dataset.load(good).num_motions == 4
    raw, half = good.read_bytes(), good.stat().st_size // 2
    flipped = raw[:half] + bytes(b ^ 0xFF for b in raw[half:half + 16]) + raw[half + 16:]
    cases = {"random.npz": np.random.default_rng(0).bytes(300), "truncated.npz": raw[:half],
             "empty_file.npz": b"", "flipped.npz": flipped}
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        _refused(tmp_path / name, capsys)
    np.savez(tmp_path / "no_arrays.npz")
    _refused(tmp_path / "no_arrays.npz", capsys, "'qpos'")
    np.save(tmp_path / "single.npy", np.zeros(3))
    (tmp_path / "single.npy").rename(tmp_path / "single.npz")
    _refused(tmp_path / "single.npz", capsys, "not an .npz")
    np.savez(tmp_path / "pickled.npz", **{**_motion_arrays(), "meta/x": np.array([{}, {}])})
    _refused(tmp_path / "pickled.npz", capsys, "meta/x")
    (tmp_path / "folder.npz").mkdir()
    _refused(tmp_path / "folder.npz", capsys, "directory")


def _with(**changes):
    arrays = _motion_arrays()
    arrays.update(changes)
    return {k: v for k, v in arrays.items() if v is not None}


def _nan_at(motion, frame, value=np.nan):
    qpos = _motion_arrays()["qpos"]
    qpos[motion, frame, 9] = value
    return qpos


BAD_CONTENTS = {  # name: (arrays, words the message must hold)
    "no_qpos": (_with(qpos=None), ["'qpos'"]),
    "no_length": (_with(length=None), ["'length'"]),
    "int_qpos": (_with(qpos=np.zeros((2, 6, 36), np.int32)), ["qpos", "dtype"]),
    "qpos_35": (_with(qpos=np.zeros((2, 6, 35), np.float32)), ["qpos", "shape"]),
    "qpos_2d": (_with(qpos=np.zeros((6, 36), np.float32)), ["qpos", "shape"]),
    "no_motions": (_with(qpos=np.zeros((0, 6, 36), np.float32), length=np.zeros(0, np.int32),
                         **{"meta/support_foot": np.zeros(0, np.int32)}), ["qpos", "shape"]),
    "nan_qpos": (_with(qpos=_nan_at(1, 3)), ["qpos", "motion 1, frame 3"]),
    "inf_qpos": (_with(qpos=_nan_at(0, 5, np.inf)), ["qpos", "motion 0, frame 5"]),
    "zero_length": (_with(length=np.array([6, 0], np.int32)), ["length", "motion 1", "1..6"]),
    "long_length": (_with(length=np.array([7, 6], np.int32)), ["length", "motion 0", "1..6"]),
    "fractional_length": (_with(length=np.array([2.5, 6.0])), ["length", "dtype"]),
    "length_shape": (_with(length=np.array([6, 6, 6], np.int32)), ["length", "shape"]),
    "zero_fps": (_with(fps=np.asarray(0.0)), ["fps"]),
    "nan_fps": (_with(fps=np.asarray(np.nan)), ["fps"]),
    "vector_fps": (_with(fps=np.array([50.0, 50.0])), ["fps"]),
    "meta_rows": (_with(**{"meta/support_foot": np.zeros(3, np.int32)}),
                  ["meta/support_foot", "shape"]),
    "meta_scalar": (_with(**{"meta/seed": np.asarray(0)}), ["meta/seed", "shape"]),
}


@pytest.mark.parametrize("case", sorted(BAD_CONTENTS))
def test_load_refuses_bad_contents(tmp_path, capsys, case):
    arrays, words = BAD_CONTENTS[case]
    path = tmp_path / f"{case}.npz"
    np.savez(path, **arrays)
    _refused(path, capsys, *words)


def test_save_refuses_invalid_sets_and_round_trips_valid_ones(tmp_path):
    arrays = _motion_arrays()
    valid = dataset.MotionSet(qpos=arrays["qpos"], length=arrays["length"],
                              meta={"support_foot": arrays["meta/support_foot"]}, fps=50.0)
    back = dataset.load(dataset.save(tmp_path / "ok.npz", valid), as_jax=False)
    np.testing.assert_array_equal(back.qpos, valid.qpos)
    assert back.fps == 50.0 and back.length.dtype == np.int32
    for name, bad in {"nan": dataclasses.replace(valid, qpos=_nan_at(0, 2)),
                      "zero_length": dataclasses.replace(valid, length=np.array([0, 6])),
                      "fractional": dataclasses.replace(valid, length=np.array([5.5, 6.0])),
                      "fps": dataclasses.replace(valid, fps=float("inf")),
                      "meta": dataclasses.replace(valid, meta={"x": np.zeros(5)})}.items():
        path = tmp_path / f"{name}.npz"
        with pytest.raises(dataset.MotionFileError, match="not writing"):
            dataset.save(path, bad)
        assert not path.exists() and not list(tmp_path.glob(f"{name}*"))


# -- one generator compile ----------------------------------------------------------------

def test_generate_shapes_determinism_roundtrip(generated, tmp_path):
    from ressafe_jax.motions.generator import generate
    m, stats = generated
    tl = make_timeline(TINY.timing)
    assert m.qpos.shape == (NUM, tl.num_frames, 36) and m.qpos.dtype == np.float32
    assert (np.asarray(m.length) == tl.num_frames).all()
    assert stats["accepted"] == NUM and stats["candidates"] % BATCH == 0
    again = generate(NUM, seed=SEED, config=TINY, batch=BATCH, progress=False)
    np.testing.assert_array_equal(m.qpos, again.qpos)
    for k in m.meta:
        np.testing.assert_array_equal(m.meta[k], again.meta[k], err_msg=k)
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    dataset.save(a, m), dataset.save(b, again)
    assert a.read_bytes() == b.read_bytes()  # same seed -> identical file
    back = dataset.load(a)
    np.testing.assert_array_equal(np.asarray(back.qpos), m.qpos)
    assert set(back.meta) == set(m.meta) and back.fps == m.fps
    assert np.asarray(back.meta["target"]).shape == (NUM, 3)
    other = generate(NUM, seed=SEED + 1, config=TINY, batch=BATCH, progress=False)
    assert not np.array_equal(other.qpos, m.qpos)


def test_ik_costs_decrease():
    from ressafe_jax.motions.generator import get_generator
    out = jax.device_get(get_generator(TINY).run_batch(SEED, 0, BATCH))
    trace = out["cost_trace"]  # [B, iterations]
    assert trace.shape == (BATCH, TINY.solver.iterations)
    ratio = trace[:, -1] / trace[:, 0]
    # Every target's cost falls 3x and the batch's 10x. The hardest of these 8 targets
    # ends at 0.14-0.21 of its start, depending on the XLA build's float rounding
    # (the solver's path is chaotic there); the others at 0.01-0.10.
    assert (ratio < 0.35).all() and np.median(ratio) < 0.1, ratio
    assert (trace[:, -1] <= trace[:, trace.shape[1] // 2] + 1e-3).all()


def test_generated_motions_meet_constraints(generated, replay):
    m, _ = generated
    tl = make_timeline(TINY.timing)
    r = TINY.reject
    # replayed through mjx.kinematics from the stored qpos: every check passes
    assert replay["ok"].all(), [reason_names(x) for x in replay["reasons"]]
    assert (replay["support_drift"] < 1e-3).all()  # support foot fixed, every frame
    assert (replay["com_outside"] <= r.max_com_outside).all()  # CoM in the box, single support
    assert (replay["min_height"] >= -r.max_penetration).all()
    np.testing.assert_allclose(replay["com_margin"], m.meta["com_margin"], atol=1e-4)
    # the hold frames are the reach pose, still
    q = np.asarray(m.qpos)
    h0, h1 = tl.phase_start[3], tl.phase_start[4]
    assert np.abs(q[:, h0:h1 + 1] - q[:, h0:h0 + 1]).max() < 1e-6
    # the clip starts and ends at home
    from ressafe_jax.motions.robot import load_robot
    home = load_robot().qpos_home
    np.testing.assert_allclose(q[:, 0], np.broadcast_to(home, q[:, 0].shape), atol=2e-5)
    np.testing.assert_allclose(q[:, -1], q[:, 0], atol=1e-6)
    # the floating foot is up at the hold
    assert (np.asarray(m.meta["float_height"]) > r.min_lift).all()


def test_rejection_of_hand_made_violations(generated, replay):
    m, _ = generated
    q = np.array(m.qpos)
    hold = make_timeline(TINY.timing).phase_start[3]
    bad = q.copy()
    # motion 0: left knee past its upper limit during the hold
    from ressafe_jax.motions.robot import load_robot
    from ressafe_jax.robot.constants import JOINTS
    r = load_robot()
    j = JOINTS.index("left_knee_joint")
    bad[0, hold:hold + 5, 7 + j] = r.q_hi[j] + 0.05
    # motion 1: whole body 2 cm lower (feet into the floor, support foot moved)
    bad[1, :, 2] -= 0.02
    # motion 2: right forearm folded into the torso during the hold (within joint limits)
    for name, v in [("right_shoulder_roll_joint", 1.2), ("right_elbow_joint", 1.6),
                    ("right_shoulder_pitch_joint", -0.3), ("right_shoulder_yaw_joint", 0.0)]:
        bad[2, hold:hold + 5, 7 + JOINTS.index(name)] = v
    out = check_motions(dataclasses.replace(m, qpos=bad), config=TINY, impl="mjx")
    assert "joint_limit" in reason_names(out["reasons"][0])
    assert {"penetration", "support_moved"} <= set(reason_names(out["reasons"][1]))
    assert "self_collision" in reason_names(out["reasons"][2])  # (the CoM moves out too)
    assert not out["ok"][:3].any() and out["ok"][3] and replay["ok"].all()
    assert len(REASONS) == len(set(REASONS))
