"""`python -m ressafe_jax.generalisation` (the paper's Fig. 4) without training: the
8/8 split of the committed general checkpoints, the two members' reference masks,
fig4.json's means and targets from result rows, the figure, and bad input refused
before anything compiles."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ressafe_jax import results
from ressafe_jax.cli import generalisation as G_cli
from ressafe_jax.config import ConfigError
from ressafe_jax.plots import generalisation_figure
from ressafe_jax.workflows import generalisation as G


def test_references_split_the_committed_general_checkpoints():
    specs, train, test = G.references()
    assert len(specs) == 16 and train == list(range(8)) and test == list(range(8, 16))
    assert all(s.startswith("experiments/reference/general/") and "@" in s for s in specs)
    assert len(set(specs)) == 16


def test_members_mask_their_training_checkpoints():
    single, multi = G.members(16, list(range(8)), single=3, seed=7)
    assert (single.label, multi.label) == ("single", "multi")
    assert single.seed == multi.seed == 7
    np.testing.assert_array_equal(single.hparams["filter"]["reference_mask"],
                                  np.eye(16, dtype=np.float32)[3])
    np.testing.assert_array_equal(multi.hparams["filter"]["reference_mask"],
                                  (np.arange(16) < 8).astype(np.float32))
    assert single.info["trained_on"] == [3] and multi.info["trained_on"] == list(range(8))
    with pytest.raises(ConfigError, match="--single: 9 is not a train checkpoint"):
        G.members(16, list(range(8)), single=9, seed=0)


def _rows(kind_falls: dict[str, tuple[list[float], list[float]]], trained_on: dict):
    """Result rows as the pipeline's evaluation writes them: one per (member,
    checkpoint), member None for a checkpoint alone."""
    rows = []
    for member, (payload, no_payload) in kind_falls.items():
        for r, (fp, fn) in enumerate(zip(payload, no_payload)):
            rows.append({"member": member, "reference_index": r,
                         "trained_on": trained_on.get(member, []),
                         "payload": {"fall_rate_pct": fp}, "no_payload": {"fall_rate_pct": fn}})
    return rows


# Four checkpoints (train 0, 1; test 2, 3): fall rates (with, without payload).
FALLS = {None: ([90, 90, 80, 100], [40, 40, 60, 40]),
         "single": ([10, 50, 60, 80], [0, 20, 30, 30]),
         "multi": ([10, 10, 20, 30], [0, 0, 10, 30])}
TRAINED_ON = {"single": [0], "multi": [0, 1]}


def test_the_checkpoints_alone_come_from_one_kind_whatever_the_join_order():
    """summarize: where two kinds carry their own rows of the checkpoints alone (a kind
    joined from another call, on other episodes), the residual's are the table and the
    motion splits, in either order of the kinds; without the residual, the DH's."""
    specs, train, test = [f"c{i}@1" for i in range(4)], [0, 1], [2, 3]
    split = lambda r: {**r, "splits": {s: {c: r[c] for c in G.CONDITIONS}
                                       for s in ("train_motions", "held_out_motions")}}
    rows = [split(r) for r in _rows(FALLS, TRAINED_ON)]
    dh = [split({**r, "payload": {"fall_rate_pct": 0.0}}) if r["member"] is None else r
          for r in rows]
    own = [r["payload"]["fall_rate_pct"] for r in rows if r["member"] is None]
    for order in ({"residual": rows, "dh": dh}, {"dh": dh, "residual": rows}):
        summary = G.summarize(order, specs, train, test)
        assert summary["fall_rate_pct"]["reference"]["payload"] == own
        splits = summary["motion_splits"]["reference"]["all_checkpoints"]["train_motions"]
        assert splits["payload"] == pytest.approx(np.mean(own))
    assert G.summarize({"dh": dh}, specs, train, test)["fall_rate_pct"]["reference"][
        "payload"] == [0.0] * 4
    kept = G.one_reference({"dh": dh, "residual": rows})
    assert all(r["member"] is not None for r in kept["dh"]) and kept["residual"] == rows


def test_summary_means_and_targets():
    specs, train, test = [f"c{i}@1" for i in range(4)], [0, 1], [2, 3]
    rows = _rows(FALLS, TRAINED_ON)
    dh = _rows({"multi": ([0, 0, 30, 40], [0, 0, 10, 10])}, {"multi": [0, 1]})
    summary = G.summarize({"residual": rows, "dh": dh}, specs, train, test)
    assert summary["fall_rate_pct"]["residual-single"]["payload"] == [10, 50, 60, 80]
    assert summary["fall_rate_pct"]["reference"]["no_payload"] == [40, 40, 60, 40]
    unseen = summary["mean_unseen_test_pct"]
    assert unseen["residual-multi"] == {"payload": 25.0, "no_payload": 20.0}
    assert unseen["reference"] == {"payload": 90.0, "no_payload": 50.0}
    # "untrained": every checkpoint the member did not train with (single: 1, 2, 3).
    assert summary["mean_untrained_pct"]["residual-single"]["payload"] == pytest.approx(190 / 3)
    assert summary["mean_untrained_pct"]["reference"]["payload"] == 90.0
    targets = summary["targets"]
    assert targets["half_of_single_payload"]          # 25 <= 0.5 * 70
    assert not targets["half_of_single_no_payload"]   # 20 > 0.5 * 30
    assert targets["half_of_references_payload"]      # 25 <= 0.5 * 90
    assert targets["half_of_references_no_payload"]   # 20 <= 0.5 * 50
    assert targets["no_new_falls_no_payload"]         # 20 <= 50 + 1
    assert targets["below_dh_multi_payload"]          # 25 < 35
    assert not targets["below_dh_multi_no_payload"]   # 20 > 10
    json.dumps(summary)  # fig4.json is plain JSON


def test_summary_without_dh_states_only_its_targets():
    specs, train, test = ["a@1", "b@1"], [0], [1]
    rows = _rows({None: ([90, 90], [50, 50]), "single": ([50, 60], [30, 40]),
                  "multi": ([40, 30], [20, 10])}, {"single": [0], "multi": [0]})
    targets = G.summarize({"residual": rows}, specs, train, test)["targets"]
    assert set(targets) == {f"half_of_{w}_{c}" for w in ("single", "references")
                            for c in ("payload", "no_payload")} | {"no_new_falls_no_payload"}


def test_figure_is_written(tmp_path):
    specs, train, test = [f"c{i}@1" for i in range(4)], [0, 1], [2, 3]
    rows = _rows(FALLS, TRAINED_ON)
    summary = G.summarize({"residual": rows}, specs, train, test)
    generalisation_figure(summary, tmp_path / "fig" / "fig4.png")
    assert (tmp_path / "fig" / "fig4.png").stat().st_size > 10_000


@pytest.mark.parametrize("argv, message", [
    (["--kinds", "residual,ppo"], "--kinds: residual and/or dh"),
    (["--kinds", ","], "--kinds: residual and/or dh"),
    (["--reference", "experiments/reference/baseline-m0"], "--reference: the experiment"),
    (["--single", "12"], "--single: 12 is not a train checkpoint"),
    (["--reevaluate", "experiments/generalisation/fig4-gpu-51M-train"],
     "--eval-episodes: --reevaluate needs"),
])
def test_bad_input_is_refused_before_training(tmp_path, argv, message):
    with pytest.raises(ConfigError, match=message):
        G_cli.main([*argv, "--root", str(tmp_path), "--preset", "cpu", "--no-progress"])
    assert not any(tmp_path.iterdir())


def _finished_run(folder, specs, episodes):
    """A kind's run folder as the pipeline leaves it (config.json, results.json)."""
    refs = [{"path": s.split("@")[0], "step": int(s.split("@")[1])} for s in specs]
    config = {"eval_episodes": episodes, "task_meta": {"references": refs}}
    folder.mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps(config))
    results.write(folder / "results.json", _rows(FALLS, TRAINED_ON), config=config)


def test_a_kind_finished_by_an_earlier_call_joins_and_must_be_paired(tmp_path):
    specs = [f"c{i}@1" for i in range(4)]
    _finished_run(tmp_path / "residual", specs, episodes=500)
    assert G.finished_kind(tmp_path / "dh", specs, 500) is None
    prior = G.finished_kind(tmp_path / "residual", specs, 500)
    assert prior["rows"] == _rows(FALLS, TRAINED_ON)
    assert G.finished_kind(tmp_path / "residual", specs, None)["rows"] == prior["rows"]
    with pytest.raises(ConfigError, match="--eval-episodes: .* 500 episodes"):
        G.finished_kind(tmp_path / "residual", specs, 1000)
    with pytest.raises(ConfigError, match="--general: .* other checkpoints"):
        G.finished_kind(tmp_path / "residual", specs[:3] + ["c9@1"], 500)
    with pytest.raises(ConfigError, match="--eval-episodes: residual .* 500 episodes, "
                                          "this call on 200"):
        G.check_paired(prior, 200)  # this call's run, fewer episodes
    G.check_paired(prior, 500)


def test_reevaluate_maps_evaluate_rows_and_never_overwrites(tmp_path, monkeypatch):
    """`--reevaluate`: a finished kind's exports evaluated again through `evaluate`, with
    the pipeline's seed, every checkpoint alone beside them; rows as the pipeline's.
    (On the CPU the re-evaluation of a tiny run gave its pipeline rows exactly.)"""
    specs = [f"c{i}@1" for i in range(2)]
    src = tmp_path / "src" / "residual"
    for label in ("single", "multi"):
        (src / "policies" / label / "checkpoints").mkdir(parents=True)
    members = [{"label": "single", "seed": 4, "info": {"trained_on": [0]}},
               {"label": "multi", "seed": 4, "info": {"trained_on": [0, 1]}}]
    refs = [{"path": f"c{i}", "step": 1} for i in range(2)]
    (src / "config.json").write_text(json.dumps({"members": members, "eval_episodes": 50,
                                                 "task_meta": {"references": refs}}))
    calls = []

    def fake_evaluate_dirs(dirs, episodes, seed, references, with_reference, conditions):
        calls.append((dirs, episodes, seed, references, with_reference, conditions))
        res = {"fall_rate_pct": 10.0, "e_pos_l_mm_mean": 40.0, "e_pos_l_mm_std": 5.0,
               "delta_norm_mean": 0.1, "intervention_pct": 2.0, "episodes": episodes}
        # as evaluate writes them: `policy` the folder evaluated (a reference's name alone)
        rows = [{"kind": "g1-residual", "policy": d, "label": f"{Path(d).name} + c{r}",
                 "reference_index": r, "payload": res, "no_payload": res}
                for d in dirs for r in (0, 1)]
        return rows + [{"kind": "g1-reference", "policy": references[r],
                        "label": f"c{r} alone", "reference_index": r,
                        "payload": res, "no_payload": res} for r in (0, 1)]

    monkeypatch.setattr(G, "evaluate_dirs", fake_evaluate_dirs)
    rows = G.reevaluate(tmp_path / "src", "residual", specs, 1000, tmp_path / "new")
    assert calls == [([str(src / "policies" / "single"), str(src / "policies" / "multi")],
                      1000, 12345, specs, True, G.ALL_CONDITIONS)]
    by = {(r["member"], r["reference_index"]): r for r in rows}
    assert by[("multi", 1)]["trained_on"] == [0, 1] and by[("multi", 1)]["seed"] == 4
    assert by[("single", 0)]["trained_on"] == [0] and by[(None, 1)]["label"] == "c1 alone"
    saved = json.loads((tmp_path / "new" / "residual" / "results.json").read_text())
    assert saved["config"]["eval_episodes"] == 1000
    assert saved["config"]["reevaluated_from"] == str(src) and saved["rows"] == rows
    assert (tmp_path / "new" / "residual" / "results.md").exists()
    with pytest.raises(FileExistsError, match="exists"):
        G.reevaluate(tmp_path / "src", "residual", specs, 1000, tmp_path / "new")
    with pytest.raises(ConfigError, match="--general: .* other checkpoints"):
        G.reevaluate(tmp_path / "src", "residual", ["c0@1", "c9@1"], 1000, tmp_path / "x")
    with pytest.raises(ConfigError, match="--reevaluate: .* no config.json"):
        G.reevaluate(tmp_path / "src", "dh", specs, 1000, tmp_path / "new")
    (src / "policies" / "multi" / "checkpoints").rmdir()
    with pytest.raises(ConfigError, match="--reevaluate: no exported policy at .*multi"):
        G.reevaluate(tmp_path / "src", "residual", specs, 1000, tmp_path / "other")


_META = {"env_steps": 500.0, "kind": "g1-residual"}  # of every export in these tests


def _evaluation(folder, specs, steps, seed=12345, episodes=1000,
                conditions=("payload", "no_payload"), dynamics="trained", alone=True,
                push_cap=0.5, kind="g1-residual"):
    """An `evaluate --out folder` of two exports (GPU paths) around `specs`, with an
    extra row of another export of `multi` (other env steps) to be left out, and the
    checkpoints alone unless not `alone`; the exports are of `kind`."""
    res = {"fall_rate_pct": 10.0, "episodes": episodes}
    splits = {s: {c: res for c in conditions} for s in ("train_motions", "held_out_motions")}
    row = lambda kind, policy, r, **kw: {"kind": kind, "policy": policy, "reference": specs[r],
                                         "reference_index": r, "label": f"{policy} {r}",
                                         **{c: res for c in conditions}, "splits": splits,
                                         **kw}
    rows = [row(kind, f"build/gpu/policies/{m}", r, env_steps=float(steps))
            for m in ("single", "multi") for r in range(len(specs))]
    rows.append(row("g1-residual", "build/old/policies/multi", 0, env_steps=1.0))
    rows += [row("g1-reference", specs[r], r) for r in range(len(specs)) if alone]
    results.write(folder / "results.json", rows, seed=seed, episodes=episodes,
                  conditions=list(conditions), dynamics=dynamics, push_vmax=0.0,
                  push_cap=push_cap)
    return rows


def test_rows_of_an_evaluation_stand_for_a_reevaluation_and_are_checked(tmp_path, monkeypatch):
    """--rows-from: an `evaluate --out` of the run's exports made elsewhere (on a GPU)
    gives the re-evaluation's rows, each filter row renamed to the run's export, also
    split over two evaluations; another seed, episode count, condition set, export or a
    missing pair is refused by name."""
    specs = ["c0@1", "c1@1"]
    dirs = [tmp_path / "run" / "policies" / m for m in ("single", "multi")]
    monkeypatch.setattr(G.checkpoint, "read_meta", lambda d: _META)
    _evaluation(tmp_path / "ev", specs, steps=500)
    rows = G.rows_of_evaluation([tmp_path / "ev"], dirs, specs, 1000, ("payload", "no_payload"))
    assert len(rows) == 6  # 2 exports x 2 checkpoints + 2 checkpoints alone; the old one out
    assert {r["policy"] for r in rows if r["kind"] != "g1-reference"} == set(map(str, dirs))
    only = G.rows_of_evaluation([tmp_path / "ev"], dirs, specs, 1000, ("payload",))
    assert all("no_payload" not in r for r in only)
    cases = [({"seed": 7}, "--rows-from: .* 1000 episodes with seed 7; expected 1000 with "
                           "seed 12345"),
             ({"episodes": 50}, "50 episodes"),
             ({"conditions": ("payload",)}, "has no no_payload condition"),
             ({"dynamics": "nominal"}, "evaluated with .*'nominal'.* --dynamics trained")]
    for i, (kw, message) in enumerate(cases):
        _evaluation(tmp_path / f"bad{i}", specs, steps=500, **kw)
        with pytest.raises(ConfigError, match=message):
            G.rows_of_evaluation([tmp_path / f"bad{i}"], dirs, specs, 1000, G.CONDITIONS)
    _evaluation(tmp_path / "other", specs, steps=400)  # other exports of the same members
    with pytest.raises(ConfigError, match="no row of multi around c0@1 .* env steps 500"):
        G.rows_of_evaluation([tmp_path / "other"], dirs, specs, 1000, G.CONDITIONS)
    with pytest.raises(ConfigError, match="no row of the checkpoint alone around c2@1"):
        G.rows_of_evaluation([tmp_path / "ev"], dirs, [*specs, "c2@1"], 1000, G.CONDITIONS)
    _evaluation(tmp_path / "filters", specs, steps=500, alone=False)
    with pytest.raises(ConfigError, match="no row of the checkpoint alone around c0@1"):
        G.rows_of_evaluation([tmp_path / "filters"], dirs, specs, 1000, G.CONDITIONS)
    split = G.rows_of_evaluation([tmp_path / "filters", tmp_path / "other"], dirs, specs,
                                 1000, G.CONDITIONS)  # the checkpoints alone from another
    assert len(split) == 6 and sum(r["kind"] == "g1-reference" for r in split) == 2
    assert len(G.rows_of_evaluation([tmp_path / "ev"] * 2, dirs, specs, 1000,
                                    G.CONDITIONS)) == 6  # a pair's first row counts
    # the DH's members have the residual's names and env steps: its rows never stand in
    _evaluation(tmp_path / "dh", specs, steps=500, conditions=G.CONDITIONS, kind="g1-dh")
    _evaluation(tmp_path / "res", specs, steps=500, alone=False)
    with pytest.raises(ConfigError, match="no row of multi around c0@1"):
        G.rows_of_evaluation([tmp_path / "dh"], dirs, specs, 1000, G.CONDITIONS)
    mixed = G.rows_of_evaluation([tmp_path / "dh", tmp_path / "res"], dirs, specs, 1000,
                                 G.CONDITIONS)
    assert {r["kind"] for r in mixed} == {"g1-residual", "g1-reference"}
    monkeypatch.undo()
    with pytest.raises(ConfigError, match="--rows-from: only with --reevaluate"):
        G_cli.main(["--rows-from", str(tmp_path / "ev"), "--root", str(tmp_path / "x")])


def test_push_conditions_join_from_another_evaluation_and_reach_fig4(tmp_path, monkeypatch):
    """The push conditions evaluated in a second call join each pair's rows (also per
    motion split), reach fig4.json's table and fig4.png's rows; a push evaluation at
    another cap, or a pair without them, is refused by name."""
    specs, pushed = ["c0@1", "c1@1"], ("push_payload", "push_no_payload")
    dirs = [tmp_path / "run" / "policies" / m for m in ("single", "multi")]
    monkeypatch.setattr(G.checkpoint, "read_meta", lambda d: _META)
    _evaluation(tmp_path / "ev", specs, steps=500)
    _evaluation(tmp_path / "push", specs, steps=500, conditions=pushed)
    every = ("payload", "no_payload", *pushed)
    rows = G.rows_of_evaluation([tmp_path / "ev", tmp_path / "push"], dirs, specs, 1000, every)
    assert len(rows) == 6 and all(set(every) <= set(r) for r in rows)
    assert all(set(r["splits"]["held_out_motions"]) == set(every) for r in rows)
    with pytest.raises(ConfigError, match="has no push_payload, push_no_payload condition"):
        G.rows_of_evaluation([tmp_path / "ev"], dirs, specs, 1000, every)
    _evaluation(tmp_path / "push_alone", specs, steps=400, conditions=pushed)
    with pytest.raises(ConfigError, match="no row of multi around c0@1 under push_payload"):
        G.rows_of_evaluation([tmp_path / "ev", tmp_path / "push_alone"], dirs, specs, 1000,
                             every)  # its filters are other exports: only the checkpoints
    _evaluation(tmp_path / "fast", specs, steps=500, conditions=pushed, push_cap=1.0)
    with pytest.raises(ConfigError, match="pushed at 1.0 m/s .* the training cap, 0.5"):
        G.rows_of_evaluation([tmp_path / "ev", tmp_path / "fast"], dirs, specs, 1000, every)
    for r in rows:
        r["member"] = None if r["kind"] == "g1-reference" else Path(r["policy"]).name
        r["trained_on"] = [0]
    summary = G.summarize({"residual": rows}, specs, [0], [1])
    assert set(summary["fall_rate_pct"]["residual-multi"]) == set(every)
    assert set(summary["motion_splits"]["reference"]["all_checkpoints"]["train_motions"]) \
        == set(every)
    assert generalisation_figure(summary, tmp_path / "fig4.png").axes[7].get_title() \
        .startswith("(b) trained with the 8 train checkpoints, pushed, without payload")
    # fig4.json keeps its keys sorted: the panels keep their order when drawn from it
    saved = json.loads(json.dumps(summary, sort_keys=True))
    titles = [ax.get_title() for ax in generalisation_figure(saved, tmp_path / "s.png").axes]
    assert [t.split(", ", 1)[1].split(":")[0] for t in titles[::2]] == [
        "with payload", "without payload", "pushed, with payload", "pushed, without payload"]
    short = {k: v for k, v in rows[-1].items() if k not in pushed}
    less = G.summarize({"residual": [*rows[:-1], short]}, specs, [0], [1])
    # a row without them: the table without them
    assert set(less["fall_rate_pct"]["reference"]) == {"payload", "no_payload"}


def test_rows_of_an_evaluation_in_another_checkpoint_order_take_the_summarys_indices(
        tmp_path, monkeypatch):
    """evaluate numbers its checkpoints in its own --reference order (a glob's, not the
    split's train-then-test): the rows taken from it are renumbered to `specs`, so that
    fig4.json's train and test means are over the right checkpoints; a row whose index
    names another checkpoint is refused by the summary."""
    specs = ["c0@1", "c1@1", "c2@1"]
    dirs = [tmp_path / "run" / "policies" / m for m in ("single", "multi")]
    monkeypatch.setattr(G.checkpoint, "read_meta", lambda d: _META)
    evaluated = [specs[2], specs[0], specs[1]]  # the order evaluate was given
    _evaluation(tmp_path / "ev", evaluated, steps=500)
    rows = G.rows_of_evaluation([tmp_path / "ev"], dirs, specs, 1000, G.CONDITIONS)
    assert all(specs[r["reference_index"]] == r["reference"] for r in rows)
    assert {r["reference_index"] for r in rows if r["reference"] == "c2@1"} == {2}
    for r in rows:
        r["member"] = None if r["kind"] == "g1-reference" else Path(r["policy"]).name
        r["payload"] = {**r["payload"],
                                         "fall_rate_pct": 90.0 if r["reference"] == "c2@1"
                                         else 10.0}
    summary = G.summarize({"residual": rows}, specs, [0, 1], [2])
    assert summary["mean_unseen_test_pct"]["reference"]["payload"] == 90.0
    wrong = [{**r, "reference_index": (r["reference_index"] + 1) % 3} for r in rows]
    with pytest.raises(ValueError, match="of c2@1 has reference_index 0, .* is c0@1"):
        G.summarize({"residual": wrong}, specs, [0, 1], [2])


def test_a_finished_kinds_folder_gives_its_checkpoints_alone_to_rows_from(tmp_path,
                                                                          monkeypatch):
    """--rows-from also takes a finished kind's folder (the pipeline's results file: its
    rows and config): its checkpoints alone join an evaluation of other exports of the
    same members on the same seeded episodes, its own members' rows are left out (other
    env steps); one of other episodes, or of rows that do not share one push cap, is
    refused by name."""
    specs = ["c0@1", "c1@1"]
    dirs = [tmp_path / "run" / "policies" / m for m in ("single", "multi")]
    monkeypatch.setattr(G.checkpoint, "read_meta", lambda d: _META)
    every = G.ALL_CONDITIONS
    _evaluation(tmp_path / "filters", specs, steps=500, alone=False, conditions=every)
    earlier = _evaluation(tmp_path / "ev", specs, steps=400, conditions=every)
    for r in earlier:
        r.update(dynamics="trained", push_vmax=0.0, push_cap=0.5)
    kind = tmp_path / "old" / "residual"
    results.write(kind / "results.json", earlier, config={"eval_episodes": 1000})
    rows = G.rows_of_evaluation([tmp_path / "filters", kind], dirs, specs, 1000, every)
    assert len(rows) == 6 and sum(r["kind"] == "g1-reference" for r in rows) == 2
    assert {r["policy"] for r in rows if r["kind"] != "g1-reference"} == set(map(str, dirs))
    results.write(tmp_path / "short" / "results.json", earlier, config={"eval_episodes": 50})
    with pytest.raises(ConfigError, match="short was evaluated on 50 episodes .* expected 1000"):
        G.rows_of_evaluation([tmp_path / "filters", tmp_path / "short"], dirs, specs, 1000,
                             every)
    earlier[0]["push_cap"] = 1.0
    results.write(tmp_path / "mixed" / "results.json", earlier, config={"eval_episodes": 1000})
    with pytest.raises(ConfigError, match="mixed: its rows do not share one push_cap"):
        G.rows_of_evaluation([tmp_path / "filters", tmp_path / "mixed"], dirs, specs, 1000,
                             every)


def test_motion_splits_and_the_held_out_targets():
    """Rows of a run with held-out motions: per filter, checkpoint group and split the
    mean fall rate; the general filter's held-out targets over all checkpoints."""
    def row(member, index, train_falls, held_falls):
        split = lambda f: {"payload": {"fall_rate_pct": f}, "no_payload": {"fall_rate_pct": 0.0}}
        return {"member": member, "reference_index": index, "trained_on": [0],
                "payload": {"fall_rate_pct": 0.0}, "no_payload": {"fall_rate_pct": 0.0},
                "splits": {"train_motions": split(train_falls),
                           "held_out_motions": split(held_falls)}}
    rows = [row(None, 0, 90, 100), row(None, 1, 90, 80),
            row("multi", 0, 20, 30), row("multi", 1, 40, 60)]
    splits = G.motion_splits({"residual": rows}, {"train_checkpoints": [0],
                                                  "all_checkpoints": [0, 1]})
    assert splits["residual-multi"]["all_checkpoints"]["held_out_motions"]["payload"] == 45
    assert splits["reference"]["train_checkpoints"]["train_motions"]["payload"] == 90
    targets = G.summarize({"residual": rows}, ["a@1", "b@1"], [0], [1])["targets"]
    assert targets["held_out_within_1.5x_train_motions_payload"]  # 45 <= 1.5 * 30
    assert targets["held_out_half_of_references_payload"]  # 45 <= 0.5 * 90
    rows[3] = row("multi", 1, 40, 90)  # held out 60 > 1.5 x 30, > 0.5 x 90
    targets = G.summarize({"residual": rows}, ["a@1", "b@1"], [0], [1])["targets"]
    assert not targets["held_out_within_1.5x_train_motions_payload"]
    assert not targets["held_out_half_of_references_payload"]
    assert G.motion_splits({"residual": _rows(FALLS, TRAINED_ON)}, {"all": [0]}) == {}
    unloaded = [{**r, "splits": {k: {"no_payload": v["no_payload"]}
                                 for k, v in r["splits"].items()}} for r in rows]
    unloaded = [{k: v for k, v in r.items() if k != "payload"} for r in unloaded]
    summary = G.summarize({"residual": unloaded}, ["a@1", "b@1"], [0], [1])
    assert not any("held_out" in t for t in summary["targets"])  # no payload: none stated
    assert "no_new_falls_no_payload" in summary["targets"]


_FALL_COLUMNS = {"falls w. payload (%)": "payload", "falls w/o payload (%)": "no_payload",
                 "falls pushed, w. payload (%)": "push_payload",
                 "falls pushed, w/o payload (%)": "push_no_payload"}


def _printed_falls(table: Path) -> dict:
    """The fall rates an `evaluate --out folder` printed (its results.md, or a copy of
    it): keyed by (member or None for a checkpoint alone, the checkpoint's name,
    condition)."""
    lines = [line.strip("|").split("|") for line in
             table.read_text().splitlines() if line.startswith("| ")]
    header = [cell.strip() for cell in lines[0]]
    falls = {}
    for cells in lines[2:]:
        policy = cells[0].strip()
        if policy.endswith(" alone"):
            member, ref = None, policy.removesuffix(" alone")
        else:
            member, ref = policy.split(" (")[0].split(" + ")
        for column, cell in zip(header, cells):
            if column in _FALL_COLUMNS:
                falls[member, ref, _FALL_COLUMNS[column]] = float(cell)
    return falls


def _assert_rows_printed(rows: list[dict], printed: dict) -> None:
    """Every row's fall rate in every condition is the one the evaluation printed."""
    for r in rows:
        for c in G.ALL_CONDITIONS:
            key = (r["member"], Path(r["reference"]).name, c)
            assert round(r[c]["fall_rate_pct"], 2) == pytest.approx(printed[key]), key


def _committed_summary(run: Path) -> tuple[dict, dict]:
    """A committed Fig. 4 run folder's two kinds' results files, and `summarize` of their
    rows (what its fig4.json must be)."""
    results = {k: json.loads((run / k / "results.json").read_text()) for k in ("residual", "dh")}
    specs, train, test = G.references()
    return results, G.summarize({k: r["rows"] for k, r in results.items()}, specs, train, test)


def test_committed_fig4_at_budget_is_the_summary_of_its_gpu_evaluations():
    """fig4-gpu-51M: each kind's rows are what the GPU evaluations printed (1000 episodes
    per checkpoint and condition, all four conditions): the residual's evaluation with the
    checkpoints alone (`evaluation/results.md`), the DH's (`evaluation-dh/results.md`),
    whose checkpoints alone are the residual evaluation's rows of the same seeded episodes.
    The rows were joined by `--reevaluate ... --rows-from` (the config names the sources),
    every row's index is its checkpoint's place in the split, and fig4.json is `summarize`
    of both kinds' rows, every member of both kinds one export of 50.9 M env steps."""
    run = Path("experiments/generalisation/fig4-gpu-51M")
    tables = {"residual": [run / "evaluation" / "results.md"],
              "dh": [run / "evaluation-dh" / "results.md", run / "evaluation" / "results.md"]}
    sources = {"residual": [run / "evaluation"], "dh": [run / "evaluation-dh", run / "residual"]}
    specs = G.references()[0]
    saved, summary = _committed_summary(run)
    steps = set()
    for kind, folders in tables.items():
        config = saved[kind]["config"]
        assert config["eval_episodes"] == 1000
        assert config["rows_from"] == [str(f) for f in sources[kind]]
        printed = {}
        for table in folders:
            for key, value in _printed_falls(table).items():
                printed.setdefault(key, value)
        rows = saved[kind]["rows"]
        assert len(rows) == 3 * 16
        assert {r["kind"] for r in rows} == {f"g1-{kind}", "g1-reference"}
        assert all(specs[r["reference_index"]] == r["reference"] for r in rows)
        _assert_rows_printed(rows, printed)
        dirs = [Path(config["reevaluated_from"]) / "policies" / m for m in ("single", "multi")]
        steps |= {G.checkpoint.read_meta(d)["total_env_steps"] for d in dirs}
    committed = json.loads((run / "fig4.json").read_text())
    assert committed["targets"] == summary["targets"]
    assert committed["motion_splits"] == json.loads(json.dumps(summary["motion_splits"]))
    assert steps == {50872320.0}


def test_committed_pulled_fig4_is_the_summary_of_its_rows():
    """fig4-pull-gpu-51M (issue 50's calm pull on the general family): the residual's
    training config carries the pull and the 75 % payload share, each residual row is what
    the GPU evaluation printed (all four conditions, 1000 episodes, both members at 50.9 M
    env steps), and fig4.json is `summarize` of these rows beside fig4-gpu-51M's DH rows;
    the targets it meets and misses are the README's."""
    root = Path("experiments/generalisation")
    run = root / "fig4-pull-gpu-51M"
    residual = json.loads((run / "residual" / "results.json").read_text())
    dh = json.loads((root / "fig4-gpu-51M" / "dh" / "results.json").read_text())
    config = residual["config"]
    assert config["eval_episodes"] == 1000 and config["rows_from"] == [str(run / "evaluation")]
    training = json.loads((Path(config["reevaluated_from"]) / "config.json").read_text())
    assert training["hparams"]["filter"]["calm_pull_weight"] == 0.3
    assert training["hparams"]["env"]["payload_prob"] == 0.75
    printed = _printed_falls(run / "evaluation" / "results.md")
    assert len(residual["rows"]) == 3 * 16
    _assert_rows_printed(residual["rows"], printed)
    assert all(r["member"] is None or r["total_env_steps"] == 50872320 for r in residual["rows"])
    specs, train, test = G.references()
    # the checkpoints alone are the residual call's own (`one_reference`)
    summary = G.summarize({"residual": residual["rows"], "dh": dh["rows"]}, specs, train, test)
    committed = json.loads((run / "fig4.json").read_text())
    assert committed["targets"] == summary["targets"]
    assert committed["motion_splits"] == json.loads(json.dumps(summary["motion_splits"]))
    for name, table in summary["fall_rate_pct"].items():
        for c in table:
            np.testing.assert_allclose(committed["fall_rate_pct"][name][c], table[c])
    met = {k for k, v in committed["targets"].items() if v}
    assert {"below_dh_multi_payload", "below_dh_multi_no_payload", "no_new_falls_no_payload",
            "held_out_within_1.5x_train_motions_payload"} <= met
    assert "half_of_references_payload" not in met
    multi = committed["fall_rate_pct"]["residual-multi"]
    mean = lambda c, idx: f"{np.mean([multi[c][i] for i in idx]):.1f}"
    cells = " | ".join(f"{mean(c, train)} / **{mean(c, test)}**" for c in G.ALL_CONDITIONS)
    readme = " ".join((root / "README.md").read_text().split())
    assert f"| + pulled residual, 8 train checkpoints | {cells} |" in readme


_FULL_STATE_CONDITIONS = ("payload", "no_payload", "push_no_payload")


def test_committed_full_state_fig4_is_its_printed_evaluation():
    """fig4-full-state-gpu-51M (the calm pull with the full-state actor): its training
    config carries the formulation and both members' 50.9 M env steps; every fall rate of
    fig4.json (both residual members and each checkpoint alone, three conditions) is the
    one the GPU evaluation printed, the DH's are fig4-gpu-51M's, and the means, targets and
    the README's row are those of these rates (the rows' results.json is not kept)."""
    root = Path("experiments/generalisation")
    run, train_dir = root / "fig4-full-state-gpu-51M", root / "fig4-full-state-gpu-51M-train"
    training = json.loads((train_dir / "residual" / "config.json").read_text())
    assert training["task_meta"]["actor_obs"] == "critic"
    assert training["hparams"]["filter"]["calm_pull_weight"] == 0.3
    assert training["hparams"]["env"]["payload_prob"] == 0.75
    summary = json.loads((train_dir / "residual" / "results.json").read_text())["summary"]
    assert summary["env_steps"] == [50872320.0, 50872320.0]
    joined = json.loads((run / "residual" / "config.json").read_text())
    assert joined["rows_from"] == [str(run / "evaluation")]
    assert joined["reevaluated_from"] == str(train_dir / "residual")
    assert joined["eval_episodes"] == 1000
    committed = json.loads((run / "fig4.json").read_text())
    falls, names = committed["fall_rate_pct"], [Path(c).name for c in committed["checkpoints"]]
    printed = _printed_falls(run / "evaluation" / "results.md")
    for name, member in (("residual-single", "single"), ("residual-multi", "multi"),
                         ("reference", None)):
        for c in _FULL_STATE_CONDITIONS:
            got = [round(v, 2) for v in falls[name][c]]
            assert got == pytest.approx([printed[member, n, c] for n in names]), (name, c)
    dh = json.loads((root / "fig4-gpu-51M" / "fig4.json").read_text())["fall_rate_pct"]
    for name in ("dh-single", "dh-multi"):
        assert {c: falls[name][c] for c in _FULL_STATE_CONDITIONS} == \
            {c: dh[name][c] for c in _FULL_STATE_CONDITIONS}
    _, train, test = G.references()
    for name, table in falls.items():
        for c in _FULL_STATE_CONDITIONS:
            assert committed["mean_unseen_test_pct"][name][c] == pytest.approx(
                np.mean([table[c][i] for i in test]))
    met = {k for k, v in committed["targets"].items() if v}
    assert met == {"below_dh_multi_payload", "below_dh_multi_no_payload",
                   "no_new_falls_no_payload", "half_of_references_no_payload",
                   "held_out_within_1.5x_train_motions_payload"}
    multi = falls["residual-multi"]
    mean = lambda c, idx: f"{np.mean([multi[c][i] for i in idx]):.1f}"
    cells = " | ".join(f"{mean(c, train)} / **{mean(c, test)}**" for c in _FULL_STATE_CONDITIONS)
    readme = " ".join((root / "README.md").read_text().split())
    assert f"| + full-state pulled residual, 8 train checkpoints | {cells} |" in readme


def test_committed_full_state_cpu_recheck_is_its_readme_claim():
    """fig4-full-state-gpu-51M/evaluation-cpu-seed777 (its printed table only): the multi
    export around each of the 8 unseen checkpoints and each alone, 100 episodes of seed 777;
    the README's means are those of the printed fall rates."""
    root = Path("experiments/generalisation")
    printed = _printed_falls(root / "fig4-full-state-gpu-51M" / "evaluation-cpu-seed777"
                             / "results.md")
    specs, _, test = G.references()
    unseen = {Path(specs[i]).name for i in test}
    for member in ("multi", None):
        assert {ref for m, ref, _ in printed if m == member} == unseen
    mean = lambda member, c: f"{np.mean([printed[member, r, c] for r in unseen]):.1f}"
    claim = (f"falls in {mean('multi', 'payload')} / {mean('multi', 'no_payload')} % (w. / w/o "
             f"payload), the checkpoints alone in {mean(None, 'payload')} / "
             f"{mean(None, 'no_payload')} %")
    assert claim in " ".join((root / "README.md").read_text().split())


@pytest.mark.parametrize("folder, export", [
    ("fig4-gpu-51M", "fig4-gpu-51M-train/residual/policies/multi"),
    ("fig4-pull-gpu-51M", "fig4-pull-r1/residual/policies/multi")])
def test_committed_fig4_cpu_recheck_is_its_readme_claim(folder, export):
    """<folder>/evaluation-cpu-seed777: the multi export around the 8 unseen checkpoints
    on other episodes (seed 777, on the CPU), each alone beside it; the README's means are
    those of its rows."""
    run = Path("experiments/generalisation") / folder
    data = json.loads((run / "evaluation-cpu-seed777" / "results.json").read_text())
    specs, _, test = G.references()
    assert data["seed"] == 777 and data["episodes"] == 100 and data["device"] == "cpu:cpu"
    by_kind = {}
    for r in data["rows"]:
        by_kind.setdefault(r["kind"], []).append(r)
    assert {r["reference"] for r in by_kind["g1-residual"]} == {specs[i] for i in test}
    assert all(r["policy"].endswith(export) for r in by_kind["g1-residual"])
    mean = lambda kind, c: round(float(np.mean([r[c]["fall_rate_pct"] for r in by_kind[kind]])),
                                 1)
    claim = (f"falls in {mean('g1-residual', 'payload')} / {mean('g1-residual', 'no_payload')} "
             f"% (w. / w/o payload), the checkpoints alone in "
             f"{mean('g1-reference', 'payload')} / {mean('g1-reference', 'no_payload')} %")
    assert claim in " ".join((run.parent / "README.md").read_text().split())


def test_committed_fig4_is_the_summary_of_its_paired_equal_budget_rows():
    """experiments/generalisation/fig4.json (the issue's figure data) is what `summarize`
    makes of its run's rows: both kinds, 1000 episodes per checkpoint and condition, each
    kind's exports trained for the same env steps."""
    root = Path("experiments/generalisation")
    results, summary = _committed_summary((root / "fig4.json").resolve().parent)
    assert all(r["config"]["eval_episodes"] == 1000 for r in results.values())
    committed = json.loads((root / "fig4.json").read_text())
    assert committed["targets"] == summary["targets"]
    for name, table in summary["fall_rate_pct"].items():
        assert set(table) == set(committed["fall_rate_pct"][name]) >= set(G.CONDITIONS)
        for c in table:  # and pushed at the training cap where every row has it
            np.testing.assert_allclose(committed["fall_rate_pct"][name][c], table[c])
    # equal budgets: every filter row of both kinds was made by an export of one env-step
    # count (its warm starts' included), at least the issue's 50 M
    steps = {(k, r["member"]): r["total_env_steps"] for k, res in results.items()
             for r in res["rows"] if r["member"] is not None}
    assert len(steps) == 4 and len(set(steps.values())) == 1
    assert min(steps.values()) >= 50e6
