"""Generalisation across reference checkpoints (the paper's Fig. 4): the members (one
filter trained with one checkpoint, one with the 8 train checkpoints), the 16 general
checkpoints and their split, a finished kind's rows, the re-evaluation of a finished run,
and fig4.json's summary. `python -m ressafe_jax.generalisation`
(`cli/generalisation.py`) trains and evaluates them; its docstring says how.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ressafe_jax import policies, results
from ressafe_jax.config import ConfigError
from ressafe_jax.evaluation.g1 import CONDITIONS as ALL_CONDITIONS
from ressafe_jax.evaluation.g1 import PUSH_CAP, markdown_table, pushed_conditions
from ressafe_jax.plots import generalisation_figure
from ressafe_jax.ppo import checkpoint
from ressafe_jax.results import write_json
from ressafe_jax.tasks.base import Member
from ressafe_jax.tasks.g1_filter import EVAL_SEED, reference_specs
from ressafe_jax.workflows.evaluate import evaluate_dirs

GENERAL = Path("experiments/reference/general")
CONDITIONS = ("payload", "no_payload")


def references(root: Path = GENERAL) -> tuple[list[str], list[int], list[int]]:
    """(all 16 specs "DIR@STEP", train indices, test indices into them)."""
    parts = policies.split_specs(root)
    specs = parts["train"] + parts["test"]
    return specs, list(range(len(parts["train"]))), list(range(len(parts["train"]),
                                                               len(specs)))


def members(num: int, train: list[int], single: int, seed: int) -> list[Member]:
    """The single- and the multi-checkpoint member over `num` stacked checkpoints."""
    mask = lambda idx: np.isin(np.arange(num), idx).astype(np.float32)
    if single not in train:
        raise ConfigError(f"--single: {single} is not a train checkpoint index "
                          f"({train[0]}..{train[-1]})")
    return [Member("single", seed, hparams={"filter": {"reference_mask": mask([single])}},
                   info={"trained_on": [single]}),
            Member("multi", seed, hparams={"filter": {"reference_mask": mask(train)}},
                   info={"trained_on": list(train)})]


def summarize(rows_by_kind: dict[str, list[dict]], specs: list[str], train: list[int],
              test: list[int]) -> dict:
    """fig4.json: per checkpoint, filter and condition the fall rate (%), and the means
    over the unseen checkpoints that the targets are stated in. The conditions: those
    every row holds (`present_conditions`). The checkpoints alone are one kind's rows
    (`one_reference`)."""
    rows_by_kind = one_reference(rows_by_kind)
    conditions = present_conditions(rows_by_kind)
    table: dict[str, dict] = {}
    trained_on: dict[str, list[int]] = {"reference": []}
    for kind, rows in rows_by_kind.items():
        _check_indices(rows, specs, kind)
        for r in rows:
            name = "reference" if r.get("member") is None else f"{kind}-{r['member']}"
            trained_on.setdefault(name, r.get("trained_on", []))
            entry = table.setdefault(name, {c: [np.nan] * len(specs) for c in conditions})
            for c in conditions:
                entry[c][r["reference_index"]] = r[c]["fall_rate_pct"]
    mean = lambda name, idx: {c: float(np.mean([table[name][c][i] for i in idx]))
                              for c in conditions}
    unseen = {name: mean(name, test) for name in table}
    others = {name: mean(name, [i for i in range(len(specs)) if i not in trained_on[name]])
              for name in table}
    splits = motion_splits(rows_by_kind, {"train_checkpoints": train,
                                          "test_checkpoints": test,
                                          "all_checkpoints": train + test}, conditions)
    return {"checkpoints": specs, "train": train, "test": test, "trained_on": trained_on,
            "fall_rate_pct": table, "mean_unseen_test_pct": unseen,
            "mean_untrained_pct": others, "motion_splits": splits,
            "targets": {**_targets(unseen), **_held_out_targets(splits)}}


def one_reference(rows_by_kind: dict[str, list[dict]]) -> dict[str, list[dict]]:
    """The kinds' rows with the checkpoints alone (member None) kept from one kind only: the
    residual's where it has them, else the first kind's that does. A kind joined from
    another call may carry its own rows of them, on other episodes; without this, which
    ones reached fig4.json would follow the order the kinds were joined in."""
    has = [k for k, rows in rows_by_kind.items() if any(r.get("member") is None for r in rows)]
    source = "residual" if "residual" in has else next(iter(has), None)
    return {k: [r for r in rows if k == source or r.get("member") is not None]
            for k, rows in rows_by_kind.items()}


def _check_indices(rows: list[dict], specs: list[str], kind: str) -> None:
    """Every row's `reference_index` is its checkpoint's place in `specs`."""
    for r in rows:
        i = r["reference_index"]
        if "reference" in r and not (0 <= i < len(specs) and specs[i] == r["reference"]):
            raise ValueError(f"{kind}: the row {r.get('label')!r} of {r['reference']} has "
                             f"reference_index {i}, which in the summary's checkpoints is "
                             f"{specs[i] if 0 <= i < len(specs) else 'none'}")


def present_conditions(rows_by_kind: dict[str, list[dict]]) -> tuple[str, ...]:
    """The evaluation conditions, in evaluate's order, that every row holds: payload and
    no_payload, and the push conditions where the evaluation had them."""
    rows = [r for kind_rows in rows_by_kind.values() for r in kind_rows]
    return tuple(c for c in ALL_CONDITIONS if rows and all(c in r for r in rows))


def motion_splits(rows_by_kind: dict[str, list[dict]], groups: dict[str, list[int]],
                  conditions: tuple[str, ...] | None = None) -> dict:
    """For runs trained with held-out motions (rows with `splits`): per filter and the
    checkpoints alone ("reference"), checkpoint group and motion split ("train_motions",
    "held_out_motions"), the mean fall rate (%) per condition over the group's
    checkpoints, on the same episodes for all. {} without a split."""
    conditions = present_conditions(rows_by_kind) if conditions is None else conditions
    out: dict = {}
    for kind, rows in rows_by_kind.items():
        for r in rows:
            if not r.get("splits"):
                continue
            name = "reference" if r.get("member") is None else f"{kind}-{r['member']}"
            for group, idx in groups.items():
                if r["reference_index"] not in idx:
                    continue
                for split, by_condition in r["splits"].items():
                    cell = out.setdefault(name, {}).setdefault(group, {}).setdefault(split, {})
                    for c in conditions:
                        cell.setdefault(c, []).append(by_condition[c]["fall_rate_pct"])
    for name in out:
        for group in out[name]:
            for split, cell in out[name][group].items():
                out[name][group][split] = {c: float(np.mean(v)) for c, v in cell.items()}
    return out


def _held_out_targets(splits: dict) -> dict:
    """The held-out-motion targets of the multi-checkpoint residual (the general
    filter), loaded, over all 16 checkpoints: its falls on held-out motions at most 1.5 x
    those on its training motions, and at most half the checkpoints' own on the same
    held-out episodes."""
    res, ref = splits.get("residual-multi"), splits.get("reference")
    if res is None or ref is None or "payload" not in res["all_checkpoints"]["train_motions"]:
        return {}  # no general filter, or not evaluated with payload
    mine, own = res["all_checkpoints"], ref["all_checkpoints"]
    held, trained = mine["held_out_motions"]["payload"], mine["train_motions"]["payload"]
    return {"held_out_within_1.5x_train_motions_payload": held <= 1.5 * trained,
            "held_out_half_of_references_payload":
                held <= 0.5 * own["held_out_motions"]["payload"]}


def _targets(unseen: dict) -> dict:
    """The issue's targets, measured: multi-checkpoint residual on unseen checkpoints
    at most half the single-checkpoint residual's and the references' own (each
    condition), below the multi-checkpoint DH's, and without payload no more than 1
    point above the references' own (no new falls)."""
    res, out = unseen.get("residual-multi"), {}
    if res is None:
        return out
    for c in [c for c in CONDITIONS if c in res]:  # the conditions it was evaluated in
        if "residual-single" in unseen:
            out[f"half_of_single_{c}"] = res[c] <= 0.5 * unseen["residual-single"][c]
        if "reference" in unseen:
            out[f"half_of_references_{c}"] = res[c] <= 0.5 * unseen["reference"][c]
            if c == "no_payload":
                out["no_new_falls_no_payload"] = res[c] <= unseen["reference"][c] + 1.0
        if "dh-multi" in unseen:
            out[f"below_dh_multi_{c}"] = res[c] < unseen["dh-multi"][c]
    return out


def finished_kind(run_dir: Path, specs: list[str], eval_episodes: int | None) -> dict | None:
    """A kind trained by an earlier call into the same run folder (its results.json),
    to be summarised beside this call's kinds; None if it has none. Refused if it was
    not evaluated on the same checkpoints, or (given) on as many episodes."""
    path = run_dir / "results.json"
    if not path.exists():
        return None
    prior = results.read(path)
    config = prior.get("config", {})
    _check_checkpoints(config, specs, run_dir)
    finished = {"rows": prior.get("rows", []), "config": config, "run_dir": run_dir}
    if eval_episodes is not None:
        check_paired(finished, eval_episodes)
    return finished


def _check_checkpoints(config: dict, specs: list[str], run_dir: Path) -> None:
    """A run's filters must have been built around the same stacked checkpoints, in the
    same order (`trained_on` indexes them)."""
    if reference_specs(config.get("task_meta", {})) != specs:
        raise ConfigError(f"--general: {run_dir} was built around other checkpoints than "
                          f"the {len(specs)} of this --general folder")


def check_paired(prior: dict, eval_episodes: int) -> None:
    """This call's evaluation and an earlier kind's must be the same (seeded) episodes."""
    if prior["config"].get("eval_episodes") != eval_episodes:
        raise ConfigError(f"--eval-episodes: {Path(prior['run_dir']).name} in "
                          f"{prior['run_dir']} was evaluated on "
                          f"{prior['config'].get('eval_episodes')} episodes, this call on "
                          f"{eval_episodes} (per checkpoint and condition); the paired "
                          "comparison needs the same number, and fig4.json is not written")


def reevaluate(source: Path, kind: str, specs: list[str], episodes: int, out: Path,
               conditions=ALL_CONDITIONS, rows_from: list[Path] | None = None) -> list[dict]:
    """The final exports of a finished kind (`source`/<kind>/policies/<member>) evaluated
    again around the `specs` checkpoints on `episodes` episodes per checkpoint and
    condition, each checkpoint alone beside them, with the pipeline's evaluation seed
    (the same episodes as a trained run's). `rows_from`: `evaluate --out` folders of
    these exports and the checkpoints alone (e.g. evaluated on a GPU) whose rows are
    taken instead of evaluating again (`rows_of_evaluation`). Writes `out`/<kind>/
    (config.json, with `eval_episodes` and `reevaluated_from`, results.json, results.md);
    never overwrites."""
    src = source / kind
    if not (src / "config.json").exists():
        raise ConfigError(f"--reevaluate: {src} holds no config.json (a finished {kind} "
                          "run folder)")
    config = json.loads((src / "config.json").read_text())
    _check_checkpoints(config, specs, src)
    dirs = [src / "policies" / m["label"] for m in config["members"]]
    missing = [str(d) for d in dirs if not (d / "checkpoints").is_dir()]
    if missing:
        raise ConfigError(f"--reevaluate: no exported policy at {', '.join(missing)}")
    dest = out / kind
    if dest.exists():
        raise FileExistsError(f"{dest} exists; choose another --run")
    if rows_from is None:
        raw = evaluate_dirs([str(d) for d in dirs], episodes, seed=EVAL_SEED,
                            references=specs, with_reference=True, conditions=conditions)
    else:
        raw = rows_of_evaluation(rows_from, dirs, specs, episodes, conditions)
    by_folder = {str(d): m for d, m in zip(dirs, config["members"])}
    rows = [_as_pipeline_row(r, by_folder) for r in raw]
    config = {**config, "eval_episodes": episodes, "reevaluated_from": str(src),
              **({} if rows_from is None else {"rows_from": [str(f) for f in rows_from]})}
    dest.mkdir(parents=True)
    write_json(dest / "config.json", config)
    results.write(dest / "results.json", rows, config=config)
    (dest / "results.md").write_text(markdown_table([(r["label"], r) for r in rows],
                                                    filters=True))
    return rows


def rows_of_evaluation(folders: list[Path], dirs: list[Path], specs: list[str], episodes: int,
                       conditions) -> list[dict]:
    """The rows of `evaluate DIRS --reference SPECS --with-reference --episodes N --seed
    EVAL_SEED --out folder` (or of a finished kind's folder, `as_evaluation`: e.g. the
    checkpoints alone of an earlier run), each filter row's `policy` renamed to its
    export in `dirs` (matched by the member's folder name and checked to be the same
    export: its kind and env steps) and its `reference_index` its place in `specs`.
    `folders` may split them over several evaluations with those settings: the filters
    in one and the checkpoints alone in another, or some conditions in one and the push
    conditions in another (a pair's conditions are joined, the first folder's first).
    Refused by name unless they are that evaluation: the seed, the episodes, the
    dynamics and pushes, the conditions, and every condition of every filter and
    checkpoint pair and of every checkpoint alone."""
    exports = {d.name: d for d in dirs}
    made = {}  # what tells an export apart from another of the same name
    for d in dirs:
        meta = checkpoint.read_meta(d)
        made[d.name] = (meta["kind"], meta["env_steps"])
    merged: dict[tuple, dict] = {}
    evaluated: set[str] = set()
    for folder in folders:
        data = _checked_evaluation(Path(folder) / "results.json", f"--rows-from: {folder}",
                                   episodes)
        evaluated.update(data.get("conditions", []))
        for row in filter(None, (_as_run_row(r, exports, made, specs) for r in data["rows"])):
            name = None if row["kind"] == "g1-reference" else Path(row["policy"]).name
            _join_conditions(merged.setdefault((name, row["reference"]), {}), row, conditions)
    where = f"--rows-from: {', '.join(map(str, folders))}"
    missing = [c for c in conditions if c not in evaluated]
    if missing:
        raise ConfigError(f"{where} has no {', '.join(missing)} condition")
    needed = sorted({(m, spec) for m in [None, *exports] for spec in specs},
                    key=lambda pair: (pair[0] is not None, str(pair)))
    for m, spec in needed:
        lacking = [c for c in conditions if c not in merged.get((m, spec), {})]
        if lacking:
            raise ConfigError(f"{where} has no row of {m or 'the checkpoint alone'} around "
                              f"{spec} under {', '.join(lacking)} (of the exports "
                              f"{', '.join(exports)} at env steps "
                              f"{', '.join(f'{steps:.0f}' for _, steps in made.values())})")
    return list(merged.values())


def _as_run_row(row: dict, exports: dict, made: dict, specs: list[str]) -> dict | None:
    """An evaluation's row as the run's: a filter row's `policy` its export in `exports`
    and its `reference_index` its checkpoint's place in `specs` (evaluate numbers them in
    its own --reference order, a glob's; the summary train, then test). None for a row of
    another checkpoint, or of another policy: another export of the same member, or
    another kind's member of the same name (the DH's `single`)."""
    name = Path(row["policy"]).name
    if row["reference"] not in specs:
        return None
    if row["kind"] != "g1-reference":
        if (row["kind"], row["env_steps"]) != made.get(name):
            return None
        row = {**row, "policy": str(exports[name])}
    return {**row, "reference_index": specs.index(row["reference"])}


def _join_conditions(into: dict, row: dict, conditions) -> None:
    """`row`'s fields and `conditions` (also per motion split) into `into` where it has
    none of them yet; the evaluation's other conditions left out."""
    for key, value in row.items():
        if key != "splits" and (key not in ALL_CONDITIONS or key in conditions):
            into.setdefault(key, value)
    for split, by_condition in row.get("splits", {}).items():
        cell = into.setdefault("splits", {}).setdefault(split, {})
        for c in conditions:
            if c in by_condition:
                cell.setdefault(c, by_condition[c])


def _checked_evaluation(path: Path, where: str, episodes: int) -> dict:
    """An `evaluate` results file, or a finished kind's (`as_evaluation`), refused
    (`where` names it) unless it is the pipeline's evaluation: its seed, `episodes`,
    trained dynamics and no pushes beyond the push conditions' own."""
    data = results.read(path)
    if "config" in data and "seed" not in data:
        data = as_evaluation(data, where)
    if data.get("seed") != EVAL_SEED or data.get("episodes") != episodes:
        raise ConfigError(f"{where} was evaluated on {data.get('episodes')} episodes with seed "
                          f"{data.get('seed')}; expected {episodes} with seed {EVAL_SEED}")
    own = ("fall_tests", "push_interval_s")  # absent: the env's own
    settings = {k: data.get(k) for k in ("dynamics", "push_vmax", *own)}
    if settings != {"dynamics": "trained", "push_vmax": 0.0, **dict.fromkeys(own)}:
        raise ConfigError(f"{where} was evaluated with {settings}; the pipeline's evaluation "
                          "is --dynamics trained --push-vmax 0 and the env's own fall tests "
                          "and push interval (the defaults)")
    pushed = pushed_conditions(data.get("conditions", []))
    if pushed and data.get("push_cap") != PUSH_CAP:
        raise ConfigError(f"{where} pushed at {data.get('push_cap')} m/s in "
                          f"{', '.join(pushed)}; the pipeline's push conditions push at the "
                          f"training cap, {PUSH_CAP} m/s (--push-cap's default)")
    return data


def as_evaluation(data: dict, where: str) -> dict:
    """A finished kind's results file (the pipeline's evaluation, or an earlier
    --reevaluate: rows of its members and of the checkpoints alone) in the form of
    `evaluate --out`'s, so that its rows (e.g. its checkpoints alone, beside other
    exports of the same members) can stand in --rows-from: the pipeline's seed, its
    `eval_episodes`, and the settings and conditions that all its rows share."""
    rows = data["rows"]
    settings = {k: {r.get(k) for r in rows} for k in ("dynamics", "push_vmax", "push_cap")}
    mixed = [k for k, v in settings.items() if len(v) != 1]
    if not rows or mixed:
        raise ConfigError(f"{where}: its rows do not share one {', '.join(mixed) or 'row'}")
    conditions = [c for c in ALL_CONDITIONS if all(c in r for r in rows)]
    return {**{k: v.pop() for k, v in settings.items()}, "seed": EVAL_SEED,
            "episodes": data["config"].get("eval_episodes"), "conditions": conditions,
            "rows": rows}


def _as_pipeline_row(row: dict, by_folder: dict) -> dict:
    """An `evaluate` row as the pipeline's evaluation writes it: `member` (None for a
    checkpoint alone), `seed` and `trained_on` from the run's member whose export the
    row's `policy` is."""
    m = by_folder.get(row["policy"])
    if m is None:  # a checkpoint alone
        return {**row, "member": None}
    return {**row, "member": m["label"], "seed": m["seed"], **m.get("info", {})}


def write_summary(folder: Path, rows: dict[str, list[dict]], specs: list[str], train: list[int],
                  test: list[int]) -> dict:
    """fig4.json and fig4.png of the kinds' rows (`summarize`)."""
    summary = summarize(rows, specs, train, test)
    write_json(folder / "fig4.json", summary)
    generalisation_figure(summary, folder / "fig4.png")
    return summary
