"""`rollout_batch`: envs batched over several leading axes (policies x episodes), the
time scan outermost, give what `rollout` gives one policy at a time."""

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ressafe_jax.cli import evaluate as evaluate_cli
from ressafe_jax.cli import transfer as transfer_cli
from ressafe_jax.config import ConfigError
from ressafe_jax.envs.cartpole import CartPole
from ressafe_jax.evaluation.g1 import (
    KICK_DIRECTIONS,
    KICK_SPEED_EDGES,
    _episode_kick,
    _statistics,
    fall_causes,
    kick_markdown,
    kick_table,
)
from ressafe_jax.evaluation.rollout import rollout, rollout_batch

GAINS = jnp.asarray([[0.0, 0.0, 0.0, 0.0], [1.0, 2.0, 20.0, 3.0], [-3.0, 0.5, 2.0, -1.0]])
EPISODES, LENGTH = 5, 60


def _act(gain, obs):
    return jnp.tanh(obs["actor"] @ gain)[None]


def test_batched_rollout_over_policies_equals_one_rollout_per_policy():
    env = CartPole()
    key = jax.random.PRNGKey(3)
    state0 = jax.vmap(lambda _: jax.vmap(env.reset)(jax.random.split(key, EPISODES)))(GAINS)
    step = jax.vmap(jax.vmap(env.step))
    policy = lambda obs: jax.vmap(lambda g, o: jax.vmap(lambda oo: _act(g, oo))(o))(GAINS, obs)
    batched = jax.jit(lambda s: rollout_batch(step, policy, s, LENGTH))(state0)
    assert batched["alive"].shape == (LENGTH, len(GAINS), EPISODES)
    for p, gain in enumerate(GAINS):
        alone = rollout(env, lambda obs: _act(gain, obs), key, EPISODES, LENGTH)
        for name in ("alive", "reward"):  # [T, P, E] against [T, E]
            np.testing.assert_allclose(batched[name][:, p], alone[name], rtol=1e-5,
                                       atol=1e-6, err_msg=f"{name}, policy {p}")
        np.testing.assert_array_equal(batched["ended"][p], alone["ended"])
    # The policies differ, so the rows are different trajectories.
    assert not np.allclose(batched["reward"][:, 0], batched["reward"][:, 1])
    # `alive` is 1 up to and including the step an episode ends, then 0.
    alive = np.asarray(batched["alive"])
    assert np.all(np.diff(alive, axis=0) <= 0) and np.all(alive[0] == 1.0)


def test_table_names_tell_checkpoints_of_one_policy_apart():
    from ressafe_jax.evaluation.g1 import markdown_table, table_name

    cond = {"e_pos_l_mm_mean": 1.0, "e_pos_l_mm_std": 0.0, "fall_rate_pct": 0.0,
            "episodes": 2}
    rows = [{"label": "s0 + ref@37", "step": step, "total_env_steps": total,
             "payload": cond, "no_payload": cond} for step, total in ((87, 9.2448e6), (174, None))]
    rows.append({"label": "ref@37 alone", "payload": cond, "no_payload": cond})
    names = [table_name(r) for r in rows]
    assert names == ["s0 + ref@37 (chunk 87, 9.24 M env steps)", "s0 + ref@37 (chunk 174)",
                     "ref@37 alone"]
    table = markdown_table([(n, r) for n, r in zip(names, rows)])
    assert all(f"| {n} |" in table for n in names)


def test_evaluate_and_transfer_refuse_an_existing_out_before_any_work(tmp_path):
    """Nothing the user made is overwritten: an --out that holds results needs --overwrite
    (refused before any policy is loaded)."""
    for name, cli_main in (("results.json", evaluate_cli.main),
                           ("transfer.json", transfer_cli.main)):
        (tmp_path / name).write_text("{}")
        with pytest.raises(FileExistsError, match=f"{name} exists; pass --overwrite"):
            cli_main([str(tmp_path / "nowhere"), "--out", str(tmp_path)])
        assert (tmp_path / name).read_text() == "{}"


def test_reference_split_names_the_general_familys_checkpoints(tmp_path):
    """--reference-split: the general family's unseen test (or train, or all) checkpoints
    without listing them, the catalogue's split (the one Fig. 4 and g1-residual-general
    train and evaluate on); with --reference too, or without the family, refused by name."""
    from ressafe_jax.policies import split_specs
    from ressafe_jax.workflows.generalisation import references

    specs, train, test = references()
    assert evaluate_cli.reference_specs(None, "test") == [specs[i] for i in test]
    assert evaluate_cli.reference_specs(None, "train") == [specs[i] for i in train]
    assert evaluate_cli.reference_specs(None, "all") == specs
    assert set(evaluate_cli.reference_specs(None, "test")).isdisjoint(
        split_specs(Path("experiments/reference/general"))["train"])
    assert evaluate_cli.reference_specs(["a@1"], None) == ["a@1"]
    with pytest.raises(ConfigError, match="--reference-split: .* not both"):
        evaluate_cli.reference_specs(["a@1"], "test")
    with pytest.raises(ConfigError, match="--reference-split: no general checkpoints at"):
        evaluate_cli.reference_specs(None, "test", tmp_path / "none")
    with pytest.raises(SystemExit):
        evaluate_cli.main(["x", "--reference-split", "unseen"])


def test_cpu_runs_many_checkpoints_in_groups_of_one_shape(monkeypatch):
    """On a CPU the filters' evaluation runs 16 checkpoints as programs of 8 (XLA:CPU
    crashes on the one of 16): every group has one shape, and the rows come back in
    order, the padding dropped."""
    from ressafe_jax.evaluation import g1 as E

    shapes = []

    def run_group(refs):  # [P=2, C, K=1]: the reference index per (policy, checkpoint)
        shapes.append(len(refs))
        return {"ref": np.tile(np.asarray(refs, float)[None, :, None], (2, 1, 1))}

    monkeypatch.setattr(E, "CPU_REFERENCE_GROUP", 4)
    out = E._by_reference_groups(run_group, list(range(10)))
    assert shapes == [4, 4, 4]
    np.testing.assert_array_equal(out["ref"][1, :, 0], np.arange(10))
    shapes.clear()
    assert E._by_reference_groups(run_group, [3, 5])["ref"].shape == (2, 2, 1)
    assert shapes == [2]


def test_condition_lists_are_parsed_once_and_refused_by_field():
    """evaluate's and transfer's --conditions and the tasks' --eval-conditions share one
    parser: blanks and spaces dropped, an unknown or empty list refused by its field."""
    from ressafe_jax.evaluation.g1 import parse_conditions

    assert parse_conditions(" payload , no_payload,") == ("payload", "no_payload")
    with pytest.raises(ConfigError, match="--eval-conditions: pushed: expected some of"):
        parse_conditions("payload,pushed", "--eval-conditions")
    with pytest.raises(ConfigError, match="--conditions: none given"):
        parse_conditions(" , ")
    with pytest.raises(ConfigError, match="--conditions: pushed"):
        transfer_cli.main(["policy", "--conditions", "pushed"])


def test_episode_kick_is_the_fastest_kick_while_alive():
    """_episode_kick: per episode the kick components at the step of its fastest kick
    while alive; an episode that ended before any kick has none."""
    forward = jnp.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.3], [0.0, 0.0, 0.0], [0.0, -0.4, 0.5]])
    left = jnp.array([[0.0, 0.0, 0.0], [0.0, 0.2, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    alive = jnp.array([[1.0, 1.0, 1.0], [1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    kick = _episode_kick({"push_forward": forward, "push_left": left, "alive": alive})
    np.testing.assert_allclose(kick["kick_forward"], [0.3, -0.4, 0.0])
    np.testing.assert_allclose(kick["kick_left"], [0.0, 0.0, 0.0])


def test_statistics_keep_each_episodes_fall_tests_and_kick_step():
    """_statistics: per episode whether each fall test (cause_<test>) fired while it was
    alive, so at its fall and not after (a test firing on a step past the end is left out),
    and the step of its fastest kick."""
    T, B = 4, 3
    alive = jnp.array([[1.0, 1.0, 1.0], [1.0, 1.0, 1.0], [1.0, 0.0, 1.0], [1.0, 0.0, 1.0]])
    fell = jnp.zeros((T, B)).at[3, 0].set(1.0).at[1, 1].set(1.0)
    tilt = jnp.zeros((T, B)).at[3, 0].set(1.0).at[2, 1].set(1.0)  # ep 1: after its end
    anchor = jnp.zeros((T, B)).at[1, 1].set(1.0).at[3, 0].set(1.0)
    forward = jnp.zeros((T, B)).at[1, 0].set(0.4).at[0, 1].set(0.2).at[2, 2].set(-0.1)
    traj = {"alive": alive, "fell": fell, "e_pos_l_mm": jnp.ones((T, B)),
            "delta_norm": jnp.zeros((T, B)), "initial": {"payload_mass": jnp.zeros(B)},
            "push_forward": forward, "push_left": jnp.zeros((T, B)),
            "cause_tilt": tilt, "cause_anchor": anchor}
    out = jax.device_get(_statistics(traj, 0.5))
    np.testing.assert_array_equal(out["cause_tilt"], [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(out["cause_anchor"], [1.0, 1.0, 0.0])
    np.testing.assert_array_equal(out["kick_step"], [1, 0, 2])
    np.testing.assert_array_equal(out["steps"], [4, 2, 4])


def test_fall_causes_and_the_seconds_from_kick_to_fall():
    """fall_causes: the share of the fallen episodes at which each test fired (None with no
    fall); kick_table's seconds_to_fall: quartiles over the kicked episodes that fell only;
    kick_markdown prints both beside the kick table."""
    fell = np.array([1, 1, 0, 1, 0], bool)
    tests = {"tilt": np.array([1, 0, 1, 1, 0]), "contact": np.array([1, 1, 0, 0, 0])}
    causes = fall_causes(fell, tests)
    assert causes == pytest.approx({"tilt": 200 / 3, "contact": 200 / 3})
    assert fall_causes(np.zeros(5, bool), tests) is None
    forward = np.array([0.3, 0.0, 0.2, 0.4, 0.1])  # episode 1 fell unkicked
    delay = np.array([0.5, 9.0, 2.0, 1.5, 3.0])
    table = kick_table(fell, forward, np.zeros(5), delay)
    assert table["seconds_to_fall"] == pytest.approx({"p25": 0.75, "median": 1.0, "p75": 1.25})
    assert "seconds_to_fall" not in kick_table(fell, forward, np.zeros(5))
    assert "seconds_to_fall" not in kick_table(np.zeros(5, bool), forward, np.zeros(5), delay)
    row = {"push_no_payload": {"by_kick": table, "fall_causes_pct": causes}}
    text = kick_markdown([("filter", row)])
    assert "| policy | tilt | contact | kick to fall (s): p25 / median / p75 |" in text
    assert "| filter | 67 | 67 | 0.75 / 1.00 / 1.25 |" in text


def test_kick_table_bins_falls_by_direction_and_speed():
    """kick_table: kicked episodes only, 90-degree sectors (front, left, back, right) in
    the heading frame, speed bins of KICK_SPEED_EDGES; NaN where a cell has no episode;
    kick_markdown prints each pushed condition's cells as falls % (episodes)."""
    forward = np.array([0.05, 0.25, 0.0, -0.45, 0.0, 0.0, 0.6])
    left = np.array([0.0, 0.0, 0.15, 0.0, -0.35, 0.0, 0.0])
    fell = np.array([0, 1, 1, 1, 0, 1, 1], bool)
    table = kick_table(fell, forward, left)
    assert table["directions"] == ["front", "left", "back", "right"]
    assert table["speed_edges_mps"] == list(KICK_SPEED_EDGES)
    episodes, rate = np.array(table["episodes"]), np.array(table["fall_rate_pct"])
    assert episodes.sum() == 6  # the unkicked episode (index 5) is left out
    assert episodes[0, 0] == 1 and rate[0, 0] == 0.0  # front, 0.05 m/s, stood
    assert episodes[0, 2] == 1 and rate[0, 2] == 100.0  # front, 0.25 m/s, fell
    assert episodes[1, 1] == 1 and rate[1, 1] == 100.0  # left, 0.15 m/s
    assert episodes[2, 4] == 1 and rate[2, 4] == 100.0  # back, 0.45 m/s
    assert episodes[3, 3] == 1 and rate[3, 3] == 0.0  # right, 0.35 m/s
    assert episodes[0, 5] == 1  # past the last edge: the open bin
    assert np.isnan(rate[1, 0])
    assert kick_table(fell, np.zeros(7), np.zeros(7)) is None
    row = {"push_no_payload": {"by_kick": table}, "no_payload": {}}
    text = kick_markdown([("filter", row)])
    assert "Falls after a kick, pushed, w/o payload" in text
    assert "| filter | front | 0 (1) | - | 100 (1) | - | - | 100 (1) |" in text
    assert kick_markdown([("filter", {"no_payload": {}})]) == ""


def test_committed_kick_study_is_its_readme_table():
    """experiments/ressafe/push-kicks-cpu-300: every cell of the README's table (falls by
    the kick's direction and speed, 0.1-0.5 m/s) and its totals are those of results.json,
    and the kicks of 0.3-0.5 m/s to the front, left or right fell 81-88 % of their episodes
    for each policy, 26-28 % of all 300: more than half the Baseline's falls; on other
    episodes (seed777/) 80-84 %, 23.3-26.0 % of all, again more than half."""
    folder = Path("experiments/ressafe/push-kicks-cpu-300")
    data = json.loads((folder / "results.json").read_text())
    rows = {r["label"]: r["push_no_payload"] for r in data["rows"]}
    names = {"baseline-m0@37 alone": "the Baseline alone",
             "s0 + baseline-m0@37": "+ Table 1's residual",
             "calm_pull_weight=0.3-s0 + baseline-m0@37": "+ the full-state calm pull",
             "single-m0-safety50-s0": "Safety(50)"}
    readme = (folder.parent / "README.md").read_text()
    zone = [(d, b) for d in (0, 1, 3) for b in (3, 4)]  # front, left, right x 0.3-0.5 m/s
    for label, name in names.items():
        row = rows[label]
        table = row["by_kick"]
        rate, episodes = np.array(table["fall_rate_pct"]), np.array(table["episodes"])
        assert table["directions"] == list(KICK_DIRECTIONS) and episodes.sum() == 300
        cells = [" / ".join(f"{rate[d, b]:.0f}" for d in range(4)) for b in range(1, 5)]
        assert f"| {name} | {row['fall_rate_pct']:.1f} | " + " | ".join(cells) + " |" in readme
        falls = np.nan_to_num(rate) * episodes / 100
        zone_falls = sum(falls[c] for c in zone)
        assert 92 <= sum(episodes[c] for c in zone) <= 98
        assert 0.81 <= zone_falls / sum(episodes[c] for c in zone) <= 0.885
        assert 26 <= 100 * zone_falls / 300 < 28.5 and zone_falls / 300 > 0.487 / 2
    # seed777/: other episodes; the same kicks alone again fell more than half the
    # Baseline's falls, for every policy.
    other = json.loads((folder / "seed777" / "results.json").read_text())
    assert other["seed"] == 777 and other["episodes"] == 300
    rows = {r["label"]: r["push_no_payload"] for r in other["rows"]}
    baseline = rows["baseline-m0@37 alone"]["fall_rate_pct"]
    assert baseline == pytest.approx(42.0, abs=0.01)
    for label in names:
        table = rows[label]["by_kick"]
        episodes = np.array(table["episodes"])
        falls = np.nan_to_num(np.array(table["fall_rate_pct"])) * episodes / 100
        assert 86 <= sum(episodes[c] for c in zone) <= 93
        assert 0.80 <= sum(falls[c] for c in zone) / sum(episodes[c] for c in zone) <= 0.845
        share = 100 * sum(falls[c] for c in zone) / 300
        assert 23.3 <= share < 26.05 and share > baseline / 2


def test_evaluate_by_kick_prints_and_draws_the_kick_tables(monkeypatch, tmp_path, capsys):
    """evaluate --by-kick: the kick table printed after the main one, and with --out a
    kicks_<condition>.png for each pushed condition evaluated (the rows stand in for an
    evaluation: the flag's wiring, not the rollout, is under test)."""
    kicks = kick_table(np.array([1, 0], bool), np.array([0.35, -0.15]), np.array([0.0, 0.0]))
    row = {"kind": "g1-reference", "label": "ref", "policy": "ref",
           "push_no_payload": {"fall_rate_pct": 50.0, "episodes": 2, "e_pos_l_mm_mean": 1.0,
                               "e_pos_l_mm_std": 0.0, "per_motion": {0: {}}, "by_kick": kicks}}
    monkeypatch.setattr(evaluate_cli, "evaluate_dirs", lambda *args, **kwargs: [row])
    out = tmp_path / "eval"
    evaluate_cli.main(["ref", "--conditions", "push_no_payload", "--by-kick", "--out", str(out)])
    printed = capsys.readouterr().out
    assert "Falls after a kick, pushed, w/o payload" in printed
    assert "| ref | front | - | - | - | 100 (1) | - | - |" in printed
    assert "| ref | back | - | 0 (1) | - | - | - | - |" in printed
    assert (out / "kicks_push_no_payload.png").exists()
    assert "Falls after a kick" in (out / "results.md").read_text()


def test_fall_tests_and_push_interval_reach_every_evaluated_env(tmp_path):
    """evaluate --fall-tests: only the named fall tests end an episode; --push-interval:
    the seconds between the pushed conditions' kicks. Both reach tracking policies' env
    and a filter's base env alike (`evaluation_overrides`), and results.json records
    them; an unknown test, an empty list or an interval under a control step is refused
    by the field's name."""
    from ressafe_jax.evaluation.g1 import evaluation_overrides
    from ressafe_jax.policies import load_policy
    from ressafe_jax.tasks.g1_filter import DEFAULT_REFERENCE, filter_setup
    from ressafe_jax.workflows.evaluate import env_for

    for bad, what in (("tilt,anchr", "anchr"), (" , ", "none given")):
        with pytest.raises(ConfigError, match=f"--fall-tests: {what}: expected some of "
                                              "height, tilt, anchor, contact"):
            evaluate_cli.main([DEFAULT_REFERENCE, "--fall-tests", bad])
    with pytest.raises(ConfigError, match="--push-interval: must be >= 0.02"):
        evaluate_cli.main([DEFAULT_REFERENCE, "--push-interval", "0"])
    meta = load_policy(DEFAULT_REFERENCE)[1]
    own = env_for(meta, "trained")
    assert own.termination.anchor and own.termination.tilt and own.termination.height
    assert own.termination.contact and own.push.interval == 4.0
    chosen = env_for(meta, "trained", evaluation_overrides(("tilt", "height"), 6.0))
    t = chosen.termination
    assert (t.tilt, t.height, t.anchor, t.contact, chosen.push.interval) == (
        True, True, False, False, 6.0)
    base = filter_setup([DEFAULT_REFERENCE], [], evaluation=evaluation_overrides(
        ("contact",), 5.0))["env_config"]
    assert (base.termination.contact, base.termination.anchor, base.termination.tilt,
            base.push.interval) == (True, False, False, 5.0)
    rows = evaluate_cli.main([DEFAULT_REFERENCE, "--episodes", "2", "--conditions", "payload",
                              "--fall-tests", "height", "--push-interval", "6",
                              "--out", str(tmp_path)])
    data = json.loads((tmp_path / "results.json").read_text())
    assert data["fall_tests"] == ["height"] and rows[0]["fall_tests"] == ["height"]
    assert data["push_interval_s"] == 6.0 and rows[0]["push_interval_s"] == 6.0
    result = rows[0]["payload"]
    if result["fall_rate_pct"] > 0:  # (1 of the 2 episodes falls on this CPU)
        causes = result["fall_causes_pct"]
        assert set(causes) <= {"height", "nan"}  # the other tests are not even measured
        assert causes["height"] + causes["nan"] >= 100.0 - 1e-6  # each fall is one of them


def test_committed_fall_test_study_is_its_readme_table():
    """experiments/ressafe/push-kicks-cpu-300/fall-tests: the README's row of each policy is
    its two results.json's (falls, the tests that fired, the median seconds from the kick to
    the fall); all-four/ gives the kick study's totals again; without the anchor test
    (no-anchor/, recorded as such) at most ten falls of a policy's stand, so that none comes
    within the push target (half the Baseline's)."""
    folder = Path("experiments/ressafe/push-kicks-cpu-300")
    load = lambda name: {r["label"]: r["push_no_payload"] for r in json.loads(
        (folder / "fall-tests" / name / "results.json").read_text())["rows"]}
    every, loose = load("all-four"), load("no-anchor")
    assert json.loads((folder / "fall-tests/no-anchor/results.json").read_text())[
        "fall_tests"] == ["height", "tilt", "contact"]
    first = {r["label"]: r["push_no_payload"]["fall_rate_pct"]
             for r in json.loads((folder / "results.json").read_text())["rows"]}
    readme = (folder.parent / "README.md").read_text()
    names = {"baseline-m0@37 alone": "the Baseline alone",
             "s0 + baseline-m0@37": "+ Table 1's residual",
             "single-m0-safety50-s0": "Safety(50)"}
    for label, name in names.items():
        a, b = every[label], loose[label]
        assert a["fall_rate_pct"] == pytest.approx(first[label], abs=1e-6)
        ca, cb = a["fall_causes_pct"], b["fall_causes_pct"]
        assert ca["contact"] == cb["contact"] == 0.0 and "anchor" not in cb
        falls = lambda r: round(r["fall_rate_pct"] * r["episodes"] / 100)
        assert 0 <= falls(a) - falls(b) <= 10
        assert b["fall_rate_pct"] > loose["baseline-m0@37 alone"]["fall_rate_pct"] / 2
        row = (f"| {name} | {a['fall_rate_pct']:.1f} % ({falls(a)}) | {ca['anchor']:.0f} / "
               f"{ca['tilt']:.0f} / {ca['height']:.0f} | "
               f"{a['by_kick']['seconds_to_fall']['median']:.2f} | "
               f"{b['fall_rate_pct']:.1f} % ({falls(b)}) | {cb['tilt']:.0f} / {cb['height']:.0f} |")
        assert row in readme, row


def _capture_point_script():
    import importlib.util
    spec = importlib.util.spec_from_file_location("capture_point", "scripts/capture_point.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_capture_point_geometry():
    """scripts/capture_point.py's kernels: the hull of a square with a point inside is the
    square, counter-clockwise; the ray from a point inside to the edge; 0 from outside;
    v_crit = omega * that distance, from the capture point (the CoM moved by its velocity
    over omega), in the heading frame."""
    cp = _capture_point_script()
    square = np.array([[1.0, 1.0], [-1.0, -1.0], [0.2, 0.1], [1.0, -1.0], [-1.0, 1.0]])
    hull = cp.convex_hull(square)
    assert len(hull) == 4 and [0.2, 0.1] not in hull.tolist()
    with pytest.raises(SystemExit, match="no support polygon"):  # one edge of a foot down
        cp.convex_hull(np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0]]))
    x, y = hull[:, 0], hull[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) == pytest.approx(4.0)  # ccw
    assert cp.ray_to_edge(hull, np.array([0.5, 0.0]), np.array([1.0, 0.0])) == pytest.approx(0.5)
    diagonal = np.array([1.0, 1.0]) / np.sqrt(2)
    assert cp.ray_to_edge(hull, np.zeros(2), diagonal) == pytest.approx(np.sqrt(2))
    assert cp.ray_to_edge(hull, np.array([1.5, 0.0]), np.array([-1.0, 0.0])) == 0.0
    z = 9.81 / 4.0  # omega = 2 / s
    support = {"com": np.array([0.0, 0.0, z]), "com_velocity": np.array([0.4, 0.0, 0.0]),
               "polygon": hull, "heading": np.array([0.0, 1.0])}  # facing +y
    out = cp.critical_speeds(support, [0, 90, 270])
    assert out["omega_per_s"] == pytest.approx(2.0)
    # the capture point starts at (0.2, 0): a kick to the front (+y) has 1 m, one to the
    # left (-x) 1.2 m and one to the right (+x) 0.8 m before the edge
    assert [out["speeds_mps"][a] for a in (0.0, 90.0, 270.0)] == pytest.approx([2.0, 2.4, 1.6])
    assert cp.share_beyond(support, 1.0) == 0.0


def test_committed_capture_point_is_its_readme_table():
    """The kick study's capture point (experiments/ressafe/README.md) is what the script
    gives on the Baseline's clip at the push frame (4 s): one foot down (4 sole points),
    v_crit front / left / back / right as in the table, back the largest and left the
    smallest, and 72.3 % of the U(0, 0.5) m/s kicks beyond it."""
    cp = _capture_point_script()
    report = cp.main(["experiments/reference/baseline-m0/motion.npz"])
    assert report["frame"] == 200 and report["contacts"] == 4
    v = [report["capture_point"]["speeds_mps"][a] for a in (0.0, 90.0, 180.0, 270.0)]
    assert v[2] > v[3] > v[0] > v[1] > 0
    row = "| v_crit, the capture point (m/s) | " + " | ".join(f"{x:.3f}" for x in v) + " |"
    readme = Path("experiments/ressafe/README.md").read_text()
    assert row in readme
    share = 100 * report["kicks_beyond_capture"]
    assert f"{share:.1f} % of the kicks of U(0, 0.5) m/s" in readme and 60 < share < 80


def test_committed_kick_timing_study_is_its_readme_table():
    """experiments/ressafe/push-kicks-cpu-300/timing: each README row is its results.json
    (recorded with its --push-interval) beside the 4 s study's, with the capture point's
    share of the frame the kick lands on; the residual never reaches half the Baseline's
    falls, at any kick time."""
    cp = _capture_point_script()
    folder = Path("experiments/ressafe/push-kicks-cpu-300")
    readme = (folder.parent / "README.md").read_text()
    model = _scene_model()
    clip = np.load("experiments/reference/baseline-m0/motion.npz")["qpos"][0]
    runs = {"4.0 s (the pushed conditions)": (folder / "results.json", None),
            "5.0 s": (folder / "timing/at-5.0s/results.json", 5.0),
            "5.5 s": (folder / "timing/at-5.5s/results.json", 5.5)}
    for when, (path, interval) in runs.items():
        data = json.loads(path.read_text())
        assert data.get("push_interval_s") == interval and data["episodes"] == 300
        falls = {r["label"]: r["push_no_payload"]["fall_rate_pct"] for r in data["rows"]}
        alone, residual = falls["baseline-m0@37 alone"], falls["s0 + baseline-m0@37"]
        frame = round((interval or 4.0) / 0.02)
        support = cp.frame_support(model, clip, frame)
        share = 100 * cp.share_beyond(support, 0.5)
        row = (f"| {when} | {frame}, {support['contacts']} | {share:.1f} % | {alone:.1f} | "
               f"{residual:.1f} | {falls['single-m0-safety50-s0']:.1f} | "
               f"{residual / alone:.2f} |")
        assert row in readme, row
        assert residual > alone / 2


def test_committed_kick_timing_over_training_seeds():
    """timing/train-seeds: Table 1's three seeds kicked at 5 and 5.5 s, and Table 2's at 5.5 s,
    on the timing study's 300 episodes (its Baseline's falls, to the digit), each seed above
    half the Baseline's falls; the README's figures are these results.json's."""
    folder = Path("experiments/ressafe/push-kicks-cpu-300/timing")
    text = " ".join((folder.parents[1] / "README.md").read_text().split())
    seeds = ("s0", "s1", "s2")
    for run, t, when in (("at-5.0s", "5.0", "at 5 s"), ("at-5.5s", "5.5", "at 5.5 s"),
                         ("full-state-at-5.5s", "5.5", "at 5.5 s")):
        data = json.loads((folder / f"train-seeds/{run}/results.json").read_text())
        suffix = "-full-state" if run.startswith("full") else ""
        assert [r["policy"] for r in data["rows"]][:3] == [
            f"experiments/ressafe/residual-gpu-53M{suffix}{s}" for s in ("", "-s1", "-s2")]
        assert data["seed"] == 12345 and data["push_interval_s"] == float(t)
        assert data["episodes"] == 300
        falls = {r["label"]: r["push_no_payload"]["fall_rate_pct"] for r in data["rows"]}
        alone = falls.pop("baseline-m0@37 alone")
        single = json.loads((folder / f"at-{t}s/results.json").read_text())
        assert alone == {r["label"]: r["push_no_payload"]["fall_rate_pct"]
                         for r in single["rows"]}["baseline-m0@37 alone"]
        residual = [falls[f"{s} + baseline-m0@37"] for s in seeds]
        assert len(falls) == 3 and all(r > alone / 2 for r in residual)
        pct = ", ".join(f"{r:.1f}" for r in residual[:2]) + f" and {residual[2]:.1f} %"
        ratio = ", ".join(f"{r / alone:.2f}" for r in residual[:2])
        assert f"{when} {pct} ({ratio} and {residual[2] / alone:.2f} x" in text, when


def _scene_model():
    import mujoco

    from ressafe_jax.robot import constants as C
    return mujoco.MjModel.from_xml_path(str(C.SCENE_XML))


def test_committed_kick_timing_holds_on_other_episodes(capsys, tmp_path):
    """timing/seed777: the README's figures of the kicks at 5 and 5.5 s on other episodes are
    their results.json's, and there too the residual stays above half the Baseline's falls;
    scripts/plot_kicks.py prints a results.json's tables again (the kick study's results.md
    left the tree) and draws its figure."""
    folder = Path("experiments/ressafe/push-kicks-cpu-300")
    readme = (folder.parent / "README.md").read_text()
    figures = {}
    for t in ("5.0", "5.5"):
        data = json.loads((folder / f"timing/seed777/at-{t}s/results.json").read_text())
        assert data["seed"] == 777 and data["push_interval_s"] == float(t)
        falls = {r["label"]: r["push_no_payload"]["fall_rate_pct"] for r in data["rows"]}
        alone, residual = falls["baseline-m0@37 alone"], falls["s0 + baseline-m0@37"]
        assert residual > alone / 2
        figures[t] = (alone, residual, residual / alone, falls["single-m0-safety50-s0"])
    text = " ".join(readme.split())
    a, r, q, s50 = figures["5.0"]
    assert (f"at 5 s the Baseline {a:.1f} %, the residual {r:.1f} ({q:.2f} x), "
            f"Safety(50) {s50:.1f}") in text
    a, r, q, s50 = figures["5.5"]
    assert f"at 5.5 s {a:.1f}, {r:.1f} ({q:.2f} x) and {s50:.1f} %" in text
    import importlib.util
    spec = importlib.util.spec_from_file_location("plot_kicks", "scripts/plot_kicks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.main([str(folder / "results.json"), "--out", str(tmp_path / "kicks.png")])
    assert (tmp_path / "kicks.png").stat().st_size > 0
    printed = capsys.readouterr().out
    assert "| baseline-m0@37 alone | 48.67 | 300 |" in printed
    assert "| baseline-m0@37 alone | front | 0 (13) | 56 (18) | 94 (17) |" in printed
