"""The tracking (reference) policies: reward terms, safety cost, push curriculum,
and `train_reference` + `evaluate` end to end with a tiny budget on short clips."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

from ressafe_jax import cli, pipeline
from ressafe_jax import policies as catalogues
from ressafe_jax.cli import catalogue, evaluate
from ressafe_jax.config import ConfigError
from ressafe_jax.envs.g1 import PushConfig, RewardConfig, rewards
from ressafe_jax.envs.g1 import randomize as R
from ressafe_jax.envs.g1.system import load_system
from ressafe_jax.motions import save
from ressafe_jax.motions.dataset import standing_motions
from ressafe_jax.policies import load_policy
from ressafe_jax.ppo import checkpoint
from ressafe_jax.robot import kinematics as K
from ressafe_jax.tasks.base import Member
from ressafe_jax.workflows import evaluate as evaluating

# --- reward pieces -----------------------------------------------------------------------

def test_support_distance_convex_hull():
    square = jnp.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5], [9, 9], [9, 8], [8, 9]],
                       jnp.float32)
    active = jnp.array([1, 1, 1, 1, 1, 0, 0, 0], bool)
    dist = lambda c: float(rewards.support_distance(square, active, jnp.asarray(c, jnp.float32)))
    assert dist([0.5, 0.5]) == 0.0 and dist([0.99, 0.01]) == 0.0
    assert dist([2.0, 0.5]) == pytest.approx(1.0, abs=1e-5)
    assert dist([0.5, -0.25]) == pytest.approx(0.25, abs=1e-5)
    # Inactive points are ignored; fewer than two active points give 0.
    one = jnp.zeros(8, bool).at[0].set(True)
    assert float(rewards.support_distance(square, one, jnp.array([5.0, 5.0]))) == 0.0


def _inputs(system, q_off=0.0, fall=False, lin=1.0, ang=1.0):
    q = jnp.asarray(system.home_qpos, jnp.float32)
    bodies = K.body_state(system, q, jnp.zeros(35))
    robot = K.body_state(system, q.at[7:].add(q_off), jnp.zeros(35))
    soles = jnp.array([[[0.1, 0.1], [0.1, -0.1], [-0.1, 0.1], [-0.1, -0.1]]] * 2)
    return {"robot": robot, "ref": bodies, "q": q[7:] + q_off, "q_ref": q[7:],
            "joint_range": jnp.asarray(system.joint_range), "com": jnp.zeros(3),
            "ref_com": jnp.zeros(3), "foot_contact": jnp.ones(2), "ref_foot_contact": jnp.ones(2),
            "sole_xy": soles, "foot_linvel": jnp.zeros((2, 3)), "action": jnp.zeros(29),
            "last_action": jnp.zeros(29), "torque": jnp.zeros(29), "fall": jnp.asarray(fall),
            "safety": {"base_lin_vel": jnp.asarray(lin), "base_ang_vel": jnp.asarray(ang)}}


def test_tracking_reward_terms_and_safety_cost():
    system, cfg = load_system(), RewardConfig()
    total, t = rewards.tracking_reward(_inputs(system), cfg, jnp.asarray(0.0))
    # Perfect tracking: every kernel at its weight, every penalty 0.
    for name in ("body_pos", "body_rot", "body_lin_vel", "body_ang_vel", "anchor_pos",
                 "anchor_rot", "joint_pos", "com", "foot_contact"):
        assert float(t[name]) == pytest.approx(getattr(cfg, name), rel=1e-4), name
    for name in ("support", "stance_slip", "action_rate", "joint_limit", "torque",
                 "safety_cost"):
        assert float(t[name]) == 0.0, name
    assert float(total) == pytest.approx(sum(float(v) for v in t.values()), rel=1e-6)
    # Worse tracking lowers the tracking terms.
    _, worse = rewards.tracking_reward(_inputs(system, q_off=0.2), cfg, jnp.asarray(0.0))
    assert float(worse["joint_pos"]) < cfg.joint_pos and float(worse["body_pos"]) < cfg.body_pos
    # Safety cost: w * scale * (60 fall + 2.5 (1 - s_lin) + 4 (1 - s_ang)).
    x = _inputs(system, fall=True, lin=0.5, ang=0.25)
    _, t50 = rewards.tracking_reward(x, cfg, jnp.asarray(50.0))
    expected = -50.0 * 0.01 * (60.0 + 2.5 * 0.5 + 4.0 * 0.75)
    assert float(t50["safety_cost"]) == pytest.approx(expected, rel=1e-5)
    _, t0 = rewards.tracking_reward(x, cfg, jnp.asarray(0.0))
    assert float(t0["safety_cost"]) == 0.0


def test_reward_config_rejects_positive_penalties():
    with pytest.raises(ConfigError, match="reward.torque"):
        RewardConfig(torque=1.0)


def test_push_curriculum_modes():
    stats = lambda n, term, length=100.0: {"episodes": jnp.asarray(n, jnp.float32),
                                           "terminations": jnp.asarray(term, jnp.float32),
                                           "episode_length": jnp.asarray(length)}
    fall = PushConfig(curriculum="fall_rate")
    assert float(R.push_curriculum(0.1, stats(100, 1), fall)) == pytest.approx(0.11)
    assert float(R.push_curriculum(0.1, stats(100, 50), fall)) == pytest.approx(0.09)
    assert float(R.push_curriculum(0.1, stats(100, 10), fall)) == pytest.approx(0.1)
    assert float(R.push_curriculum(0.1, stats(0, 0), fall)) == pytest.approx(0.1)
    assert float(R.push_curriculum(0.5, stats(100, 0), fall)) == pytest.approx(0.5)  # limit
    length = PushConfig()  # the paper's rule on the episode length
    assert float(R.push_curriculum(0.2, stats(10, 0, 320.0), length)) == pytest.approx(0.21)
    assert float(R.push_curriculum(0.2, stats(10, 0, 200.0), length)) == pytest.approx(0.19)
    off = PushConfig(curriculum="off")
    assert float(R.push_curriculum(0.2, stats(10, 0, 320.0), off)) == pytest.approx(0.2)
    with pytest.raises(ConfigError, match="push.curriculum"):
        PushConfig(curriculum="sometimes")


# --- CLIs end to end ---------------------------------------------------------------------

def _train(argv):
    return cli.main(argv, task_name="g1-reference")


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny `both` run: 1 single-motion member (Safety(50)) + 1 general one, 2 stages."""
    root = tmp_path_factory.mktemp("reference")
    system = load_system()
    data = root / "clips.npz"
    save(data, standing_motions(system.home_qpos, num_motions=3, num_frames=10))
    # The members and sizes (the warm-start test's too), then this run's budget.
    shared = ["--family", "both", "--variants", "safety50", "--general-seeds", "1",
              "--general-variants", "baseline_star", "--motion", "2", "--dataset", str(data),
              "--preset", "cpu", "--envs", "8", "--no-progress",
              "ppo.updates_per_chunk=5", "env.start.bins=5"]  # failure-weighted starts
    out = _train([*shared, "--steps", "1920", "--stages", "2", "--eval-episodes", "6",
                  "--root", str(root), "--run", "tiny"])
    return root / "tiny", out, shared


def test_train_reference_exports_stages_and_results(trained):
    run, out, _ = trained
    labels = ["single-m2-safety50-s0", "general-baseline_star-s1"]
    assert out["summary"]["members"] == labels
    for label in labels:
        assert checkpoint.all_steps(run / "policies" / label) == [1, 2]  # 2 chunks of 5 updates
    assert (run / "policies" / labels[0] / "motion.npz").exists()
    assert not (run / "policies" / labels[1] / "motion.npz").exists()
    results = json.loads((run / "results.json").read_text())
    rows = {r["label"]: r for r in results["rows"]}
    for label in labels:
        for cond in ("payload", "no_payload"):
            r = rows[label][cond]
            falls = r["fall_rate_pct"] * r["episodes"] / 100  # a count of the 6 episodes
            assert r["episodes"] == 6 and falls == pytest.approx(round(falls), abs=1e-4)
            by_motion = sum(m["fall_rate_pct"] * m["episodes"] / 100
                            for m in r["per_motion"].values())
            assert by_motion == pytest.approx(falls, abs=1e-4)
            assert np.isfinite(r["e_pos_l_mm_mean"])
        assert rows[label]["no_payload"]["payload_mass_mean_kg"] == 0.0
    assert rows[labels[0]]["payload"]["payload_mass_mean_kg"] > 0.0
    assert list(rows[labels[0]]["payload"]["per_motion"]) == ["2"]
    assert sorted(rows[labels[1]]["payload"]["per_motion"]) == ["0", "1", "2"]
    assert "| single-m2-safety50-s0 |" in (run / "results.md").read_text()
    assert (run / "per_motion.png").stat().st_size > 0  # the general member plays 3 motions
    assert (run / "training.png").exists()
    assert list((run / "train").glob("events.out.tfevents*"))
    # Each member trained under its own traced params: payloads for baseline_star only.
    _, meta, step, _ = load_policy(run / "policies" / labels[1])
    assert step == 2 and meta["hparams"]["env"]["payload_max_mass"] == 3.0
    assert meta["hparams"]["env"]["safety_weight"] == 0.0 and meta["member"]["motion_id"] == -1
    _, meta, _, _ = load_policy(f"{run / 'policies' / labels[0]}@1")
    assert meta["member"]["variant"] == "safety50" and meta["hparams"]["env"]["safety_weight"] == 50
    assert meta["hparams"]["env"]["motion_id"] == 2
    # Failure-weighted starts: each member's curriculum state is its own hazard table
    # [motions, bins], fall rates in [0, 1]; a single-motion member only visits its row.
    hazard = np.asarray(meta["curriculum"]["start_hazard"])
    assert hazard.shape == (3, 5) and ((hazard >= 0) & (hazard <= 1)).all()
    assert not hazard[[0, 1]].any()
    assert "start_hazard" not in meta["hparams"]["env"]  # learned state, not a hyperparameter


def test_warm_starts_from_learner_exports(trained, tmp_path):
    run, _, shared = trained
    learner = run / "policies" / "single-m2-safety50-s0" / "learner"
    assert checkpoint.latest_step(learner) == 2
    members = [Member("single-m2-safety50-s0", 0), Member("single-m2-safety100-s0", 0)]
    # --init PATTERN=POLICY_DIR: the matching members take that export's learner.
    base = run / "policies" / "general-baseline_star-s1"
    paths = pipeline.resolve_init(members, None, [f"single-m2-*={base}"])  # any export
    assert paths == (base / "learner",) * 2
    sources = pipeline.init_sources(paths, members)
    assert sources[0]["total_env_steps"] == sources[0]["meta"]["env_steps"] == 1920
    # --init-from RUN_DIR: each member its own label's; a missing one is an error.
    with pytest.raises(ConfigError, match="single-m2-safety100-s0"):
        pipeline.resolve_init(members, run, [])
    paths = pipeline.resolve_init(members, run, [f"*100*={base}"])
    assert paths == (learner, base / "learner")
    for bad, field in (("single-*", "PATTERN=POLICY_DIR"), (f"nothing-*={base}", "matches no")):
        with pytest.raises(ConfigError, match=f"--init.*{field}"):
            pipeline.resolve_init(members, None, [bad])
    with pytest.raises(ConfigError, match="--init-from"):
        pipeline.resolve_init(members, run / "policies", [])
    # A warm-started run counts env steps on and continues the source's curriculum. The
    # fixture's members and sizes with one stage of its two: the same train-chunk program,
    # which the compilation cache serves.
    fresh = _train([*shared, "--steps", "960", "--stages", "1", "--eval-episodes", "0",
                    "--root", str(tmp_path), "--run", "warm", "--init-from", str(run)])
    for label in ("single-m2-safety50-s0", "general-baseline_star-s1"):
        meta = checkpoint.read_meta(tmp_path / "warm" / "policies" / label)
        assert meta["total_env_steps"] == 1920 + 960 and meta["env_steps"] == 960
        assert meta["init_from"] == str(run / "policies" / label / "learner")
    assert fresh["summary"]["total_env_steps"] == [2880.0, 2880.0]


def _copy_with_clip(policy: Path, dest: Path, shift: float) -> Path:
    """A copy of a policy folder whose motion.npz is written anew, its qpos + shift."""
    shutil.copytree(policy, dest)
    with np.load(dest / "motion.npz") as data:
        clip = {k: data[k] for k in data.files}
    clip["qpos"] = clip["qpos"] + shift
    np.savez(dest / "motion.npz", **clip)
    return dest


def test_evaluate_cli_matches_in_process_evaluation(trained, tmp_path):
    run, out, _ = trained
    singles = [r for r in out["rows"] if r["family"] == "single"]
    dirs = [run / "policies" / r["label"] for r in singles]
    # Single-motion policies on the same clip share one program (each group compiles),
    # whichever file holds it: a copy of the policy with its clip written again.
    same, other = _copy_with_clip(dirs[0], tmp_path / "same-clip", 0.0), \
        _copy_with_clip(dirs[0], tmp_path / "other-clip", 1e-3)
    assert len(evaluating._groups([load_policy(d) for d in (*dirs, same, other)])) == 2
    rows = evaluate.main([*map(str, dirs), str(same), "--episodes", "6", "--seed", "12345",
                          "--out", str(tmp_path / "eval")])
    assert (tmp_path / "eval" / "results.md").exists()
    assert not (tmp_path / "eval" / "per_motion.png").exists()  # one motion each: no figure
    assert len({r["eval_seconds"] for r in rows}) == 1  # timed once: one program
    assert all(r["payload"]["steps_mean"] > 0 for r in rows)
    for row, ref in zip(rows, singles * 2):  # the copy gives its original's numbers
        assert row["label"] == ref["label"]
        for cond in ("payload", "no_payload"):
            assert row[cond]["fall_rate_pct"] == pytest.approx(ref[cond]["fall_rate_pct"])
            assert row[cond]["e_pos_l_mm_mean"] == pytest.approx(ref[cond]["e_pos_l_mm_mean"],
                                                                 rel=1e-4)
    with pytest.raises(FileExistsError, match="--out"):
        evaluate.main([str(dirs[0]), "--episodes", "6", "--out", str(tmp_path / "eval")])
    for flag in ("--push-vmax", "--payload-max"):
        with pytest.raises(ConfigError, match=flag):
            evaluate.main([str(dirs[0]), flag, "nan"])
    with pytest.raises(ConfigError, match="--dynamics"):
        evaluating.evaluate_dirs([dirs[0]], 2, dynamics="off")
    # --dynamics nominal: the policy's env without its dynamics randomisation.
    _, meta, _, _ = load_policy(dirs[0])
    assert evaluating.env_for(meta, "trained").randomization.dynamics
    assert not evaluating.env_for(meta, "nominal").randomization.dynamics


def test_catalogue_indexes_exports_and_splits_the_general_family(tmp_path):
    rows = catalogue.main(["experiments/reference"])
    general = [r for r in rows if r["family"] == "general"]
    assert len(general) == 16 and {r["seed"] for r in general} == {0, 1}
    parts = catalogues.split(rows)
    assert len(parts["train"]) == len(parts["test"]) == 8
    for seed in (0, 1):  # each seed alternates train, test along its env steps
        chain = sorted((r for r in general if r["seed"] == seed),
                       key=lambda r: r["total_env_steps"])
        assert [r["split"] for r in chain] == [("train", "test")[(i + seed) % 2]
                                               for i in range(8)]
    baseline = next(r for r in rows if r["policy"].endswith("baseline-m0"))
    assert baseline["evaluation"]["no_payload"]["fall_rate_pct"] == pytest.approx(0.3, abs=0.05)
    assert baseline["split"] == "" and baseline["total_env_steps"] == pytest.approx(151.6e6,
                                                                                  rel=1e-3)
    for name in ("baseline_star-m0", "safety50-m0", "safety100-m0"):  # Tables 1-2 budgets
        row = next(r for r in rows if r["policy"].endswith(f"/{name}"))
        assert row["total_env_steps"] >= baseline["total_env_steps"]
        assert row["evaluation"]["episodes"] == 1000
        assert row["evaluation"]["source_checkpoint"].endswith(f"@{row['step']}")
    with pytest.raises(ConfigError, match="root"):
        catalogue.main([str(tmp_path)])


def test_per_motion_figure_needs_several_motions(tmp_path):
    from ressafe_jax.plots import per_motion_figure

    def cond(per):
        return {"fall_rate_pct": 50.0, "e_pos_l_mm_mean": 30.0,
                "per_motion": {str(m): {"fall_rate_pct": f, "e_pos_l_mm_mean": 20.0 + m}
                               for m, f in per.items()}}
    general = {"label": "g", "no_payload": cond({0: 10.0, 1: 90.0, 3: 0.0}),
               "payload": cond({0: 100.0, 3: 100.0})}  # a motion missing in one condition
    single = {"label": "s", "no_payload": cond({2: 0.0}), "payload": cond({2: 5.0})}
    assert per_motion_figure([single, general], tmp_path / "both.png")
    assert (tmp_path / "both.png").stat().st_size > 0
    assert not per_motion_figure([single], tmp_path / "single.png")
    assert not (tmp_path / "single.png").exists()


def test_train_reference_bad_input(tmp_path):
    root = ["--root", str(tmp_path)]
    with pytest.raises(ConfigError, match="--variants"):
        _train(["--variants", "baseline,nope", *root])
    with pytest.raises(ConfigError, match="overrides are <namespace>"):
        _train([*root, "lr=1"])
    with pytest.raises(ConfigError, match="ppo.learning_rate"):
        _train([*root, "ppo.learning_rate=inf"])
    with pytest.raises(ConfigError, match="filter.min_norm_weight"):
        _train([*root, "filter.min_norm_weight=1"])
    with pytest.raises(FileNotFoundError, match="--dataset"):
        _train(["--dataset", str(tmp_path / "none.npz"), *root])
    with pytest.raises(ConfigError, match="--steps"):
        _train(["--steps", "0", *root])
    with pytest.raises(ConfigError, match="--eval-push-vmax"):
        _train(["--eval-push-vmax", "nan", *root])
    with pytest.raises(ConfigError, match="--resume and --overwrite"):
        _train(["--resume", "--overwrite", *root])
    assert not any(tmp_path.iterdir())  # nothing was left behind
