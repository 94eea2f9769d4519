"""`python -m ressafe_jax.transfer`: native MuJoCo on a G1 model against MJX on the
project's. On the project's own model native MuJoCo reproduces MJX episode by episode
(the same falls, a few steps apart at most, and E_pos-l within 1 % where the clip is
played through),
for a tracking policy and for a filter; the shipped variant differs where it says it
does; a model without the G1's names is refused in one line naming what is missing."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from ressafe_jax.cli import transfer as transfer_cli
from ressafe_jax.config import ConfigError
from ressafe_jax.workflows import transfer

ROOT = Path(__file__).resolve().parents[1]
SCENE, VARIANT = ROOT / "g1_mjcf" / "scene.xml", ROOT / "g1_mjcf" / "scene_variant.xml"


def test_native_mujoco_on_the_project_model_reproduces_mjx_episode_by_episode(tmp_path):
    rows = transfer_cli.main(["experiments/ressafe/residual-gpu-53M",
                              "experiments/reference/baseline-m0", "--model", str(SCENE),
                              "--episodes", "2", "--conditions", "payload",
                              "--out", str(tmp_path)])
    mjx = [r for r in rows if r["simulator"] == "mjx"]
    native = [r for r in rows if r["simulator"] == "mujoco"]
    # the filter, the Baseline alone beside it, the Baseline as a tracking policy
    assert [r["kind"] for r in mjx] == ["g1-residual", "g1-reference", "g1-reference"]
    assert [r["label"] for r in native] == [r["label"] for r in mjx]
    for a, b in zip(native, mjx):
        ea, eb = a["payload"]["episodes_list"], b["payload"]["episodes_list"]
        # float64 C against float32 MJX: the same falls, a fall within a few steps, and
        # for the episodes played through E_pos-l within 1 %
        assert ea["fell"] == eb["fell"], a["label"]
        np.testing.assert_allclose(ea["steps"], eb["steps"], atol=5, err_msg=a["label"])
        through = ~np.asarray(ea["fell"])
        np.testing.assert_allclose(np.asarray(ea["e_pos_l_mm"])[through],
                                   np.asarray(eb["e_pos_l_mm"])[through], rtol=1e-2)
        assert a["pairing"]["payload"]["same_fall"] == 2
    assert native[0]["payload"]["delta_norm_mean"] > 0.1  # the filter corrects natively too
    assert (tmp_path / "transfer.json").is_file() and "same falls as MJX" in (
        tmp_path / "transfer.md").read_text()


def test_the_variant_differs_in_collision_integrator_solver_armature_and_damping():
    project, variant = (mujoco.MjModel.from_xml_path(str(p)) for p in (SCENE, VARIANT))
    transfer.check_model(variant, VARIANT)
    assert variant.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert (variant.opt.solver, variant.opt.cone) != (project.opt.solver, project.opt.cone)
    np.testing.assert_allclose(variant.dof_armature[6:] / project.dof_armature[6:], 1.3,
                               rtol=1e-4)  # the MJCF keeps 6 digits
    assert np.all(variant.dof_damping[6:] > 0) and np.all(project.dof_damping[6:] == 0)
    robot = variant.geom_bodyid > 0
    assert (variant.geom_contype[robot] > 0).sum() > 30 and variant.nexclude > 0
    assert (project.geom_contype[robot] > 0).sum() == 0


def test_a_model_without_the_g1s_names_is_refused_in_one_line(tmp_path):
    text = SCENE.read_text().replace('<include file="g1.xml"/>', '<include file="robot.xml"/>')
    robot = (SCENE.parent / "g1.xml").read_text().replace('"left_knee_joint"', '"knee_l"')
    (tmp_path / "robot.xml").write_text(robot.replace('joint="left_knee_joint"',
                                                      'joint="knee_l"'))
    (tmp_path / "scene.xml").write_text(text)
    with pytest.raises(ConfigError, match="no joint 'left_knee_joint'") as err:
        transfer.NativeModel(tmp_path / "scene.xml")
    assert len(str(err.value).splitlines()) == 1
    with pytest.raises(FileNotFoundError, match="--model"):
        transfer.NativeModel(tmp_path / "missing.xml")


def test_committed_transfer_over_seeds_is_what_results_md_states():
    """experiments/transfer/residual-gpu-53M-s0-s2-1000: 1000 episodes per condition, the
    three seeds of Table 1's ResSafe on the variant, each seed's loaded falls at most twice
    its MJX figure and at most a quarter of the Baseline's on the variant (the targets
    RESULTS.md reports met), and the falls it prints."""
    data = json.loads((ROOT / "experiments/transfer/residual-gpu-53M-s0-s2-1000/"
                       "transfer.json").read_text())
    assert data["episodes"] == 1000 and data["models"] == ["g1_mjcf/scene_variant.xml"]
    falls = {(r["label"].split(" ")[0], r["simulator"]): r["payload"]["fall_rate_pct"]
             for r in data["rows"]}
    unloaded = {(r["label"].split(" ")[0], r["simulator"]): r["no_payload"]["fall_rate_pct"]
                for r in data["rows"]}
    assert all(r["payload"]["episodes"] == 1000 for r in data["rows"])
    baseline = falls[("single-m0-baseline-s0", "mujoco")]
    table = (ROOT / "experiments/RESULTS.md").read_text()
    for seed in ("s0", "s1", "s2"):
        mjx, variant = falls[(seed, "mjx")], falls[(seed, "mujoco")]
        assert f"seed {seed[1]} | {mjx:.1f} / " in table and f"| **{variant:.1f}** / " in table
        assert (f"| Baseline + ResSafe seed {seed[1]} | {mjx:.1f} / "
                f"{unloaded[(seed, 'mjx')]:.1f} % | **{variant:.1f}** / "
                f"{unloaded[(seed, 'mujoco')]:.1f} % |") in table
        assert variant <= 2 * mjx and variant <= baseline / 4
    assert f"| {baseline:.1f} / " in table


def test_committed_full_state_pull_transfer_is_its_readme_table_and_meets_the_targets():
    """experiments/transfer/calm-pull-full-state-200: g1-residual-minimal's three seeds on the
    variant, each seed's loaded falls at most twice its MJX figure and at most a quarter of
    the Baseline's on the variant; every README cell is the file's."""
    data = json.loads((ROOT / "experiments/transfer/calm-pull-full-state-200/transfer.json")
                      .read_text())
    readme = " ".join((ROOT / "experiments/transfer/README.md").read_text().split())
    assert data["episodes"] == 200 and data["models"] == ["g1_mjcf/scene_variant.xml"]
    rows = {(r["label"].split(" ")[0], r["simulator"]): r for r in data["rows"]}
    falls = lambda r: " / ".join(f"{r[c]['fall_rate_pct']:.1f}" for c in ("payload",
                                                                        "no_payload"))
    baseline = rows[("baseline-m0@37", "mujoco")]
    for seed in range(3):
        mjx, variant = (rows[(f"calm_pull_weight=0.3-s{seed}", s)] for s in ("mjx", "mujoco"))
        assert variant["payload"]["fall_rate_pct"] <= 2 * mjx["payload"]["fall_rate_pct"]
        assert variant["payload"]["fall_rate_pct"] <= baseline["payload"]["fall_rate_pct"] / 4
        same = ", ".join(f"{variant['pairing'][c]['same_fall']} / 200"
                         for c in ("payload", "no_payload"))
        tracking = " / ".join(f"{variant[c]['e_pos_l_mm_mean']:.1f}"
                              for c in ("payload", "no_payload"))
        line = (f"| Baseline + pull seed {seed} | {falls(mjx)} % | "
                f"**{variant['payload']['fall_rate_pct']:.1f}** / "
                f"{variant['no_payload']['fall_rate_pct']:.1f} % | {tracking} mm | {same} |")
        assert line in readme, line
    assert f"| the Baseline alone | {falls(rows[('baseline-m0@37', 'mjx')])} % | " \
           f"{falls(baseline)} % |" in readme


def test_committed_pushed_transfer_is_its_readme_table_and_its_baseline_rows_agree():
    """experiments/transfer/pushed-200: the falls its README prints, and the Baseline alone,
    beside each of the two filters on the same episodes, the same episode by episode in
    native MuJoCo (each env's own warm start)."""
    data = json.loads((ROOT / "experiments/transfer/pushed-200/transfer.json").read_text())
    readme = (ROOT / "experiments/transfer/README.md").read_text()
    conditions = ("push_payload", "push_no_payload")
    for r in data["rows"]:
        assert all(r[c]["episodes"] == 200 for c in conditions)
    alone = [r for r in data["rows"] if r["kind"] == "g1-reference"]
    for simulator in ("mjx", "mujoco"):
        a, b = (r for r in alone if r["simulator"] == simulator)
        assert all(a[c]["episodes_list"] == b[c]["episodes_list"] for c in conditions)
    names = {"experiments/ressafe/residual-gpu-53M": "Baseline + ResSafe (seed 0)",
             "experiments/ressafe/residual-gpu-51M-full-state":
                 "Baseline + full-state ResSafe (seed 0)",
             "experiments/reference/baseline-m0@37": "the Baseline alone"}
    for policy, name in names.items():
        rows = {r["simulator"]: r for r in data["rows"] if r["policy"] == policy}
        cells = [" / ".join(f"{rows[s][c]['fall_rate_pct']:.1f}" for c in conditions) + " %"
                 for s in ("mjx", "mujoco")]
        assert f"| {name} | {cells[0]} | {cells[1]} |" in readme, name


def test_a_native_step_does_not_depend_on_the_env_stepped_before_it():
    """The native model's one MjData serves every env of the batch in turn: an env's step
    must be the same whether another env (here a falling one) was stepped before it or not.
    The solver's warm start is each env's own, carried in its state."""
    native = transfer.NativeModel(VARIANT)  # whole-body contacts: the solver works
    m = mujoco.MjModel.from_xml_path(str(SCENE))
    key = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, key, 0)
    servos = native.act_idx
    fields = {"body_mass": m.body_mass, "body_ipos": m.body_ipos,
              "body_inertia": m.body_inertia, "pair_friction": m.pair_friction,
              "kp": native.model.actuator_gainprm[servos, 0],
              "kv": -native.model.actuator_biasprm[servos, 2],
              "force_limit": native.model.actuator_forcerange[servos, 1]}
    qpos, qvel = key.qpos.astype(np.float32), np.zeros(m.nv, np.float32)
    ctrl, warm = qpos[7:].copy(), np.zeros(m.nv, np.float32)
    tilted = qpos.copy()
    tilted[2], tilted[3:7] = 0.5, [0.9, 0.3, 0.3, 0.0]
    alone = native.step(qpos, qvel, ctrl, warm, fields)
    native.step(tilted, qvel + 1.0, ctrl + 0.3, warm, fields)  # another env
    after_another = native.step(qpos, qvel, ctrl, warm, fields)
    for a, b in zip(alone, after_another):
        np.testing.assert_array_equal(a, b)
    assert np.any(alone[3] != 0)  # the warm start it hands back is the env's own


def test_the_table_tells_apart_members_of_two_runs_that_share_a_label():
    row = lambda policy, label: {"policy": policy, "label": label, "model": "project",
                                 "simulator": "mjx", "payload": {
                                     "fall_rate_pct": 1.0, "e_pos_l_mm_mean": 30.0,
                                     "delta_norm_mean": 0.5}}
    rows = [row("runs/a", "s0 + ref"), row("refs/ref", "ref alone"),
            row("runs/b", "s0 + ref"), row("refs/ref", "ref alone")]
    assert transfer.policy_names(rows) == ["a: s0 + ref", "ref alone", "b: s0 + ref",
                                           "ref alone"]
    assert "| b: s0 + ref | project | mjx | 1.0 | 30.0 | 0.500 |  |" in transfer.table(
        rows, ["payload"])
    # the agreement with MJX follows the conditions' order, not the JSON's sorted keys
    native = {**row("runs/a", "s0 + ref"), "simulator": "mujoco",
              "no_payload": {"fall_rate_pct": 0.0, "e_pos_l_mm_mean": 20.0,
                             "delta_norm_mean": 0.1},
              "pairing": {"no_payload": {"same_fall": 9, "episodes": 10},
                          "payload": {"same_fall": 7, "episodes": 10}}}
    assert transfer.table([native], ["payload", "no_payload"]).rstrip().endswith(
        "| 7/10, 9/10 |")
