"""The tracking (reference) policies: reward terms, safety cost, push curriculum,
and `train_reference` + `evaluate` end to end with a tiny budget on short clips."""

from __future__ import annotations

import json
import shutil

import jax.numpy as jnp
import numpy as np
import pytest

from ressafe_jax import catalogue, evaluate, train_reference
from ressafe_jax.config import ConfigError
from ressafe_jax.envs.g1 import PushConfig, RewardConfig
from ressafe_jax.envs.g1 import kinematics as K
from ressafe_jax.envs.g1 import randomize as R
from ressafe_jax.envs.g1 import rewards
from ressafe_jax.envs.g1.system import load_system
from ressafe_jax.motions import save
from ressafe_jax.ppo import checkpoint
from ressafe_jax.motions.dataset import standing_motions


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

@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny `both` run: 2 single-motion variants + 1 general member, 2 stages."""
    root = tmp_path_factory.mktemp("reference")
    system = load_system()
    data = root / "clips.npz"
    save(data, standing_motions(system.home_qpos, num_motions=3, num_frames=10))
    args = ["--family", "both", "--variants", "baseline,safety50", "--general-seeds", "1",
            "--general-variants", "baseline_star", "--motion", "2", "--dataset", str(data),
            "--preset", "cpu", "--envs", "8", "--steps", "1920", "--stages", "2",
            "--eval-episodes", "6", "--root", str(root), "--run", "tiny", "--no-progress",
            "ppo.updates_per_chunk=5", "env.start.bins=5"]  # failure-weighted starts by default
    out = train_reference.main(args)
    return root / "tiny", out, args


def test_train_reference_exports_stages_and_results(trained):
    run, out, _ = trained
    labels = ["single-m2-baseline-s0", "single-m2-safety50-s0", "general-baseline_star-s1"]
    assert out["summary"]["members"] == labels
    for label in labels:
        steps = sorted(int(p.name) for p in (run / "policies" / label / "checkpoints").iterdir()
                       if p.name.isdigit())
        assert steps == [1, 2]  # 1920 steps = 2 chunks of 5 updates x 8 envs x 24 steps
    assert (run / "policies" / labels[0] / "motion.npz").exists()
    assert not (run / "policies" / labels[2] / "motion.npz").exists()
    results = json.loads((run / "results.json").read_text())
    rows = {r["label"]: r for r in results["rows"]}
    for label in labels:
        for cond in ("payload", "no_payload"):
            r = rows[label][cond]
            assert r["episodes"] == 6 and 0.0 <= r["fall_rate_pct"] <= 100.0
            assert np.isfinite(r["e_pos_l_mm_mean"])
        assert rows[label]["no_payload"]["payload_mass_mean_kg"] == 0.0
    assert rows[labels[0]]["payload"]["payload_mass_mean_kg"] > 0.0
    assert list(rows[labels[0]]["payload"]["per_motion"]) == ["2"]
    assert sorted(rows[labels[2]]["payload"]["per_motion"]) == ["0", "1", "2"]
    assert "| single-m2-baseline-s0 |" in (run / "results.md").read_text()
    assert (run / "training.png").exists()
    assert (run / "per_motion.png").stat().st_size > 0  # the general member has 3 motions
    # Each member trained under its own params: payloads for baseline_star only.
    _, meta, step = evaluate.load_policy(run / "policies" / labels[2])
    assert step == 2 and meta["env_params"]["payload_max_mass"] == 3.0
    _, meta, _ = evaluate.load_policy(run / "policies" / labels[1], step=1)
    assert meta["variant"] == "safety50" and meta["env_params"]["safety_weight"] == 50.0
    _, meta, _ = evaluate.load_policy(run / "policies" / labels[0])
    assert meta["env_params"]["payload_max_mass"] == 0.0
    # Failure-weighted starts: each member exports its own hazard table [motions, bins],
    # fall rates in [0, 1]; a single-motion member only visits its motion's row.
    hazard = np.asarray(meta["env_params"]["start_hazard"])
    assert hazard.shape == (3, 5) and ((hazard >= 0) & (hazard <= 1)).all()
    assert not hazard[[0, 1]].any()


def test_learner_exports_feed_init_from(trained):
    run, _, _ = trained
    # The final stage also exports the learner (what --init-from warm-starts from).
    learner = run / "policies" / "single-m2-safety50-s0" / "learner"
    assert checkpoint.latest_step(learner) == 2
    members = [train_reference.Member("single", "safety50", 0, 2),
               train_reference.Member("single", "safety100", 0, 2)]
    # --init-variant: every member from Baseline's learner of the same motion and seed.
    sources = train_reference.find_init_sources(run, members, "baseline")
    assert [s["path"].parent.name for s in sources] == ["single-m2-baseline-s0"] * 2
    assert sources[0]["total_env_steps"] == sources[0]["meta"]["env_steps"] == 1920
    with pytest.raises(ConfigError, match="single-m2-safety100-s0"):
        train_reference.find_init_sources(run, members, None)
    # MEMBER=SOURCE pairs: only the named variants are mapped.
    mapping = train_reference.parse_init_variant("safety100=baseline")
    assert mapping == {"safety100": "baseline"}
    sources = train_reference.find_init_sources(run, members, mapping)
    assert [s["path"].parent.name for s in sources] == ["single-m2-safety50-s0",
                                                        "single-m2-baseline-s0"]
    assert train_reference.parse_init_variant("baseline") == "baseline"
    for bad in ("safety50=nope", "nope=baseline", "safety50=baseline,safety50=baseline_star"):
        with pytest.raises(ConfigError, match="--init-variant"):
            train_reference.parse_init_variant(bad)
    # --init-motion: a motion-5 member from motion 2's learner; general ones keep theirs.
    other = [train_reference.Member("single", "safety50", 0, 5),
             train_reference.Member("general", "baseline_star", 1, -1)]
    sources = train_reference.find_init_sources(run, other, None, motion=2)
    assert [s["path"].parent.name for s in sources] == ["single-m2-safety50-s0",
                                                        "general-baseline_star-s1"]
    with pytest.raises(ConfigError, match="single-m5-safety50-s0"):
        train_reference.find_init_sources(run, other, None)
    # --init-label: members matching a pattern take one named learner (over the rest).
    general = [train_reference.Member("general", "baseline", s, -1) for s in (0, 3)]
    label = train_reference.parse_init_label("general-*=single-m2-baseline-s0", other + general)
    assert label == {"general-baseline_star-s1": "single-m2-baseline-s0",
                     "general-baseline-s0": "single-m2-baseline-s0",
                     "general-baseline-s3": "single-m2-baseline-s0"}
    sources = train_reference.find_init_sources(run, other + general, "safety50", motion=2,
                                                label=label)
    assert [s["path"].parent.name for s in sources] == (["single-m2-safety50-s0"]
                                                        + ["single-m2-baseline-s0"] * 3)
    for bad, field in (("general-*", "PATTERN=SOURCE"), ("nothing-*=single-m2-baseline-s0",
                                                          "matches no member")):
        with pytest.raises(ConfigError, match=f"--init-label.*{field}"):
            train_reference.parse_init_label(bad, general)
    with pytest.raises(ConfigError, match="single-m9-baseline-s0"):
        train_reference.find_init_sources(
            run, general, None, label=train_reference.parse_init_label(
                "general-baseline-s0=single-m9-baseline-s0", general))
    with pytest.raises(ConfigError, match="--init-motion"):
        train_reference.main(["--init-motion", "2", "--root", str(run.parent)])
    with pytest.raises(ConfigError, match="--init-label"):
        train_reference.main(["--init-label", "general-*=single-m2-baseline-s0",
                              "--root", str(run.parent)])
    with pytest.raises(ConfigError, match="--init-from"):
        train_reference.main(["--init-from", str(run / "policies"), "--root", str(run.parent)])
    with pytest.raises(ConfigError, match="--init-variant"):
        train_reference.main(["--init-variant", "baseline", "--root", str(run.parent)])
    with pytest.raises(ConfigError, match="--init-variant"):
        train_reference.main(["--init-from", str(run), "--init-variant", "all",
                              "--root", str(run.parent)])


def test_evaluate_cli_matches_in_process_evaluation(trained, tmp_path):
    run, out, _ = trained
    # The two single-motion policies: one group, one compile (each group compiles).
    singles = [r for r in out["rows"] if r["family"] == "single"]
    dirs = [run / "policies" / r["label"] for r in singles]
    rows = evaluate.main([*map(str, dirs), "--episodes", "6", "--seed", "12345",
                          "--out", str(tmp_path / "eval")])
    assert (tmp_path / "eval" / "results.md").exists()
    assert not (tmp_path / "eval" / "per_motion.png").exists()  # one motion each: no figure
    assert all(r["payload"]["steps_mean"] > 0 for r in rows)
    for row, ref in zip(rows, singles):
        assert row["label"] == ref["label"]
        for cond in ("payload", "no_payload"):
            assert row[cond]["fall_rate_pct"] == pytest.approx(ref[cond]["fall_rate_pct"])
            assert row[cond]["e_pos_l_mm_mean"] == pytest.approx(ref[cond]["e_pos_l_mm_mean"],
                                                                 rel=1e-4)
    with pytest.raises(FileExistsError, match="--out"):
        evaluate.main([str(dirs[0]), "--episodes", "6", "--out", str(tmp_path / "eval")])
    # --dynamics nominal: the same episodes on the robot without dynamics randomisation.
    nominal = evaluate.main([str(dirs[0]), "--episodes", "6", "--seed", "12345",
                             "--dynamics", "nominal"])[0]
    assert nominal["dynamics"] == "nominal" and rows[0]["dynamics"] == "trained"
    assert nominal["no_payload"]["e_pos_l_mm_mean"] != pytest.approx(
        rows[0]["no_payload"]["e_pos_l_mm_mean"], rel=1e-4)
    with pytest.raises(ConfigError, match="--dynamics"):
        evaluate.evaluate_dirs([dirs[0]], 2, dynamics="off")


def test_catalogue_indexes_stages_evaluations_and_split(trained, tmp_path, monkeypatch):
    run, out, _ = trained
    root = tmp_path / "runs"
    shutil.copytree(run, root / "tiny")
    general = root / "tiny" / "policies" / "general-baseline_star-s1"
    own = {r["label"]: r for r in out["rows"]}["single-m2-baseline-s0"]

    def evaluation(folder, step, episodes, fall, policy=general.relative_to(tmp_path),
                   **extra):
        cond = {"episodes": episodes, "fall_rate_pct": fall, "e_pos_l_mm_mean": 30.0}
        (root / folder).mkdir()
        (root / folder / "results.json").write_text(json.dumps({
            "device": "cpu:test", "dynamics": extra.pop("dynamics", "trained"), "rows": [
                {"policy": str(policy), "step": step, "push_vmax": 0.0,
                 "label": "general-baseline_star-s1", "no_payload": cond, "payload": cond,
                 **extra}]}))
    monkeypatch.chdir(tmp_path)  # evaluate rows name their policy relative to where it ran
    evaluation("eval-step1", 1, 4, 25.0)
    evaluation("eval-step1-nominal", 1, 50, 0.0, dynamics="nominal")  # not the standard one
    evaluation("eval-step2-few", 2, 2, 100.0)  # fewer episodes than the device's 8
    # Evaluated elsewhere (the device's /tmp/ref/<run>): the same run, label, step and env
    # steps count for the checkpoint here; another env-step count is another checkpoint.
    steps2 = checkpoint.read_meta(general, 2)["env_steps"]
    device = "/device/ref/tiny/policies/general-baseline_star-s1"
    evaluation("eval-device-step2", 2, 8, 12.5, policy=device, env_steps=steps2)
    evaluation("eval-other-step2", 2, 16, 0.0, policy=device, env_steps=steps2 + 1)
    rows = catalogue.main([str(root), "--out", str(tmp_path / "index")])
    assert [(r["label"], r["step"]) for r in rows] == [
        (label, step) for label in ("general-baseline_star-s1", "single-m2-baseline-s0",
                                    "single-m2-safety50-s0") for step in (1, 2)]
    by = {(r["label"], r["step"]): r for r in rows}
    # Seed 1 starts its alternation with test; single-motion policies are not split.
    assert [by["general-baseline_star-s1", s]["split"] for s in (1, 2)] == ["test", "train"]
    assert by["single-m2-baseline-s0", 2]["split"] == ""
    assert by["general-baseline_star-s1", 1]["total_env_steps"] < by[
        "general-baseline_star-s1", 2]["total_env_steps"]
    step1 = by["general-baseline_star-s1", 1]["evaluation"]
    assert step1["episodes"] == 4 and step1["fall_rate_pct_no_payload"] == 25.0
    step2 = by["general-baseline_star-s1", 2]["evaluation"]  # the device's, more episodes
    assert step2["episodes"] == 8 and step2["fall_rate_pct_no_payload"] == 12.5
    assert step2["source"].endswith("eval-device-step2/results.json")
    single = by["single-m2-baseline-s0", 2]["evaluation"]  # the run's own, last stage
    assert single["episodes"] == 6
    assert single["fall_rate_pct_payload"] == own["payload"]["fall_rate_pct"]
    assert by["single-m2-baseline-s0", 1]["evaluation"] is None
    saved = json.loads((tmp_path / "index" / "checkpoints.json").read_text())
    assert len(saved["checkpoints"]) == 6
    table = (tmp_path / "index" / "checkpoints.md").read_text()
    assert "| tiny | general-baseline_star-s1 | 1 |" in table
    with pytest.raises(FileExistsError, match="--out"):
        catalogue.main([str(root), "--out", str(tmp_path / "index")])
    with pytest.raises(ConfigError, match="root"):
        catalogue.main([str(tmp_path / "index")])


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
    with pytest.raises(ConfigError, match="--variants"):
        train_reference.main(["--variants", "baseline,nope", "--root", str(tmp_path)])
    with pytest.raises(ConfigError, match="overrides must start"):
        train_reference.main(["--root", str(tmp_path), "lr=1"])
    with pytest.raises(FileNotFoundError, match="--dataset"):
        train_reference.main(["--dataset", str(tmp_path / "none.npz"), "--root", str(tmp_path)])
