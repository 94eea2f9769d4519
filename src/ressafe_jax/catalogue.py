"""An index of exported tracking policies, with their evaluations and the general
family's train/test split:

    python -m ressafe_jax.catalogue experiments/reference               # print the table
    python -m ressafe_jax.catalogue experiments/reference --out DIR     # + checkpoints.json/.md

One row per checkpoint found as ROOT/<run>/policies/<label>/checkpoints/<step>: its
family, variant, seed, motion and total env steps (from the checkpoint's meta), and
its evaluation under the standard condition (full clips, pushes off, the policy's
own dynamics randomisation) where a results.json under ROOT holds one: a run's own
(train_reference evaluates each member's last stage) or an `evaluate --out` folder's.
Where several do, the one with the most episodes counts. An evaluate row that names a
policy folder outside ROOT (one evaluated on the device, as /tmp/ref/<run>/policies/
<label>) counts for ROOT/<run>/policies/<label> when its step and its env-step count
(from the checkpoint's meta) are the same.

The general checkpoints are split for the paper's generalisation experiment (Fig. 4:
the residual is trained with some reference checkpoints and tested on unseen ones):
per seed, the stages in order of env steps alternate train and test, even seeds
starting with train and odd seeds with test, so both halves span seeds and stages.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ressafe_jax.config import ConfigError

SPLITS = ("train", "test")


def _key(policy: str | Path, step: int | None) -> tuple[str, int | None]:
    """A checkpoint's identity however its folder was spelled (relative or absolute)."""
    return str(Path(policy).resolve()), step


def find_checkpoints(root: Path) -> list[dict]:
    """Every policy checkpoint under root/<run>/policies/<label>/checkpoints/, in path
    order; learner exports (policies/<label>/learner/) are not policies and are left out."""
    from ressafe_jax.ppo import checkpoint

    rows = []
    for policy_dir in sorted(p.parent for p in root.glob("*/policies/*/checkpoints")):
        for step in checkpoint.all_steps(policy_dir):
            meta = checkpoint.read_meta(policy_dir, step)
            rows.append({"policy": str(policy_dir), "run": policy_dir.parent.parent.name,
                         "label": meta["label"], "step": step, "family": meta["family"],
                         "variant": meta["variant"], "seed": meta["seed"],
                         "motion_id": meta["motion_id"], "env_steps": meta.get("env_steps"),
                         "total_env_steps": meta["total_env_steps"]})
    return rows


def _standard(row: dict, dynamics: str) -> bool:
    return row.get("push_vmax", 0.0) == 0.0 and row.get("dynamics", dynamics) == "trained"


def find_evaluations(root: Path, checkpoints: list[dict]) -> dict[tuple[str, int], dict]:
    """(resolved policy folder, step) -> the evaluation with the most episodes under the
    standard condition, from the results.json files under root."""
    known = {_key(c["policy"], c["step"]) for c in checkpoints}
    by_name = {(c["run"], c["label"], c["step"]): c for c in checkpoints}
    latest: dict[str, int] = {}
    for policy, step in known:
        latest[policy] = max(latest.get(policy, step), step)

    def checkpoint_of(row: dict, results_path: Path) -> tuple[str, int] | None:
        if "policy" not in row:  # a run's own results: its member's last stage
            policy, _ = _key(results_path.parent / "policies" / row["label"], None)
            return policy, latest.get(policy)
        # An evaluate row names its policy as evaluate was given it (relative to the
        # working directory); one evaluated elsewhere (the device's /tmp/ref/<run>) is
        # the checkpoint here with the same run, label, step and env steps.
        key = _key(row["policy"], row["step"])
        if key in known:
            return key
        c = by_name.get((Path(row["policy"]).parent.parent.name, row["label"], row["step"]))
        if c is not None and c["env_steps"] is not None and row.get("env_steps") == c["env_steps"]:
            return _key(c["policy"], c["step"])
        return None

    found: dict[tuple[str, int], dict] = {}
    for path in sorted(root.rglob("results.json")):
        results = json.loads(path.read_text())
        if not isinstance(results, dict) or "rows" not in results:
            continue
        device = results.get("device") or results.get("config", {}).get("device", "")
        dynamics = results.get("dynamics", "trained")
        for row in results["rows"]:
            key = checkpoint_of(row, path) if _standard(row, dynamics) else None
            if key not in known:
                continue
            episodes = row["no_payload"]["episodes"]
            if episodes > found.get(key, {}).get("episodes", 0):
                found[key] = {
                    "episodes": episodes, "device": device, "source": str(path),
                    **{f"{name}_{cond}": row[cond][field]
                       for cond in ("no_payload", "payload")
                       for name, field in (("fall_rate_pct", "fall_rate_pct"),
                                           ("e_pos_l_mm", "e_pos_l_mm_mean"))}}
    return found


def general_split(checkpoints: list[dict]) -> dict[tuple[str, int], str]:
    """(resolved policy folder, step) -> "train" or "test" for the general checkpoints."""
    by_seed: dict[tuple[str, int], list[dict]] = {}
    for c in checkpoints:
        if c["family"] == "general":
            by_seed.setdefault((c["variant"], c["seed"]), []).append(c)
    split = {}
    for (_, seed), members in by_seed.items():
        members.sort(key=lambda c: c["total_env_steps"])
        for i, c in enumerate(members):
            split[_key(c["policy"], c["step"])] = SPLITS[(i + seed) % 2]
    return split


def catalogue(root: Path) -> list[dict]:
    if not root.is_dir():
        raise ConfigError(f"root: {root} is not a folder")
    checkpoints = find_checkpoints(root)
    if not checkpoints:
        raise ConfigError(f"root: no policy checkpoints under {root}/<run>/policies/")
    evaluations = find_evaluations(root, checkpoints)
    split = general_split(checkpoints)
    for c in checkpoints:
        key = _key(c["policy"], c["step"])
        c["split"] = split.get(key, "")
        c["evaluation"] = evaluations.get(key)
    return checkpoints


def markdown(rows: list[dict]) -> str:
    def cell(e, key):
        return f"{e[key]:.1f}" if e else ""

    lines = ["| run | policy | step | env steps (M) | split | falls w/o payload (%) | "
             "falls w. payload (%) | E_pos-l w/o payload (mm) | evaluated |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        e = r["evaluation"]
        where = f"{e['device']}, {e['episodes']} episodes" if e else "not evaluated"
        lines.append(f"| {r['run']} | {r['label']} | {r['step']} | "
                     f"{r['total_env_steps'] / 1e6:.1f} | {r['split']} | "
                     f"{cell(e, 'fall_rate_pct_no_payload')} | "
                     f"{cell(e, 'fall_rate_pct_payload')} | "
                     f"{cell(e, 'e_pos_l_mm_no_payload')} | {where} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(prog="python -m ressafe_jax.catalogue",
                                     description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("root", type=Path, help="folder of runs, e.g. experiments/reference")
    parser.add_argument("--out", type=Path, default=None,
                        help="folder for checkpoints.json and checkpoints.md (default: print only)")
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args(argv)
    if args.out is not None and (args.out / "checkpoints.json").exists() and not args.overwrite:
        raise FileExistsError(f"--out: {args.out}/checkpoints.json exists; pass --overwrite "
                              "or choose another folder")
    rows = catalogue(args.root)
    table = markdown(rows)
    print(table)
    if args.out is not None:
        from ressafe_jax.experiment import write_json
        write_json(args.out / "checkpoints.json", {"root": str(args.root), "checkpoints": rows})
        (args.out / "checkpoints.md").write_text(table)
        print(f"[catalogue] wrote {args.out}/checkpoints.json, checkpoints.md")
    return rows


if __name__ == "__main__":
    try:
        main()
    except (ConfigError, FileNotFoundError, FileExistsError) as err:
        sys.exit(f"error: {err}")
