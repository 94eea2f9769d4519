"""`python -m ressafe_jax.generalisation`: generalisation across reference checkpoints
(the paper's Fig. 4), on the 16 general tracking checkpoints of experiments/reference/
general (split 8 train / 8 test by `ressafe_jax.catalogue.split`).

    python -m ressafe_jax.generalisation --preset gpu --time-limit 420 --run fig4
    python -m ressafe_jax.generalisation --kinds residual --run fig4 --resume ...
    python -m ressafe_jax.generalisation --kinds dh --run fig4 ...   # beside a finished residual
    python -m ressafe_jax.generalisation --reevaluate experiments/generalisation/fig4-gpu-11M \
        --kinds residual --eval-episodes 1000 --run fig4-e1000       # no training

Per filter kind (the residual, `g1-residual`, and DH, `g1-dh`), one pipeline run
of two members around all 16 checkpoints stacked in one `ReferencePolicy`:

  single   trained with one checkpoint (--single: a train checkpoint's index)
  multi    trained with the 8 train checkpoints, one drawn per episode

(`filter.reference_mask`: which checkpoints a member's episodes draw). Both are
then evaluated around every one of the 16 checkpoints, with and without payload
(the pipeline's evaluation: full clips from frame 0, pushes off, --eval-episodes
per checkpoint and condition), beside each checkpoint alone on the same
episodes (same keys for every filter and checkpoint: the comparison is paired).
A kind not in --kinds whose run folder is already finished (its results.json, the
same checkpoints and evaluation episodes) joins fig4.json: the kinds can be trained in
separate calls. Writes <root>/<run>/{residual,dh}/ (the pipeline's run folders), fig4.json
(fall rate per checkpoint, filter and condition; the means the targets are
stated in) and fig4.png: (a) the single-checkpoint filters on all checkpoints,
the one they trained with marked; (b) the multi-checkpoint filters on the
train and the unseen test checkpoints.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from ressafe_jax import catalogue, cli, pipeline
from ressafe_jax.config import ConfigError
from ressafe_jax.ppo import checkpoint
from ressafe_jax.tasks import get_task
from ressafe_jax.tasks.base import Member
from ressafe_jax.tasks.g1_filter import EVAL_SEED, reference_specs

GENERAL = Path("experiments/reference/general")
CONDITIONS = ("payload", "no_payload")


def references(root: Path = GENERAL) -> tuple[list[str], list[int], list[int]]:
    """(all 16 specs "DIR@STEP", train indices, test indices into them)."""
    parts = catalogue.split_specs(root)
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
    prior = json.loads(path.read_text())
    config = prior.get("config", {})
    _check_checkpoints(config, specs, run_dir)
    finished = {"rows": prior.get("rows", []), "config": config, "run_dir": run_dir}
    if eval_episodes is not None:
        _check_paired(finished, eval_episodes)
    return finished


def _check_checkpoints(config: dict, specs: list[str], run_dir: Path) -> None:
    """A run's filters must have been built around the same stacked checkpoints, in the
    same order (`trained_on` indexes them)."""
    if reference_specs(config.get("task_meta", {})) != specs:
        raise ConfigError(f"--general: {run_dir} was built around other checkpoints than "
                          f"the {len(specs)} of this --general folder")


def _check_paired(prior: dict, eval_episodes: int) -> None:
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
    from ressafe_jax.evaluate import evaluate_dirs, markdown_table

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
    pipeline.write_json(dest / "config.json", config)
    pipeline.write_json(dest / "results.json", {"config": config, "rows": rows})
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


def build_parser() -> argparse.ArgumentParser:
    parser = cli.build_parser(get_task("g1-residual"), "python -m ressafe_jax.generalisation")
    parser.description = __doc__
    from ressafe_jax.tasks.g1_filter import add_dh_arguments
    add_dh_arguments(parser)  # the DH kind's plane
    parser.add_argument("--kinds", default="residual,dh", help="filters to train: residual,dh")
    parser.add_argument("--single", type=int, default=0,
                        help="the train checkpoint (index) the single-checkpoint filters use")
    parser.add_argument("--reevaluate", type=Path, default=None, metavar="RUN_DIR",
                        help="train nothing: evaluate the --kinds of a finished run folder "
                             "again (e.g. with more --eval-episodes) into --root/--run")
    parser.add_argument("--general", type=Path, default=GENERAL,
                        help="the folder of general tracking checkpoints")
    parser.set_defaults(root=Path("experiments/generalisation"), run="fig4")
    return parser


def main(argv: list[str] | None = None) -> dict:
    args = build_parser().parse_args(argv)
    if args.reference:
        raise ConfigError("--reference: the experiment uses the --general checkpoints")
    kinds = [k.strip() for k in args.kinds.split(",") if k.strip()]
    bad = [k for k in kinds if k not in ("residual", "dh")]
    if bad or not kinds:
        raise ConfigError(f"--kinds: residual and/or dh, got {args.kinds!r}")
    specs, train, test = references(args.general)
    seed = cli.parse_seeds(args.seeds)[0]
    pair = members(len(specs), train, args.single, seed)  # checks --single up front
    folder = Path(args.root) / args.run
    finished = {k: finished_kind(folder / k, specs, args.eval_episodes)
                for k in ("residual", "dh") if k not in kinds}
    if args.reevaluate is not None:
        if not args.eval_episodes:
            raise ConfigError("--eval-episodes: --reevaluate needs a number of episodes")
        rows = {kind: reevaluate(args.reevaluate, kind, specs, args.eval_episodes, folder)
                for kind in kinds}
    else:
        rows = {kind: _train_kind(kind, args, specs, folder, pair, finished) for kind in kinds}
    rows.update({k: v["rows"] for k, v in finished.items() if v is not None})
    if all(rows.values()):
        summary = summarize(rows, specs, train, test)
        pipeline.write_json(folder / "fig4.json", summary)
        from ressafe_jax.plots import generalisation_figure
        generalisation_figure(summary, folder / "fig4.png")
        print(json.dumps(summary["mean_unseen_test_pct"], indent=1))
    return rows


def _train_kind(kind: str, args, specs: list[str], folder: Path, pair: list[Member],
                finished: dict) -> list[dict]:
    """One kind's pipeline run (folder/kind) around all `specs`; its evaluation rows."""
    sub = argparse.Namespace(**vars(args))
    sub.reference, sub.root, sub.run, sub.task = specs, folder, kind, f"g1-{kind}"
    out = cli.run(get_task(f"g1-{kind}"), sub, members_fn=lambda a, t: pair)
    if out["rows"]:
        episodes = json.loads((Path(out["run_dir"]) / "config.json").read_text())["eval_episodes"]
        for prior in filter(None, finished.values()):
            _check_paired(prior, episodes)
    return out["rows"]


if __name__ == "__main__":
    try:
        main()
    except (ConfigError, FileNotFoundError, FileExistsError, checkpoint.CheckpointError) as err:
        sys.exit(f"error: {err}")
