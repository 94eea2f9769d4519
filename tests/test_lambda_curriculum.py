"""g1-residual's lambda curriculum (--lambda-curriculum, tasks/g1_filter.py): the schedule's
values, the task without the flag as it was (hparams, curriculum state, old exports), bad
input by name, each member's default end, the clock across a warm start, and one tiny
training whose updates price the correction on schedule.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from ressafe_jax import cli, pipeline, tasks
from ressafe_jax.config import ConfigError
from ressafe_jax.filters.base import min_norm_schedule
from ressafe_jax.logs import METRICS_FILE, read_rows
from ressafe_jax.ppo import checkpoint
from ressafe_jax.tasks import g1_filter as T
from ressafe_jax.tasks.base import Member, member_hparams

OLD_EXPORT = "experiments/ressafe/residual-gpu-53M"  # Table 1's residual, before the flag
STATS = {"episodes": jnp.asarray(0.0), "terminations": jnp.asarray(0.0),
         "episode_length": jnp.asarray(0.0)}


def test_the_schedule_ramps_linearly_then_holds():
    at = lambda t, ramp=100.0, start=0.1, final=0.5: float(
        min_norm_schedule(start, final, ramp, t))
    assert at(0.0) == pytest.approx(0.1)
    assert at(50.0) == pytest.approx(0.3)
    assert at(100.0) == pytest.approx(0.5)
    assert at(1e9) == pytest.approx(0.5)  # beyond the ramp: the final value
    assert at(50.0, start=1.0, final=0.0) == pytest.approx(0.5)  # a falling lambda
    assert at(0.0, ramp=0.0) == at(7.0, ramp=0.0) == pytest.approx(0.5)  # no ramp
    assert at(50.0, final=0.1) == pytest.approx(0.1)  # final = start: a constant


def test_without_the_flag_the_task_is_as_it_was():
    """The hparams and the curriculum state of earlier versions (so their exports
    warm-start and resume as before), and the same curriculum update."""
    task = tasks.make("g1-residual")
    assert sorted(task.hparams["filter"]) == [
        "alive_bonus", "calm_price_cap", "calm_pull_weight", "calm_terms_scale",
        "min_norm_calm_weight", "min_norm_l1_weight",
        "min_norm_weight", "reference_mask",
        "smoothness_weight", "term/base_ang_vel", "term/base_ang_vel_motion",
        "term/base_lin_vel", "term/base_lin_vel_motion", "termination_penalty"]
    assert sorted(task.hparams["env"]) == ["motion_id", "payload_max_mass", "payload_prob"]
    assert task.curriculum_init == {"push_vmax": 0.0}
    assert task.curriculum.record is None and task.member_defaults is None
    assert set(task.curriculum.update({"push_vmax": jnp.asarray(0.2)}, task.hparams,
                                      STATS)) == {"push_vmax"}
    assert task.training_panels == T.TRAINING_PANELS and "lambda_curriculum" not in task.meta
    # An export of an earlier version warm-starts it: its curriculum goes on.
    old = {"path": OLD_EXPORT, "meta": checkpoint.read_meta(OLD_EXPORT)}
    assert set(old["meta"]["curriculum"]) == set(task.curriculum_init)
    _, _, curricula = pipeline.stacked_inputs(task, [Member("s0", 0)], [old])
    assert {k: float(v[0]) for k, v in curricula.items()} == {"push_vmax": 0.5}
    # On, the same task traces two more weights and carries the clock and lambda.
    on = tasks.make("g1-residual", lambda_curriculum=True)
    assert set(on.hparams["filter"]) - set(task.hparams["filter"]) == set(T.LAMBDA_WEIGHTS)
    assert set(on.curriculum_init) == {"push_vmax", T.LAMBDA_CLOCK, T.LAMBDA_NOW}
    # A warm start from an export without the curriculum starts its clock at 0.
    _, _, curricula = pipeline.stacked_inputs(on, [Member("s0", 0)], [old])
    assert float(curricula["push_vmax"][0]) == 0.5
    assert float(curricula[T.LAMBDA_CLOCK][0]) == 0.0


def test_each_member_ends_at_its_own_lambda_unless_told():
    on = tasks.make("g1-residual", lambda_curriculum=True, filter={"min_norm_ramp": 1e6})
    final = lambda task, **filter_: member_hparams(task, Member(
        "m", 0, {"filter": filter_}))["filter"]["min_norm_final"]
    assert final(on) == pytest.approx(0.07)
    assert final(on, min_norm_weight=0.3) == pytest.approx(0.3)  # a grid's lambda: constant
    assert final(on, min_norm_weight=0.3, min_norm_final=1.0) == pytest.approx(1.0)
    told = tasks.make("g1-residual", lambda_curriculum=True, filter={"min_norm_final": 1.0})
    assert final(told, min_norm_weight=0.3) == pytest.approx(1.0)  # the task's end for all


def test_lambda_curriculum_bad_input_names_the_field(tmp_path):
    make = lambda **kw: tasks.make("g1-residual", **kw)
    with pytest.raises(ConfigError, match="filter.min_norm_final: a weight of the lambda "
                                          "curriculum; train with --lambda-curriculum"):
        make(filter={"min_norm_final": 1.0})
    with pytest.raises(ConfigError, match="filter.min_norm_ramp: a weight of the lambda"):
        make(filter={"min_norm_ramp": 1e6})
    with pytest.raises(ConfigError, match="filter.min_norm_ramp: must be >= 0"):
        make(lambda_curriculum=True, filter={"min_norm_ramp": -1.0})
    with pytest.raises(ConfigError, match="filter.min_norm_final: must be >= 0"):
        make(lambda_curriculum=True, filter={"min_norm_final": -0.5})
    on = make(lambda_curriculum=True)
    with pytest.raises(ConfigError, match="filter.min_norm_ramp: must be >= 0"):  # a grid's
        member_hparams(on, Member("m", 0, {"filter": {"min_norm_ramp": -1.0}}))
    with pytest.raises(ConfigError, match="filter.min_norm_final: must be finite"):
        member_hparams(on, Member("m", 0, {"filter": {"min_norm_final": float("nan")}}))
    root = ["--root", str(tmp_path), "--no-progress"]
    with pytest.raises(ConfigError, match="filter.min_norm_final: must be a finite number"):
        cli.main([*root, "--lambda-curriculum", "filter.min_norm_final=nan"],
                 task_name="g1-residual")
    with pytest.raises(ConfigError, match="--lambda-curriculum: schedules the residual"):
        tasks.make("g1-dh", lambda_curriculum=True)
    assert not any(tmp_path.iterdir())


def test_a_warm_start_goes_on_along_the_schedule():
    """--init-from a run with the curriculum: the clock (and push v_max) continue."""
    on = tasks.make("g1-residual", lambda_curriculum=True, filter={"min_norm_ramp": 1e6})
    source = {"meta": {"curriculum": {"push_vmax": 0.3, T.LAMBDA_CLOCK: 5e5,
                                      T.LAMBDA_NOW: 0.5}}}
    _, _, curricula = pipeline.stacked_inputs(on, [Member("s0", 0)], [source])
    assert float(curricula[T.LAMBDA_CLOCK][0]) == 5e5
    assert float(curricula["push_vmax"][0]) == pytest.approx(0.3)


# --- one tiny training -------------------------------------------------------------------

# test_g1_filter.TINY's shape (12 envs, 36 steps: 432 env steps an update, one update a
# chunk), three chunks; lambda 0.1 -> 0.7 over two updates.
STEPS = 432
LAMBDA = ["--lambda-curriculum", "filter.min_norm_weight=0.1", "filter.min_norm_final=0.7",
          f"filter.min_norm_ramp={2 * STEPS}"]
TINY = ["--preset", "cpu", "--envs", "12", "--steps", str(3 * STEPS), "--no-progress",
        "--eval-episodes", "0", *LAMBDA, "ppo.updates_per_chunk=1"]


def test_tiny_training_prices_the_correction_on_schedule(tmp_path):
    """Three chunks of one update: every update prices ||Delta||^2 at lambda(t) of its own
    start, from the first on, and the logged curriculum/min_norm_weight is lambda after it.
    The clock is curriculum state, so --resume restores it with the rest of the training
    state (test_checkpoint.test_resume_continues_exactly), and the export's meta carries
    it to --init-from (test_a_warm_start_goes_on_along_the_schedule)."""
    out = cli.main(["--root", str(tmp_path), "--run", "lam", *TINY], task_name="g1-residual")
    assert len(out["history"]) == 3
    rows = read_rows(tmp_path / "lam" / "train" / METRICS_FILE)
    assert [r["chunk"] for r in rows] == [1, 2, 3]
    get = lambda key: np.array([np.ravel(r[key])[0] for r in rows])
    np.testing.assert_allclose(get("curriculum/min_norm_env_steps"), [432, 864, 1296])
    np.testing.assert_allclose(get("curriculum/min_norm_weight"), [0.4, 0.7, 0.7], rtol=1e-6)
    # the lambda each update charged: the per-step mean of -lambda ||Delta||^2 over that of
    # ||Delta||^2 (one lambda a rollout)
    charged = -get("env/filter/rew_min_norm") / get("env/filter/delta_sq")
    np.testing.assert_allclose(charged, [0.1, 0.4, 0.7], rtol=1e-4)
    meta = checkpoint.read_meta(tmp_path / "lam" / "policies" / "s0")
    assert meta["curriculum"][T.LAMBDA_CLOCK] == 1296.0
    assert meta["hparams"]["filter"]["min_norm_ramp"] == 864.0
