"""Failure-weighted start frames (envs/g1/start.py): phases, probabilities, sampling,
the hazard EMA, and the G1 env's reset drawing from them."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ressafe_jax.config import ConfigError
from ressafe_jax.envs.g1 import G1EnvConfig, G1TrackingEnv, start
from ressafe_jax.envs.g1.config import StartConfig
from ressafe_jax.envs.g1.system import load_system
from ressafe_jax.motions.dataset import standing_motions


def test_phase_of_cuts_the_clip_evenly():
    last = jnp.asarray(99)
    phases = start.phase_of(jnp.arange(100), last, 4)
    assert np.bincount(np.asarray(phases)).tolist() == [25, 25, 25, 25]
    assert int(start.phase_of(jnp.asarray(99), last, 4)) == 3


def test_start_probs_weight_failures_and_the_phases_before():
    cfg = StartConfig(bins=5, uniform_mix=0.2, lookahead=1, decay=0.5)
    zero = start.start_probs(jnp.zeros(5), cfg)
    np.testing.assert_allclose(zero, np.full(5, 0.2), rtol=1e-6)  # nothing seen: uniform
    p = np.asarray(start.start_probs(jnp.array([0.0, 0.0, 0.0, 0.1, 0.0]), cfg))
    # s = [0, 0, 0.05, 0.1, 0]: 80 % of the mass split 1:2 between phases 2 and 3.
    np.testing.assert_allclose(p, [0.04, 0.04, 0.04 + 0.8 / 3, 0.04 + 1.6 / 3, 0.04],
                               rtol=1e-5)
    assert p.sum() == pytest.approx(1.0)


def test_sample_frame_follows_the_probabilities():
    probs = jnp.array([0.5, 0.0, 0.25, 0.25])
    u = (jnp.arange(4000) + 0.5) / 4000
    frames = np.asarray(jax.vmap(start.sample_frame, (0, None, None))(u, probs, jnp.asarray(80)))
    assert frames.min() >= 0 and frames.max() <= 79
    phase = frames // 20
    np.testing.assert_allclose(np.bincount(phase, minlength=4) / 4000, probs, atol=2e-3)
    # Within a phase the frames spread evenly.
    assert np.unique(frames[phase == 0]).tolist() == list(range(20))


def test_update_hazard_is_an_ema_of_fall_rates():
    cfg = StartConfig(bins=2, ema=0.5)
    hazard = start.init_hazard(2, cfg).at[1, 1].set(0.3)  # motion 1 unseen: kept
    lengths = jnp.asarray([11, 11])  # last frame 10: frames 0-4 phase 0, 5-10 phase 1
    # Four envs on motion 0 for one step each, pre-step frames 0, 1, 6, 7:
    # phase 0 gets 2 visits and 1 fall, phase 1 gets 2 visits and 0 falls.
    motion = jnp.zeros((1, 4), jnp.int32)
    frame = jnp.array([[0, 1, 6, 7]])
    term = jnp.array([[1.0, 0.0, 0.0, 0.0]])
    new = np.asarray(start.update_hazard(hazard, motion, frame, term, lengths, cfg))
    np.testing.assert_allclose(new, [[0.25, 0.0], [0.0, 0.3]], rtol=1e-6)


@pytest.fixture(scope="module")
def clips():
    return standing_motions(load_system().home_qpos, num_motions=2, num_frames=41)


def test_env_reset_draws_starts_where_training_falls(clips):
    cfg = G1EnvConfig(start=StartConfig(sampling="failures", bins=4, uniform_mix=0.0,
                                        lookahead=0))
    hazard = jnp.zeros((2, 4)).at[1, 2].set(0.05)  # motion 1 falls in its third phase
    keys = jax.random.split(jax.random.PRNGKey(0), 64)
    env = G1TrackingEnv(clips, cfg, {"start_hazard": hazard, "motion_id": 1.0})
    frames = np.asarray(jax.jit(jax.vmap(lambda k: env.reset(k).info["frame"]))(keys))
    assert (frames >= 20).all() and (frames < 30).all()  # phase 2 of 40 frames
    # Motion 0 has seen no falls: uniform starts over the whole clip.
    env0 = G1TrackingEnv(clips, cfg, {"start_hazard": hazard, "motion_id": 0.0})
    frames0 = np.asarray(jax.jit(jax.vmap(lambda k: env0.reset(k).info["frame"]))(keys))
    assert frames0.min() < 10 and frames0.max() >= 30
    with pytest.raises(ConfigError, match="params.start_hazard"):
        G1TrackingEnv(clips, cfg, {"start_hazard": jnp.zeros((3, 4))})
    with pytest.raises(ConfigError, match="start.sampling"):
        StartConfig(sampling="hard")


def test_motion_probs_weight_the_clips_training_falls_on():
    cfg = StartConfig(bins=2, motions="failures", motion_mix=0.5)
    lengths = jnp.asarray([100, 100, 200])
    zero = start.motion_probs(jnp.zeros((3, 2)), lengths, cfg)
    np.testing.assert_allclose(zero, np.full(3, 1 / 3), rtol=1e-6)  # nothing seen: uniform
    # Expected falls per play c = length * mean hazard = [0, 1, 2]: half the mass
    # split 1:2 between motions 1 and 2, the other half uniform.
    hazard = jnp.array([[0.0, 0.0], [0.02, 0.0], [0.01, 0.01]])
    p = np.asarray(start.motion_probs(hazard, lengths, cfg))
    np.testing.assert_allclose(p, [1 / 6, 1 / 6 + 1 / 6, 1 / 6 + 1 / 3], rtol=1e-5)
    u = (jnp.arange(6000) + 0.5) / 6000
    drawn = np.asarray(jax.vmap(start.sample_index, (0, None))(u, jnp.asarray(p)))
    np.testing.assert_allclose(np.bincount(drawn, minlength=3) / 6000, p, atol=1e-3)
    assert cfg.uses_hazard and not StartConfig().uses_hazard
    assert StartConfig(sampling="failures").uses_hazard


def test_env_reset_draws_the_motions_training_falls_on(clips):
    cfg = G1EnvConfig(start=StartConfig(motions="failures", motion_mix=0.0))
    hazard = jnp.zeros((2, cfg.start.bins)).at[1, 3].set(0.05)  # only motion 1 falls
    keys = jax.random.split(jax.random.PRNGKey(1), 64)

    def motions_drawn(params):
        env = G1TrackingEnv(clips, cfg, params)
        return np.asarray(jax.jit(jax.vmap(lambda k: env.reset(k).info["motion"]))(keys))

    assert (motions_drawn({"start_hazard": hazard}) == 1).all()
    both = motions_drawn({"start_hazard": jnp.zeros_like(hazard)})  # none seen: uniform
    assert set(both.tolist()) == {0, 1}
    assert (motions_drawn({"start_hazard": hazard, "motion_id": 0.0}) == 0).all()  # pinned
    with pytest.raises(ConfigError, match="start.motions"):
        StartConfig(motions="hard")
    with pytest.raises(ConfigError, match="start.motion_mix"):
        StartConfig(motion_mix=1.5)
