"""ResSafe on the G1 (task g1-residual; g1-dh shares the code): the filter around the
G1 env in a batch, Table 4's reward terms, the paper's push curriculum, bad input, and
a tiny `train_g1` run whose export `evaluate` loads, around its own and other references.

MJX compiles are slow on a CPU: one jitted batched step serves the stepping tests, and
one tiny training run (module fixture) the end-to-end ones. The reference is the
committed single-motion Baseline (experiments/reference/baseline-m0).
"""

from __future__ import annotations

import importlib.util
import json
import shutil
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ressafe_jax import cli, tasks
from ressafe_jax.cli import evaluate, sweep
from ressafe_jax.config import ConfigError
from ressafe_jax.envs.base import innermost
from ressafe_jax.envs.wrappers import wrap_for_training
from ressafe_jax.evaluation.g1 import by_split
from ressafe_jax.ppo import checkpoint
from ressafe_jax.robot.rotations import quat_to_mat
from ressafe_jax.tasks import g1_filter as T
from ressafe_jax.workflows.evaluate import FILTER_KINDS

REFERENCE = T.DEFAULT_REFERENCE
NUM_ENVS = 4


@pytest.fixture(scope="module")
def setup():
    return T.filter_setup([REFERENCE], [])


@pytest.fixture(scope="module")
def stack(setup):
    """A residual around the G1 env under the trainer's wrappers, 5-step time limit."""
    params = {"env": {"payload_max_mass": 3.0, "motion_id": 0.0},
              "filter": {**T.RESIDUAL_WEIGHTS}, "curriculum": {"push_vmax": 0.0}}
    env = T.make_filter("residual", setup, params, "safety")
    wrapped = wrap_for_training(env, episode_length=5)
    return env, wrapped, jax.jit(wrapped.reset), jax.jit(wrapped.step)


def test_residual_steps_resets_and_auto_resets_the_g1_in_a_batch(stack):
    env, wrapped, reset, step = stack
    state = reset(jax.random.split(jax.random.PRNGKey(0), NUM_ENVS))
    assert state.obs["actor"].shape == (NUM_ENVS, 122)  # Table 6
    assert state.obs["critic"].shape == (NUM_ENVS, 691)  # Table 5
    assert env.action_size == 29
    frames = [np.asarray(innermost(state).info["frame"])]
    dones = []
    for _ in range(6):
        state = step(state, jnp.zeros((NUM_ENVS, 29)))
        frames.append(np.asarray(innermost(state).info["frame"]))
        dones.append(np.asarray(state.done))
    # The 5-step time limit truncates every episode (a zero residual: the Baseline,
    # which does not fall within 5 steps), then the auto-reset draws fresh starts.
    np.testing.assert_array_equal(dones[4], 1.0)
    assert np.asarray(state.info["steps"]).max() == 1
    assert not np.array_equal(frames[5], frames[4] + 1)  # new episodes, new start frames
    # The filter's own state lives apart from the base env's.
    assert {"ref_index", "a_ref", "u", "last_applied"} <= set(state.info)
    assert "a_ref" not in innermost(state).info
    # The clip loops: frames stay inside it and never time the episode out.
    assert np.all(np.stack(frames) < int(env.env.motion_length[0]) - 1)
    assert float(np.asarray(state.info["time_out"]).max()) == 0.0


def test_dh_steps_the_g1_in_a_batch(setup):
    """The hyperplane filter around the G1: state-only actor, (a, b) for 29 dims,
    applied actions in the box, the reference's action left alone by a hyperplane
    that allows it, and "mixed" inputs in training (uniform ones with the traced
    probability random_input_prob, a_ref otherwise)."""
    assert T.DH_INPUT_MODE == "mixed" and T.DH_PLANE == "box"
    params = {"env": {"payload_max_mass": 3.0, "motion_id": 0.0},
              "filter": {**T.DH_WEIGHTS, "random_input_prob": 1.0},
              "curriculum": {"push_vmax": 0.0}}
    env = T.make_filter("dh", setup, params, "safety")
    assert env.input_mode == "mixed" and env.plane == "box"
    assert env.action_size == 30 and env.action_bounds[0].shape == (30,)
    wrapped = wrap_for_training(env, episode_length=5)
    state = jax.jit(wrapped.reset)(jax.random.split(jax.random.PRNGKey(1), NUM_ENVS))
    assert state.obs["actor"].shape == (NUM_ENVS, 93)  # (a(x), b(x)): the state only
    assert state.obs["critic"].shape == (NUM_ENVS, 691)
    u = np.asarray(state.info["u"])
    assert not np.any(np.all(np.isclose(u, np.asarray(state.info["a_ref"])), -1))  # random
    never = T.make_filter("dh", setup, {**params, "filter": {**T.DH_WEIGHTS,
                                                             "random_input_prob": 0.0}},
                          "safety")
    state0 = jax.jit(wrap_for_training(never, episode_length=5).reset)(
        jax.random.split(jax.random.PRNGKey(1), NUM_ENVS))
    np.testing.assert_allclose(state0.info["u"], state0.info["a_ref"])  # a_ref only
    # a = 0, b = -1: every input allowed, the applied action is the input.
    allow = jnp.zeros((NUM_ENVS, 30)).at[:, -1].set(-1.0)
    nxt = jax.jit(wrapped.step)(state, allow)
    np.testing.assert_allclose(nxt.info["last_applied"], u, atol=1e-5)
    assert np.asarray(nxt.metrics["filter/delta_norm"]).max() < 1e-4
    low, high = env.base_low, env.base_high
    assert np.all((np.asarray(nxt.info["last_applied"]) >= low - 1e-5)
                  & (np.asarray(nxt.info["last_applied"]) <= high + 1e-5))


def test_anchored_dh_on_the_g1_probes_near_a_ref_and_is_recorded(setup):
    """--dh-plane anchored: "local" training inputs within --dh-radius of a_ref, a plane
    with b = 0.5 moves a_ref by 0.5 * radius, the evaluation filter projects a_ref, and
    the task records the plane in its meta (evaluate and render rebuild it from there)."""
    radius = 0.4
    params = {"env": {"payload_max_mass": 3.0, "motion_id": 0.0},
              "filter": {**T.DH_WEIGHTS, "random_input_prob": 1.0},
              "curriculum": {"push_vmax": 0.0}}
    dh = {"plane": "anchored", "radius": radius}
    env = T.make_filter("dh", setup, params, "safety", dh=dh)
    assert env.input_mode == "local" and env.plane == "anchored" and env.radius == radius
    assert T.make_filter("dh", setup, params, "safety", True, dh).input_mode == "reference"
    wrapped = wrap_for_training(env, episode_length=5)
    state = jax.jit(wrapped.reset)(jax.random.split(jax.random.PRNGKey(1), NUM_ENVS))
    gap = np.abs(np.asarray(state.info["u"]) - np.asarray(state.info["a_ref"]))
    assert gap.max() <= radius + 1e-5 and gap.mean() > 0.1 * radius
    direction = jax.random.normal(jax.random.PRNGKey(2), (NUM_ENVS, 29))
    direction = 0.5 * direction / jnp.abs(direction).max(-1, keepdims=True)
    push = jnp.concatenate([direction, jnp.full((NUM_ENVS, 1), 0.5)], -1)
    move = jax.vmap(env.filter_action)(push, state.info["a_ref"], state.info["a_ref"])
    np.testing.assert_allclose(np.linalg.norm(move - state.info["a_ref"], axis=-1),
                               0.5 * radius, rtol=1e-3)
    task = tasks.make("g1-dh", dh_plane="anchored", dh_radius=radius)
    assert task.meta["dh"] == dh
    assert tasks.make("g1-residual").meta["dh"] is None
    for bad, message in (({"dh_radius": 0.0}, "--dh-radius"),
                         ({"dh_plane": "tilted"}, "--dh-plane"),
                         ({"actor_obs": "eyes"}, "--actor-obs"),
                         ({"dh_plan": "box"}, "dh_plan: not an option of task g1-dh")):
        with pytest.raises(ConfigError, match=message):
            tasks.make("g1-dh", **bad)


def test_every_reward_table_term_equals_its_formula(stack):
    """On env 0 of the batched step (the stepping tests' program)."""
    env, _, reset, step = stack
    state = reset(jax.random.split(jax.random.PRNGKey(3), NUM_ENVS))
    delta = 0.2 * jnp.sin(jnp.arange(29.0))
    nxt = step(state, jnp.broadcast_to(delta, (NUM_ENVS, 29)))
    assert not np.asarray(nxt.done).any()  # no auto-reset replaced the stepped state
    pick = lambda tree: jax.tree_util.tree_map(lambda x: x[0], tree)
    state, nxt = pick(state), pick(nxt)
    base = innermost(nxt).data
    a_ref, applied = state.info["a_ref"], nxt.info["last_applied"]
    low, high = env.base_low, env.base_high
    np.testing.assert_allclose(applied, jnp.clip(a_ref + delta, low, high), atol=1e-6)
    v_xy = (base.qvel[:3] @ quat_to_mat(base.qpos[3:7]))[:2]  # base frame
    omega = base.qvel[3:6]
    fell = float(nxt.info["unsafe"])
    expected = {
        "alive": 1.6,
        "base_lin_vel": 2.5 * np.exp(-np.sum(np.square(v_xy)) / 0.3 ** 2),
        "base_ang_vel": 4.0 * np.exp(-np.sum(np.square(omega)) / 1.2 ** 2),
        "termination": -60.0 * fell,
        "min_norm": -0.07 * np.sum(np.square(applied - a_ref)),
        "smoothness": -0.01 * np.sum(np.square(applied)),  # a_{t-1} = 0 at reset
    }
    for name, value in expected.items():
        np.testing.assert_allclose(nxt.metrics[f"filter/rew_{name}"], value, rtol=1e-4,
                                   atol=1e-6, err_msg=name)
    np.testing.assert_allclose(nxt.reward, sum(expected.values()), rtol=1e-4)
    assert float(expected["min_norm"]) < 0  # the correction really is charged
    # The motion-relative kernels (weight 0 in the paper's preset): the same velocities
    # against the reference motion's own, each in its own base frame.
    inner_info = innermost(nxt).info
    ref_q, ref_v = inner_info["tracking"]["ref_qpos"], inner_info["tracking"]["ref_qvel"]
    ref_v_xy = (ref_v[:3] @ quat_to_mat(ref_q[3:7]))[:2]
    kernels = inner_info["safety_terms"]
    np.testing.assert_allclose(
        kernels["base_lin_vel_motion"],
        np.exp(-np.sum(np.square(v_xy - ref_v_xy)) / 0.3 ** 2), rtol=1e-4)
    np.testing.assert_allclose(
        kernels["base_ang_vel_motion"],
        np.exp(-np.sum(np.square(omega - ref_v[3:6])) / 1.2 ** 2), rtol=1e-4)
    assert float(nxt.metrics["filter/rew_base_lin_vel_motion"]) == 0.0


def test_push_curriculum_follows_the_papers_rule():
    """+0.01 m/s above a mean episode length of 300 steps, -0.01 below 250, within
    [0, 0.5]; unchanged when no episode finished."""
    task = tasks.make("g1-residual")
    update = lambda v, length, n=10.0: float(task.curriculum.update(
        {"push_vmax": jnp.asarray(v)}, {}, {"episodes": jnp.asarray(n), "terminations":
                                            jnp.asarray(0.0),
                                            "episode_length": jnp.asarray(length)})["push_vmax"])
    assert task.curriculum_init == {"push_vmax": 0.0}
    assert update(0.0, 301.0) == pytest.approx(0.01)
    assert update(0.2, 280.0) == pytest.approx(0.2)
    assert update(0.2, 249.0) == pytest.approx(0.19)
    assert update(0.0, 100.0) == 0.0 and update(0.5, 900.0) == pytest.approx(0.5)
    assert update(0.2, 0.0, n=0.0) == pytest.approx(0.2)
    # Episodes can outlast 300 steps: the clip loops up to the 1000-step time limit.
    assert task.episode_length == 1000 and T.filter_setup([REFERENCE], [])["env_config"].loop


def test_tasks_are_built_from_code_and_env_names_mean_one_thing():
    """`tasks.make` builds a task from code as its command line does; a positional
    env.<traced param> sets every member's default, as `--grid env.<name>` sets one
    member's, and a static field keeps its dotted name."""
    task = tasks.make("g1-residual", reference=(REFERENCE,), ppo={"num_envs": 12},
                      env=["payload_max_mass=1.5", "randomization.payload_prob=0.5"],
                      filter={"min_norm_weight": 0.3})
    assert task.ppo.num_envs == 12 and task.hparams["filter"]["min_norm_weight"] == 0.3
    assert task.hparams["env"]["payload_max_mass"] == 1.5
    assert task.hparams["env"]["payload_prob"] == 0.5  # the static share is its default
    assert task.meta["filter_env_overrides"] == ["randomization.payload_prob=0.5"]
    for env, message in ((["payload_max_mass=-1"], "env.payload_max_mass: must be >= 0"),
                         (["push_vmax=0.3"], "env.push_vmax: a traced param this task"),
                         (["bogus=1"], "bogus")):
        with pytest.raises(ConfigError, match=message):
            tasks.make("g1-residual", env=env)


def test_full_state_actor_reads_the_critics_691_dims():
    task = tasks.make("g1-residual", actor_obs="critic")
    env = task.env_fn({**{k: v for k, v in task.hparams.items()},
                       "curriculum": task.curriculum_init})
    assert env.observation_size["actor"] == env.observation_size["critic"] == (691,)


# --- bad input ----------------------------------------------------------------------------

def test_bad_input_names_the_field(tmp_path):
    root = ["--root", str(tmp_path), "--no-progress"]
    with pytest.raises(FileNotFoundError, match="nowhere"):
        cli.main(["--reference", str(tmp_path / "nowhere"), *root], task_name="g1-residual")
    with pytest.raises(ConfigError, match="filter.min_norm_weight"):
        cli.main([*root, "filter.min_norm_weight=-1"], task_name="g1-residual")
    with pytest.raises(ConfigError, match="filter.min_norm_weight"):
        cli.main([*root, "filter.min_norm_weight=nan"], task_name="g1-residual")
    with pytest.raises(ConfigError, match="unknown task 'g1-nope'"):
        cli.main(["--task", "g1-nope", *root])
    with pytest.raises(ConfigError, match="--envs"):
        cli.main(["--envs", "0", *root], task_name="g1-residual")
    with pytest.raises(ConfigError, match="--time-limit"):
        cli.main(["--time-limit", "nan", *root], task_name="g1-residual")
    with pytest.raises(ConfigError, match="--eval-conditions: pushes"):
        cli.main(["--eval-conditions", "payload,pushes", *root], task_name="g1-residual")
    assert T.FilterOptions(eval_conditions="payload, no_payload").conditions == (
        "payload", "no_payload")
    # A reference whose network reads another observation size is refused.
    bad = tmp_path / "bad-reference"
    shutil.copytree(REFERENCE, bad)
    policy, meta, step = checkpoint.restore_policy(bad)
    shutil.rmtree(bad / "checkpoints")
    checkpoint.save_policy(bad, step, policy, {**meta, "obs_size": {"actor": [100],
                                                                     "critic": [701]}})
    with pytest.raises(ConfigError, match="actor observations of size"):
        cli.main(["--reference", str(bad), *root], task_name="g1-residual")
    with pytest.raises(ConfigError, match="share observations"):  # a mixed list
        T.filter_setup([REFERENCE, str(bad)], [])
    # Two references that track different motion sets cannot share a filter.
    with pytest.raises(ConfigError, match="motion"):
        T.filter_setup([REFERENCE, "experiments/reference/general/s0-141.6M"], [])
    assert not any(tmp_path.glob("default*"))  # failed starts leave no run folder


# --- end to end ----------------------------------------------------------------------------

# One PPO update of 12 envs: the shape of every tiny G1 training here, so that the grid
# test's member and this run are one program shape apart (the members axis) and the
# module compiles the single-member trainer once. (Its override last: more may follow.)
TINY = ["--preset", "cpu", "--envs", "12", "--steps", "432", "--no-progress",
        "ppo.updates_per_chunk=1"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("g1")
    out = cli.main([*TINY, "--eval-episodes", "2", "--root", str(root), "--run", "tiny"],
                   task_name="g1-residual")
    return root / "tiny", out


def test_train_g1_exports_the_residual_and_its_results(trained):
    run, out = trained
    policy = run / "policies" / "s0"
    meta = checkpoint.read_meta(policy)
    assert meta["kind"] == "g1-residual" and meta["obs_size"]["actor"] == [122]
    ref = meta["task_meta"]["references"][0]
    assert ref["path"] == REFERENCE and ref["step"] == 37
    assert ref["total_env_steps"] == pytest.approx(151.6e6, rel=1e-3)
    assert meta["hparams"]["filter"]["min_norm_weight"] == pytest.approx(0.07)
    assert "push_vmax" in meta["curriculum"]
    assert checkpoint.latest_step(policy / "learner") == meta["chunk"]
    rows = json.loads((run / "results.json").read_text())["rows"]
    assert [r["label"] for r in rows] == ["s0 + baseline-m0@37", "baseline-m0@37 alone"]
    for r in rows:
        assert r["payload"]["episodes"] == 2 and np.isfinite(r["payload"]["e_pos_l_mm_mean"])
    assert rows[1]["payload"]["delta_norm_mean"] == 0.0  # the reference alone
    assert rows[0]["no_payload"]["payload_mass_mean_kg"] == 0.0
    # Pushes at the curriculum's cap are conditions of their own, with and without
    # payload: the same episodes, kicked (the Baseline alone is moved by them).
    assert all(set(evaluate.CONDITIONS) <= set(r) for r in rows)
    assert rows[0]["push_no_payload"]["payload_mass_mean_kg"] == 0.0
    assert rows[0]["push_payload"]["payload_mass_mean_kg"] == pytest.approx(
        rows[0]["payload"]["payload_mass_mean_kg"])
    alone = rows[1]
    assert alone["push_no_payload"]["e_pos_l_mm_mean"] != pytest.approx(
        alone["no_payload"]["e_pos_l_mm_mean"], rel=1e-3)
    assert "falls pushed, w/o payload (%)" in (run / "results.md").read_text()
    # The pushed conditions bin the episodes alive at the kick (4 s) by the kick: the
    # Baseline alone stands to it unloaded; the unpushed conditions have no kick table.
    kicked = np.array(alone["push_no_payload"]["by_kick"]["episodes"]).sum()
    assert 1 <= kicked <= 2 and not any("by_kick" in r["no_payload"] for r in rows)
    # Every condition with falls says which fall tests fired at them, each fall one or more.
    fallen = [r[c] for r in rows for c in evaluate.CONDITIONS if r[c]["fall_rate_pct"] > 0]
    assert fallen, [(r["label"], c, r[c]["fall_rate_pct"]) for r in rows for c in r
                    if c in evaluate.CONDITIONS]
    for result in fallen:
        causes = result["fall_causes_pct"]
        assert {"height", "tilt", "anchor", "contact", "nan"} <= set(causes)
        assert sum(causes.values()) >= 100.0 - 1e-6
    assert (run / "training.png").exists() and (run / "results.md").exists()
    assert list((run / "train").glob("events.out.tfevents*"))
    # A resume with another config is refused, naming the field.
    with pytest.raises(ConfigError, match="min_norm_weight"):
        cli.main(["--root", str(run.parent), "--run", "tiny", "--resume", *TINY,
                  "filter.min_norm_weight=0.5"], task_name="g1-residual")


def test_evaluate_loads_the_residual_with_its_own_and_other_references(trained):
    run, out = trained
    # --push-cap 0: the push conditions kick with 0 m/s, i.e. they are the others.
    rows = evaluate.main([str(run / "policies" / "s0"), "--episodes", "2", "--seed", "12345",
                          "--with-reference", "--reference", REFERENCE, f"{REFERENCE}@37",
                          "--push-cap", "0"])
    own = {r["label"]: r for r in out["rows"]}
    # Around two copies of its reference: two rows each, both training's evaluation (the
    # same keys; another batch shape reassociates float sums, and 350 steps of a robot
    # under a payload amplify that: the same falls, E_pos-l within 5 %). The push
    # conditions at 0 m/s are the others in the same program: within 0.1 %.
    labels = [r["label"] for r in rows]
    assert labels == ["s0 + baseline-m0@37"] * 2 + ["baseline-m0@37 alone"] * 2
    for r in rows:
        ref = own[r["label"]]
        for cond in ("payload", "no_payload"):
            assert r[cond]["fall_rate_pct"] == pytest.approx(ref[cond]["fall_rate_pct"])
            assert r[cond]["e_pos_l_mm_mean"] == pytest.approx(ref[cond]["e_pos_l_mm_mean"],
                                                               rel=5e-2)
            pushed = r[f"push_{cond}"]
            assert pushed["fall_rate_pct"] == pytest.approx(r[cond]["fall_rate_pct"])
            assert pushed["e_pos_l_mm_mean"] == pytest.approx(r[cond]["e_pos_l_mm_mean"],
                                                              rel=1e-3)
    with pytest.raises(ConfigError, match="--conditions: pushed"):
        evaluate.main([str(run / "policies" / "s0"), "--conditions", "payload,pushed"])


def test_sweep_grid_member_matches_the_member_trained_alone(trained, tmp_path):
    """`python -m ressafe_jax.sweep` on g1-residual: a 2-point lambda grid trains as one
    program, and its lambda = 0.07 member gives what `trained` (the same run alone, at the
    default 0.07) gives; the lambda = 1 member is another run, charged at its own lambda."""
    _, alone = trained
    grid = sweep.main(["--task", "g1-residual", "--grid", "filter.min_norm_weight=0.07,1",
                       "--seeds", "0", "--root", str(tmp_path), "--run", "grid",
                       "--eval-episodes", "0", *TINY])
    assert [m.label for m in grid["members"]] == ["min_norm_weight=0.07-s0",
                                                  "min_norm_weight=1-s0"]
    saved = json.loads((tmp_path / "grid" / "results.json").read_text())
    assert saved["grid"] == {"filter.min_norm_weight": [0.07, 1.0]}
    # The next link of a long grid (`--init-from` this folder): every member finds its
    # own label's learner export.
    from ressafe_jax import pipeline
    links = pipeline.resolve_init(grid["members"], tmp_path / "grid", [])
    assert links == tuple(tmp_path / "grid" / "policies" / m.label / "learner"
                          for m in grid["members"])
    assert all(checkpoint.latest_step(path) is not None for path in links)
    last, alone_last = grid["history"][-1], alone["history"][-1]
    for key in ("reward/mean", "loss/value", "env/filter/rew_min_norm"):
        np.testing.assert_allclose(last[key][0], alone_last[key][0], rtol=1e-4, atol=1e-6,
                                   err_msg=key)
    member = jax.tree_util.tree_map(lambda x: x[0], grid["state"].params)
    single = jax.tree_util.tree_map(lambda x: x[0], alone["state"].params)
    # One update is 60 Adam steps, and Adam scales each coordinate's step by its own
    # gradient's size, so float noise (the members axis changes the batch shapes) moves
    # a few coordinates whose gradient is near 0 by a good part of the learning rate
    # (1e-3): all but 1 in 10,000 agree to 0.1 %, every one to the learning rate.
    flat = lambda tree: np.concatenate([np.ravel(x) for x in jax.tree_util.tree_leaves(tree)])
    a, b = flat(member), flat(single)
    close = np.isclose(a, b, rtol=1e-3, atol=1e-5)
    assert close.mean() >= 0.9999, f"{(~close).sum()} of {close.size} parameters differ"
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-3)
    # Each member is charged lambda ||Delta||^2 at its own lambda (the per-step mean of
    # -lambda ||Delta||^2 over the mean of ||Delta||^2).
    delta_sq = np.asarray(last["env/filter/delta_sq"])
    np.testing.assert_allclose(-np.asarray(last["env/filter/rew_min_norm"]) / delta_sq,
                               [0.07, 1.0], rtol=1e-4)


def test_committed_table1_filters_share_one_budget():
    """Table 1's ResSafe and DH rows (experiments/ressafe) trained the same env steps around
    the same Baseline; the DH is the anchored plane, with 1000 evaluation episodes per
    condition, and its committed export is complete (checksummed, committed step)."""
    root = Path("experiments/ressafe")
    load = lambda p: json.loads((root / p).read_text())
    residual = load("residual-gpu-53M/results.json")
    exported = load("dh-anchored-gpu-53M/results.json")
    evaluated = load("dh-anchored-gpu-53M/h100-run-a/results.json")
    for run in (exported, evaluated):
        assert run["summary"]["env_steps"] == residual["summary"]["env_steps"]
        assert run["config"]["task"] == "g1-dh"
        assert run["config"]["task_meta"]["dh"]["plane"] == "anchored"
        assert (run["config"]["task_meta"]["references"]
                == residual["config"]["task_meta"]["references"])
    assert evaluated["config"]["eval_episodes"] == 1000 and len(evaluated["rows"]) == 2
    export = root / "dh-anchored-gpu-53M"
    assert checkpoint.latest_step(export) == 24
    assert (export / "checkpoints" / "24" / "checksum").is_dir()


def test_committed_table1_seeds_share_one_budget_and_their_evaluation():
    """Table 1's three ResSafe seeds (experiments/ressafe): seeds 1 and 2 trained in one
    program to seed 0's exact env steps around the same Baseline; the committed
    evaluation holds every seed and the Baseline alone on 1000 episodes of each of the
    four conditions, and RESULTS.md's mean row is its mean."""
    root = Path("experiments/ressafe")
    seed0 = json.loads((root / "residual-gpu-53M/results.json").read_text())
    steps = seed0["summary"]["env_steps"][0]
    for seed in (1, 2):
        meta = checkpoint.read_meta(root / f"residual-gpu-53M-s{seed}")
        assert meta["total_env_steps"] == steps and meta["seed"] == seed
        assert [r["path"] for r in meta["task_meta"]["references"]] == [REFERENCE]
    rows = json.loads((root / "seeds-gpu-53M/evaluation.json").read_text())["rows"]
    assert [r["kind"] for r in rows] == ["g1-residual"] * 3 + ["g1-reference"]
    assert all(r[c]["episodes"] == 1000 for r in rows for c in evaluate.CONDITIONS)
    spread = lambda c: (lambda v: f"{np.mean(v):.1f} ± {np.std(v, ddof=1):.1f}")(
        [r[c]["fall_rate_pct"] for r in rows[:3]])
    table = Path("experiments/RESULTS.md").read_text()
    assert f"**{spread('payload')} / {spread('no_payload')} %**" in table


def test_committed_table2_seeds_hold_the_full_state_target():
    """Table 2's three full-state seeds, each at Table 1's env steps, the full-state actor
    (691 dims), around the same Baseline, evaluated together; every seed's loaded falls
    <= 1 % on 1000 episodes per condition, and RESULTS.md's mean row is their mean."""
    root = Path("experiments/ressafe")
    table1 = json.loads((root / "residual-gpu-53M/results.json").read_text())
    exports = ["residual-gpu-53M-full-state", "residual-gpu-53M-full-state-s1",
               "residual-gpu-53M-full-state-s2"]
    for seed, export in enumerate(exports):
        meta = checkpoint.read_meta(root / export)
        assert meta["total_env_steps"] == table1["summary"]["env_steps"][0]
        assert meta["seed"] == seed and meta["task_meta"]["actor_obs"] == "critic"
        assert [r["path"] for r in meta["task_meta"]["references"]] == [REFERENCE]
    data = json.loads((root / "seeds-gpu-53M-full-state/evaluation.json").read_text())
    rows = data["rows"]
    assert [r["policy"] for r in rows[:3]] == [f"experiments/ressafe/{e}" for e in exports]
    assert [r["kind"] for r in rows] == ["g1-residual"] * 3 + ["g1-reference"]
    assert all(r[c]["episodes"] == 1000 for r in rows for c in evaluate.CONDITIONS)
    falls = [r["payload"]["fall_rate_pct"] for r in rows[:3]]
    assert max(falls) <= 1.0
    table = Path("experiments/RESULTS.md").read_text()
    assert f"**{np.mean(falls):.1f} ± {np.std(falls, ddof=1):.1f} %**" in table


def test_committed_pareto_sweep_is_its_readme_table_and_its_default_is_not_adopted():
    """experiments/ressafe/pareto-gpu-25M: 8 members at 25.4 M env steps, 2 seeds per
    final lambda, 1000 episodes per condition; each seed's falls in the folder README's
    table; the rule's pick, made again from the rows, is lambda1 = 1 and not adoptable."""
    from ressafe_jax.workflows import sweep as sweeps

    run = Path("experiments/ressafe/pareto-gpu-25M")
    data = json.loads((run / "results.json").read_text())
    assert data["summary"]["total_env_steps"] == [25436160.0] * 8
    members = [r for r in data["rows"] if r.get("member")]
    assert len(members) == 8 and {r["seed"] for r in members} == {0, 1}
    assert all(r[c]["episodes"] == 1000 for r in data["rows"] for c in evaluate.CONDITIONS)
    readme = (run.parent / "README.md").read_text()
    for r in members:
        cell = lambda key: " / ".join(f"{r[c][key]:.1f}" for c in ("payload", "no_payload"))
        assert (f"| {r['min_norm_final']:g}, s{r['seed']} | {cell('e_pos_l_mm_mean')} mm | "
                f"{cell('fall_rate_pct')} % |") in readme, r["member"]
    default = sweeps.seed_summary(data["rows"])["default"]
    assert default["point"] == "min_norm_final=1" and default["does_no_harm"]
    assert not default["adoptable"] and "payload_falls_le_5pct" in default["missed"]
    assert "Default: **min_norm_final=1**" in (run / "points.md").read_text()


def test_committed_calm_price_run_is_its_readme_table():
    """experiments/ressafe/calm-price-gpu-53M: two seeds at Table 1's env steps under the
    calm price without a cap (its config has no calm_price_cap: 78b68e5's plain quadratic),
    1000 episodes per condition; each seed's falls in the folder README's table, and the
    unloaded falls that the README calls a failure."""
    run = Path("experiments/ressafe/calm-price-gpu-53M")
    data = json.loads((run / "results.json").read_text())
    table1 = json.loads(Path("experiments/ressafe/residual-gpu-53M/results.json").read_text())
    assert data["summary"]["total_env_steps"] == table1["summary"]["env_steps"] * 2
    weights = data["config"]["hparams"]["filter"]
    assert weights["min_norm_calm_weight"] == 3.0 and weights["calm_terms_scale"] == 0.0
    assert "calm_price_cap" not in weights
    assert data["config"]["hparams"]["env"]["payload_prob"] == 0.75
    assert all(r[c]["episodes"] == 1000 for r in data["rows"] for c in evaluate.CONDITIONS)
    readme = (run.parent / "README.md").read_text()
    for r in (r for r in data["rows"] if r.get("member")):
        falls = lambda a, b: f"{r[a]['fall_rate_pct']:.1f} / **{r[b]['fall_rate_pct']:.1f}** %"
        assert f"| s{r['seed']} | " in readme and falls("payload", "no_payload") in readme
        assert r["no_payload"]["fall_rate_pct"] > 90.0


def _pull_cells(r: dict) -> tuple[str, ...]:
    """A calm-pull row's cells as the folder README writes them (falls, pushed, ‖Δ‖, ratio)."""
    pct = lambda c: f"{r[c]['fall_rate_pct']:.1f}"
    delta = lambda c: f"{r[c]['delta_norm_mean']:.2f}"
    ratio = r["no_payload"]["delta_norm_mean"] / r["payload"]["delta_norm_mean"]
    return (f"{pct('payload')} / {pct('no_payload')} %",
            f"{pct('push_payload')} / {pct('push_no_payload')} %",
            f"{delta('payload')} / {delta('no_payload')} | {ratio:.2f} |")


def test_committed_calm_pull_run_is_its_readme_table():
    """experiments/ressafe/calm-pull-gpu-53M: the pull on the paper's reward, 75 % of the
    episodes loaded, every member at Table 1's 53.1 M env steps over two chained links;
    weight 0.3 at seeds 0-2 evaluated together (1000 episodes per condition beside the
    Baseline alone), weight 3 at seed 0 in its link's own evaluation: each row in the folder
    README's table, and the claims of its reading (no unloaded fall, the correction off
    unloaded, the milder pushes that Table 1's ResSafe halves and the pull does not)."""
    run = Path("experiments/ressafe/calm-pull-gpu-53M")
    read = lambda name: json.loads((run / name).read_text())
    for name, grid in (("link1-config.json", [0.3, 3.0]), ("link2-config.json", [0.3, 3.0]),
                       ("seeds-link1-config.json", [0.3]), ("seeds-link2-config.json", [0.3])):
        config = read(name)
        assert config["grid"] == {"filter.calm_pull_weight": grid}
        weights = config["hparams"]["filter"]
        assert weights["min_norm_weight"] == 0.07 and weights["min_norm_calm_weight"] == 0.0
        assert weights["calm_terms_scale"] == 1.0 and weights["term/base_ang_vel"] == 4.0
        assert config["hparams"]["env"]["payload_prob"] == 0.75
    assert [m["seed"] for m in read("seeds-link1-config.json")["members"]] == [1, 2]
    for name in ("link2-results.json", "seeds-link2-results.json"):
        assert read(name)["summary"]["total_env_steps"] == [53084160.0, 53084160.0]
    readme = " ".join((run.parent / "README.md").read_text().split())
    evaluation = read("evaluation.json")
    assert evaluation["seed"] == 12345 and evaluation["conditions"] == list(evaluate.CONDITIONS)
    rows = {r["label"].split(" + ")[0]: r for r in evaluation["rows"]}
    rows["calm_pull_weight=3-s0"] = next(r for r in read("link2-results.json")["rows"]
                                         if r["label"].startswith("calm_pull_weight=3-s0"))
    for label, r in rows.items():
        assert all(r[c]["episodes"] == 1000 for c in evaluate.CONDITIONS)
        if label.endswith("alone"):
            continue
        weight, seed = label.removeprefix("calm_pull_weight=").split("-")
        line = next(x for x in readme.split("| pull ")[1:] if x.startswith(f"{weight}, {seed}"))
        assert all(cell in line.replace("*", "") for cell in _pull_cells(r)), label
        unloaded = r["no_payload"]
        assert unloaded["fall_rate_pct"] < 0.15 and unloaded["intervention_pct"] < 0.11
        assert r["no_payload"]["delta_norm_mean"] < 0.5 * r["payload"]["delta_norm_mean"]
    alone = rows["baseline-m0@37 alone"]
    assert (alone["payload"]["fall_rate_pct"], alone["no_payload"]["fall_rate_pct"]) == \
        pytest.approx((89.9, 0.3), abs=0.05)
    # The committed export on other episodes, on the CPU: the README's numbers and reading.
    cpu = read("evaluation-cpu-seed777.json")
    assert cpu["seed"] == 777 and cpu["device"] == "cpu:cpu"
    assert cpu["argv"][0] == str(run / "pull0.3-s0")
    pull = next(r for r in cpu["rows"] if r["label"].startswith("calm_pull_weight=0.3-s0"))
    assert all(pull[c]["episodes"] == 200 for c in evaluate.CONDITIONS)
    falls = f"{pull['payload']['fall_rate_pct']:.1f} / {pull['no_payload']['fall_rate_pct']:.1f} %"
    assert f"--seed 777`, 12 min 55 s): {falls} falls with / without" in readme
    assert pull["no_payload"]["intervention_pct"] < 0.1
    assert pull["no_payload"]["delta_norm_mean"] < 0.5 * pull["payload"]["delta_norm_mean"]
    # Pushes at 0.25 m/s: Table 1's seeds halve the unloaded falls, the pulled seeds do not.
    push = read("push-cap-0.25.json")
    assert push["push_cap"] == 0.25 and push["seed"] == 12345
    pushed = lambda prefix: [r["push_no_payload"]["fall_rate_pct"] for r in push["rows"]
                             if r["label"].startswith(prefix)]
    # two evaluate groups (the trainings differ in env config), the Baseline beside each
    alone_pull, alone_table1 = pushed("baseline-m0@37 alone")
    assert max(pushed("calm_pull_weight=0.3")) > 0.8 * alone_pull
    assert all(x < 0.6 * alone_table1 for x in pushed("s")) and len(pushed("s")) == 3
    falls = ", ".join(f"{x:.1f}" for x in pushed("s"))
    assert f"({falls} % against the Baseline's {alone_table1:.1f} %)" in readme


@pytest.mark.parametrize("folder, link, steps, table, other, other_episodes", [
    ("calm-pull-gpu-71M", "link3", 70778880, "71 M", "evaluation-seed777.json", 1000),
    ("calm-pull-gpu-84M", "link4", 84049920, "84 M", "evaluation-cpu-seed777.json", 200)])
def test_committed_calm_pull_link_is_its_readme_table(folder, link, steps, table, other,
                                                      other_episodes):
    """experiments/ressafe/calm-pull-gpu-71M and -84M: the three weight-0.3 seeds, each
    warm-started from its own learner of the link before (one vmapped link), at 70.8 and
    84.0 M env steps; on the standard episodes (seed 12345, all conditions) each row is the
    README's, and the reading holds on both episode sets: no new unloaded fall (<= the
    Baseline's + 0.5 points), the correction off unloaded (on in < 0.25 % of the steps,
    ratio < 0.25)."""
    run = Path("experiments/ressafe") / folder
    read = lambda name: json.loads((run / name).read_text())
    config = read(f"{link}-config.json")
    assert config["grid"] == {"filter.calm_pull_weight": [0.3]}
    assert config["hparams"]["env"]["payload_prob"] == 0.75
    assert config["hparams"]["filter"]["min_norm_weight"] == 0.07
    assert [m["seed"] for m in config["members"]] == [0, 1, 2]
    assert [Path(p).parent.name for p in config["init"]] == ["s0", "s1", "s2"]
    assert read(f"{link}-results.json")["summary"]["total_env_steps"] == [float(steps)] * 3
    readme = " ".join((run.parent / "README.md").read_text().split())
    standard, other = read("evaluation.json"), read(other)
    assert standard["seed"] == 12345 and standard["conditions"] == list(evaluate.CONDITIONS)
    assert other["seed"] == 777 and other["conditions"] == ["payload", "no_payload"]
    for evaluation, episodes in ((standard, 1000), (other, other_episodes)):
        alone = next(r for r in evaluation["rows"] if r["label"].endswith(" alone"))
        for r in evaluation["rows"]:
            assert all(r[c]["episodes"] == episodes for c in evaluation["conditions"])
            if r is alone:
                continue
            assert r["total_env_steps"] == steps
            unloaded = r["no_payload"]
            assert unloaded["fall_rate_pct"] <= alone["no_payload"]["fall_rate_pct"] + 0.5
            assert unloaded["intervention_pct"] < 0.25
            assert unloaded["delta_norm_mean"] < 0.25 * r["payload"]["delta_norm_mean"]
    for r in standard["rows"]:
        if not r["label"].endswith(" alone"):
            seed = r["label"].split(" + ")[0].split("-")[-1]
            line = next(x for x in readme.split(f"| {table}, ")[1:] if x.startswith(f"{seed} |"))
            assert all(cell in line.replace("*", "") for cell in _pull_cells(r)), seed
    loaded = [r["payload"]["fall_rate_pct"] for r in other["rows"]
              if not r["label"].endswith(" alone")]
    assert ", ".join(f"{x:.1f}" for x in loaded) + " % loaded falls" in readme


def test_committed_push_cap_run_is_its_readme_table():
    """experiments/ressafe/push-cap-gpu-27M: meant as a push-only training, it set the traced
    share (0) beside the static share of 1, which episodes ignore (now refused), so both runs
    are the paper's formulation with every episode loaded, at 26.5 M env steps, the push
    curriculum short of its cap: its configs show it, each seed's row and the cap table are the
    README's, and the reading holds: the residual's share of the Baseline's pushed unloaded
    falls grows with the cap, from under 0.55 at 0.25 m/s to over 0.85 at 0.5."""
    run = Path("experiments/ressafe/push-cap-gpu-27M")
    read = lambda name: json.loads((run / name).read_text())
    readme = " ".join((run.parent / "README.md").read_text().split())
    ratios, pushed = {}, {}
    for actor, label in (("safety", "122 dims"), ("full-state", "full state")):
        config, results = read(f"{actor}-config.json"), read(f"{actor}-results.json")
        assert list(config["points"].values()) == [{"env.payload_prob": 0.0}]
        assert config["task_meta"]["env_config"]["randomization"]["payload_prob"] == 1.0
        assert config["task_meta"]["actor_obs"] == {"safety": "safety"}.get(actor, "critic")
        summary = results["summary"]
        assert summary["total_env_steps"] == [26542080.0] * 2
        assert max(summary["curriculum"]["push_vmax"]) < 0.35
        assert min(summary["final"]["env/payload_mass"]) > 8.0  # every episode loaded
        assert min(summary["final"]["env/filter/disturbed"]) == 1.0
        rows = {r["label"].split(" + ")[0]: r for r in results["rows"]}
        alone = rows.pop("baseline-m0@37 alone")
        for name, r in rows.items():
            assert all(r[c]["episodes"] == 1000 for c in evaluate.CONDITIONS)
            pair = lambda a, b, k="fall_rate_pct", d=1: f"{r[a][k]:.{d}f} / {r[b][k]:.{d}f}"
            cells = [pair("payload", "no_payload", "e_pos_l_mm_mean") + " mm",
                     pair("payload", "no_payload") + " %",
                     pair("push_payload", "push_no_payload") + " %",
                     pair("payload", "no_payload", "delta_norm_mean", 2)]
            line = f"| {label}, {name.split('-')[-1]} | " + " | ".join(cells) + " |"
            assert line in readme, line
            ratios[name] = {0.5: r["push_no_payload"]["fall_rate_pct"]
                            / alone["push_no_payload"]["fall_rate_pct"]}
            pushed[name] = {0.5: r["push_no_payload"]["fall_rate_pct"]}
    for cap in (0.25, 0.35, 0.42):
        evaluation = read(f"push-cap-{cap}.json")
        assert evaluation["push_cap"] == cap and evaluation["seed"] == 12345
        group = []  # each evaluate group's Baseline row follows its policies
        for r in evaluation["rows"]:
            falls = r["push_no_payload"]["fall_rate_pct"]
            assert r["push_no_payload"]["episodes"] == 1000
            if r["label"].endswith(" alone"):
                ratios.update({n: {**ratios[n], cap: pushed[n][cap] / falls} for n in group})
                group = []
                continue
            group.append(r["label"].split(" + ")[0])
            pushed[group[-1]][cap] = falls
    for name in ("push-only-s0", "push-only-s1"):
        by_cap = [ratios[name][c] for c in (0.25, 0.35, 0.42, 0.5)]
        assert by_cap == sorted(by_cap) and by_cap[0] < 0.55 and by_cap[-1] > 0.85, name
    cpu = read("evaluation-cpu-seed777.json")  # other episodes, the CPU: no help at the cap
    assert (cpu["seed"], cpu["device"], cpu["episodes"]) == (777, "cpu:cpu", 200)
    *seeds, alone = [r["push_no_payload"]["fall_rate_pct"] for r in cpu["rows"]]
    assert min(seeds) > 0.85 * alone
    assert f"{seeds[0]:.1f} / {seeds[1]:.1f} % against the Baseline's {alone:.1f} %" in readme
    # Table 1's seed 0 over the same caps, each beside its own Baseline alone
    table1 = {0.25: run.parent / "calm-pull-gpu-53M/push-cap-0.25.json",
              0.35: run / "table1-push-cap-0.35-cpu.json",
              0.42: run / "table1-push-cap-0.42-cpu.json",
              0.5: run.parent / "seeds-gpu-53M/evaluation.json"}
    lines = (run.parent / "README.md").read_text().splitlines()
    for cap, shown in ((0.25, "0.25 m/s"), (0.35, "0.35 m/s"), (0.42, "0.42 m/s"),
                       (0.5, "0.5 m/s (above)")):
        row = next(x for x in lines if x.startswith(f"| {shown} | "))
        evaluation = json.loads(table1[cap].read_text())
        assert evaluation["push_cap"] == cap and evaluation["seed"] == 12345
        falls = {r["label"].split(" + ")[0]: r["push_no_payload"]["fall_rate_pct"]
                 for r in evaluation["rows"]}  # the last Baseline row: Table 1's group's
        t1, alone = falls["s0"], falls["baseline-m0@37 alone"]
        assert f"| {t1:.1f} / {alone:.1f} % ({t1 / alone:.2f}) |" in row, row
        assert row.endswith(f"| {ratios['push-only-s0'][cap]:.2f} / "
                            f"{ratios['push-only-s1'][cap]:.2f} |"), row
        for prefix in ("push-only", "push-only-full")[:1 if cap in (0.35, 0.42) else 2]:
            s0, s1 = pushed[f"{prefix}-s0"][cap], pushed[f"{prefix}-s1"][cap]
            assert f"| {s0:.1f} / {s1:.1f} % |" in row, (row, prefix)


def test_lever_figure_draws_every_committed_formulation(tmp_path):
    """scripts/plot_levers.py: every formulation of its GROUPS found in the committed files
    (1-3 seeds each), the figure written, and the reading it shows: the calm pull's
    correction ratio under the 0.5 target on every seed, Table 1's above 0.9."""
    spec = importlib.util.spec_from_file_location("plot_levers", "scripts/plot_levers.py")
    levers = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(levers)
    levers.main(["--out", str(tmp_path / "levers.png")])
    assert (tmp_path / "levers.png").stat().st_size > 10_000
    ratios = {name: [levers.axes_of(r)[2] for r in levers.seed_rows(path, prefix)]
              for name, (path, prefix) in levers.GROUPS.items()}
    assert all(1 <= len(v) <= 3 for v in ratios.values())
    assert max(ratios["calm pull 0.3, 53 M"] + ratios["calm pull 0.3, 71 M"]
               + ratios["calm pull 0.3, 84 M"]
               + ratios["calm pull 0.3, full-state actor, 53 M"]) < 0.5
    assert len(ratios["calm pull 0.3, full-state actor, 53 M"]) == 3  # one file a seed
    assert 0.9 < min(ratios["paper (Table 1), 53 M"])


def test_minimal_task_is_the_committed_calm_pull_formulation():
    """g1-residual-minimal is a registry entry, not a copy: g1-residual with the calm pull's
    weight and payload share and the full-state actor, built to the traced hparams, env config
    and task meta that trained calm-pull-full-state-gpu-53M; `--actor-obs safety` gives
    calm-pull-gpu-53M's 122-dim one; a user's own override of either wins."""
    read = lambda path: json.loads(Path(path).read_text())
    full = read("experiments/ressafe/calm-pull-full-state-gpu-53M/s0-config.json")
    deployable = read("experiments/ressafe/calm-pull-gpu-53M/seeds-link1-config.json")
    for config, task in ((full, tasks.make("g1-residual-minimal")),
                         (deployable, tasks.make("g1-residual-minimal", actor_obs="safety"))):
        # its exports are g1-residual policies, the kind that evaluate (and export) load
        assert task.name == "g1-residual" and task.name in FILTER_KINDS
        assert task.hparams["env"] == config["hparams"]["env"]
        committed = {**config["hparams"]["filter"], **config["members"][0]["hparams"]["filter"]}
        assert {k: np.asarray(v).tolist() for k, v in task.hparams["filter"].items()} == committed
        assert task.meta["env_config"] == config["task_meta"]["env_config"]
        assert task.meta["actor_obs"] == config["task_meta"]["actor_obs"]
    assert json.loads(json.dumps(tasks.make("g1-residual-minimal").meta)) == full["task_meta"]
    own = tasks.make("g1-residual-minimal", env=["randomization.payload_prob=0.5"],
                     filter={"calm_pull_weight": 1.0})
    assert own.hparams["filter"]["calm_pull_weight"] == 1.0
    assert own.hparams["env"]["payload_prob"] == 0.5
    assert tasks.make("g1-residual").hparams["filter"]["calm_pull_weight"] == 0.0
    assert tasks.make("g1-residual").meta["actor_obs"] == "safety"


def test_committed_full_state_pull_runs_are_their_readme_table():
    """experiments/ressafe/calm-pull-full-state-gpu-53M: three seeds of the calm pull with the
    full-state actor at Table 1's budget, each evaluated on 1000 episodes per condition beside
    the Baseline alone; every README cell is the results', and the reading holds: every target
    of issue 50 but pushes met on every seed, the loaded mean under 3 %."""
    run = Path("experiments/ressafe/calm-pull-full-state-gpu-53M")
    readme = " ".join((run.parent / "README.md").read_text().split())
    loaded = []
    for seed in (0, 1, 2):
        config = json.loads((run / f"s{seed}-config.json").read_text())
        results = json.loads((run / f"s{seed}-results.json").read_text())
        assert config["task_meta"]["actor_obs"] == "critic"
        assert config["task_meta"]["env_config"]["randomization"]["payload_prob"] == 0.75
        assert [m["hparams"]["filter"]["calm_pull_weight"] for m in config["members"]] == [0.3]
        assert results["summary"]["total_env_steps"] == [53084160.0]
        default = results["seed_summary"]["default"]
        assert default["missed"] == ["pushed_no_payload_half"] and len(default["met"]) == 5
        r, alone = results["rows"]
        assert r["seed"] == seed and alone["label"] == "baseline-m0@37 alone"
        assert all(x[c]["episodes"] == 1000 for x in (r, alone) for c in evaluate.CONDITIONS)
        v = lambda c, k, d=1: f"{r[c][k]:.{d}f}"
        e, f, d, i = "e_pos_l_mm_mean", "fall_rate_pct", "delta_norm_mean", "intervention_pct"
        ratio = r["no_payload"][d] / r["payload"][d]
        cells = [f"{v('payload', e)} / **{v('no_payload', e)}** mm",
                 f"**{v('payload', f)}** / **{v('no_payload', f)}** %",
                 f"{v('push_payload', f)} / {v('push_no_payload', f)} %",
                 f"{v('payload', d, 2)} / {v('no_payload', d, 2)}", f"**{ratio:.2f}**",
                 f"{v('payload', i)} / **{v('no_payload', i, 2)}** %"]
        line = f"| s{seed} | " + " | ".join(cells) + " |"
        assert line in readme, line
        assert r["no_payload"]["fall_rate_pct"] <= alone["no_payload"]["fall_rate_pct"] + 0.5
        assert r["no_payload"]["e_pos_l_mm_mean"] <= 1.25 * alone["no_payload"]["e_pos_l_mm_mean"]
        assert ratio <= 0.5 and r["payload"]["fall_rate_pct"] <= 5
        pushed = [x["push_no_payload"]["fall_rate_pct"] for x in (r, alone)]
        assert pushed[0] > 0.5 * pushed[1]  # the one target missed
        loaded.append(r["payload"]["fall_rate_pct"])
    assert np.mean(loaded) <= 3
    assert f"**{np.mean(loaded):.2f} ± {np.std(loaded, ddof=1):.2f}** / 0.0 %" in readme


def test_committed_full_state_pull_beyond_its_standard_episodes_is_its_readme():
    """calm-pull-full-state-gpu-53M's checks beyond the GPU's standard episodes: other episodes
    on the CPU (every seed <= 5 % loaded, no unloaded fall), payloads heavier than in training
    beside Tables 1-2's seed 0, and the throughput against `bench g1-env` in the same call."""
    run = Path("experiments/ressafe/calm-pull-full-state-gpu-53M")
    readme = " ".join((run.parent / "README.md").read_text().split())
    cpu = json.loads((run / "evaluation-cpu-seed777.json").read_text())  # other episodes
    assert (cpu["seed"], cpu["device"], cpu["episodes"]) == (777, "cpu:cpu", 200)
    *seeds, alone = cpu["rows"]
    assert all(r["payload"]["fall_rate_pct"] <= 5 and r["no_payload"]["fall_rate_pct"] == 0
               for r in seeds) and alone["payload"]["fall_rate_pct"] > 80
    falls = ", ".join(f"{r['payload']['fall_rate_pct']:.1f}" for r in seeds[:2])
    assert f"{falls} and {seeds[2]['payload']['fall_rate_pct']:.1f} % loaded falls" in readme
    heavy = json.loads((run / "evaluation-payload4-cpu.json").read_text())  # beyond 3 kg
    assert heavy["argv"][heavy["argv"].index("--payload-max") + 1] == "4"
    falls = [r["payload"]["fall_rate_pct"] for r in heavy["rows"]]  # each beside its alone
    assert f"this formulation {falls[0]:.1f} %, Table 1's ResSafe {falls[2]:.1f} %, " \
           f"Table 2's {falls[4]:.1f} %, the Baseline alone {falls[1]:.1f} %" in readme
    bench = json.loads((run / "bench.json").read_text())["best"]
    assert bench["num_envs"] == 12288
    first = json.loads((run / "s0-results.json").read_text())["summary"]
    share = first["env_steps_per_second"] / bench["env_steps_per_s"]
    assert f"the training ran at {100 * share:.1f} % of the env alone" in readme


def test_committed_push_only_run_trained_unloaded_and_did_not_help():
    """push-cap-gpu-27M/push-only-true-*: the push-only training as meant (the static share at
    0: no training episode loaded, the curriculum near its cap); its README row is its results',
    and it leaves the Baseline's pushed unloaded falls where they were."""
    run = Path("experiments/ressafe/push-cap-gpu-27M")
    config = json.loads((run / "push-only-true-config.json").read_text())
    results = json.loads((run / "push-only-true-results.json").read_text())
    assert config["task_meta"]["env_config"]["randomization"]["payload_prob"] == 0.0
    final = results["summary"]["final"]
    assert final["env/payload_mass"] == [0.0] and final["curriculum/push_vmax"][0] > 0.45
    r, alone = results["rows"]
    assert all(x[c]["episodes"] == 500 for x in (r, alone) for c in evaluate.CONDITIONS)
    assert r["push_no_payload"]["fall_rate_pct"] > 0.95 * alone["push_no_payload"]["fall_rate_pct"]
    readme = " ".join((run.parent / "README.md").read_text().split())
    for row, name in ((r, "push-only residual, s0"), (alone, "the Baseline alone")):
        pair = lambda a, b, k="fall_rate_pct", d=1: f"{row[a][k]:.{d}f} / {row[b][k]:.{d}f}"
        cells = [pair("payload", "no_payload", "e_pos_l_mm_mean") + " mm",
                 pair("payload", "no_payload") + " %",
                 f"{row['push_payload']['fall_rate_pct']:.1f} / "
                 f"**{row['push_no_payload']['fall_rate_pct']:.1f}** %"]
        assert f"| {name} | " + " | ".join(cells) in readme, (name, cells)


def test_held_out_motions_never_reach_training_and_are_evaluated_apart():
    """--held-out-motions N: the split is in the task's meta (and so in every export's),
    the training env plays the train motions only, evaluation plays all of them, and
    `by_split` pools a row's per-motion statistics by split."""
    general = "experiments/reference/general/s0-141.6M"
    task = tasks.make("g1-residual", reference=(general,), held_out_motions=4)
    split = task.meta["motion_split"]
    assert split["held_out"] == list(range(3, 32, 4)) and len(split["train"]) == 24
    env = task.env_fn({**task.hparams, "curriculum": task.curriculum_init})
    played = jax.jit(jax.vmap(lambda k: innermost(env.reset(k)).info["motion"]))(
        jax.random.split(jax.random.PRNGKey(0), 256))
    everything = T.filter_setup([general], [])["motions"]
    train_qpos = np.asarray(everything.qpos)[split["train"]]
    np.testing.assert_array_equal(np.asarray(env.unwrapped.motion_qpos), train_qpos)
    assert len(set(np.asarray(played).tolist())) > 12  # the train motions, drawn uniformly
    with pytest.raises(ConfigError, match="--held-out-motions"):
        tasks.make("g1-residual", held_out_motions=4)  # the Baseline plays one clip
    stats = lambda falls, eps: {"episodes": eps, "fall_rate_pct": falls,
                                "e_pos_l_mm_mean": 10.0 + falls, "delta_norm_mean": 0.5,
                                "intervention_pct": 1.0}
    row = {c: {"per_motion": {"0": stats(10.0, 2), "1": stats(40.0, 2), "3": stats(0.0, 4)}}
           for c in evaluate.CONDITIONS}
    pooled = by_split(row, {"train": [0, 1], "held_out": [3]})
    assert pooled["train_motions"]["payload"]["fall_rate_pct"] == pytest.approx(25.0)
    assert pooled["held_out_motions"]["no_payload"]["episodes"] == 4
    assert pooled["held_out_motions"]["payload"]["e_pos_l_mm_mean"] == pytest.approx(10.0)


def test_the_general_filter_is_a_registry_entry_around_the_train_checkpoints():
    spec = tasks.get_task("g1-residual-general")
    options = tasks.options(spec)
    assert options.held_out_motions == 4 and options.reference == ()
    from ressafe_jax import policies
    train = policies.split_specs(T.GENERAL)["train"]
    assert len(train) == 8 and T._default_references(options) == train


def test_payload_probe_scores_what_the_observation_carries():
    """scripts/payload_probe.py's regression: a payload mass that one input column carries
    is found (R^2 near 1, every loaded/unloaded call right) from the paper's actor input,
    one that only the last step's proprioception carries only from the history input; the
    test episodes are never fit, and steps after an episode's fall never count."""
    spec = importlib.util.spec_from_file_location("payload_probe", "scripts/payload_probe.py")
    probe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(probe)
    rng = np.random.default_rng(0)
    episodes, steps, dims = 40, 20, 2 * probe.PROPRIO + 29
    mass = np.where(np.arange(episodes) % 2 == 0, rng.uniform(1.0, 9.0, episodes), 0.0)
    obs = rng.normal(size=(episodes, steps, dims))
    alive = np.ones((episodes, steps), bool)
    now = obs.copy()
    now[..., 3] = mass[:, None]  # this step's proprioception carries the mass
    fit = probe.probe(now, alive, mass, "safety", (0, steps))
    assert fit["r2"] > 0.95 and fit["hit_rate"] == 1.0 and fit["steps"] == 10 * steps
    last = obs.copy()
    last[..., probe.PROPRIO + 3] = mass[:, None]  # only the last step's
    assert probe.probe(last, alive, mass, "history", (0, steps))["r2"] > 0.95
    assert probe.probe(last, alive, mass, "safety", (0, steps))["r2"] < 0.5
    assert probe.features(obs, "safety").shape[-1] == probe.PROPRIO + 29
    fallen = alive.copy()
    fallen[:, 2:] = False
    assert probe.probe(now, fallen, mass, "safety", (0, steps))["steps"] == 10 * 2


def test_committed_payload_probe_is_its_readme_reading():
    """calm-pull-gpu-53M/payload-probe.json: the paper's actor input carries the payload
    from the first steps on, and the history input adds nothing; the README's numbers are
    the file's."""
    run = Path("experiments/ressafe/calm-pull-gpu-53M")
    scores = json.loads((run / "payload-probe.json").read_text())["scores"]
    windows = list(scores["safety"])
    assert windows[0] == "steps_0_5" and len(windows) == 4
    assert all(scores["safety"][w]["r2"] >= 0.97 for w in windows[1:])
    assert all(abs(scores["safety"][w]["r2"] - scores["history"][w]["r2"]) < 0.01
               for w in windows)
    history = ", ".join(f"{scores['history'][w]['r2']:.2f}" for w in windows)
    readme = " ".join((run.parent / "README.md").read_text().split())
    assert f"the same to the second decimal ({history})" in readme
    assert f"R^2 = {scores['safety']['steps_0_5']['r2']:.2f} of the mass" in readme
