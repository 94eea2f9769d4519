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
from ressafe_jax.evaluation.g1 import markdown_table
from ressafe_jax.plots import generalisation_figure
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
    over the unseen checkpoints that the targets are stated in."""
    table: dict[str, dict] = {}
    trained_on: dict[str, list[int]] = {"reference": []}
    for kind, rows in rows_by_kind.items():
        for r in rows:
            name = "reference" if r.get("member") is None else f"{kind}-{r['member']}"
            trained_on.setdefault(name, r.get("trained_on", []))
            entry = table.setdefault(name, {c: [np.nan] * len(specs) for c in CONDITIONS})
            for c in CONDITIONS:
                entry[c][r["reference_index"]] = r[c]["fall_rate_pct"]
    mean = lambda name, idx: {c: float(np.mean([table[name][c][i] for i in idx]))
                              for c in CONDITIONS}
    unseen = {name: mean(name, test) for name in table}
    others = {name: mean(name, [i for i in range(len(specs)) if i not in trained_on[name]])
              for name in table}
    return {"checkpoints": specs, "train": train, "test": test, "trained_on": trained_on,
            "fall_rate_pct": table, "mean_unseen_test_pct": unseen,
            "mean_untrained_pct": others, "targets": _targets(unseen)}


def _targets(unseen: dict) -> dict:
    """The issue's targets, measured: multi-checkpoint residual on unseen checkpoints
    at most half the single-checkpoint residual's and the references' own (each
    condition), and below the multi-checkpoint DH's."""
    res, out = unseen.get("residual-multi"), {}
    if res is None:
        return out
    for c in CONDITIONS:
        if "residual-single" in unseen:
            out[f"half_of_single_{c}"] = res[c] <= 0.5 * unseen["residual-single"][c]
        if "reference" in unseen:
            out[f"half_of_references_{c}"] = res[c] <= 0.5 * unseen["reference"][c]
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


def reevaluate(source: Path, kind: str, specs: list[str], episodes: int,
               out: Path) -> list[dict]:
    """The final exports of a finished kind (`source`/<kind>/policies/<member>) evaluated
    again around the `specs` checkpoints on `episodes` episodes per checkpoint and
    condition, each checkpoint alone beside them, with the pipeline's evaluation seed
    (the same episodes as a trained run's). Writes `out`/<kind>/ (config.json, with
    `eval_episodes` and `reevaluated_from`, results.json, results.md); never overwrites."""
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
    raw = evaluate_dirs([str(d) for d in dirs], episodes, seed=EVAL_SEED, references=specs,
                        with_reference=True)
    by_folder = {str(d): m for d, m in zip(dirs, config["members"])}
    rows = [_as_pipeline_row(r, by_folder) for r in raw]
    config = {**config, "eval_episodes": episodes, "reevaluated_from": str(src)}
    dest.mkdir(parents=True)
    write_json(dest / "config.json", config)
    results.write(dest / "results.json", rows, config=config)
    (dest / "results.md").write_text(markdown_table([(r["label"], r) for r in rows],
                                                    filters=True))
    return rows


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
