"""Issue 50's levers on one figure: every committed G1 formulation's seeds, on the same
1000 evaluation episodes per condition (`--seed 12345`), beside the Baseline alone.

    python scripts/plot_levers.py --out experiments/ressafe/levers.png

(a) unloaded E_pos-l against loaded falls (the Pareto axes of `sweep`'s pareto.png), with the
region where a point meets both targets (<= 5 % falls, <= 1.25 x the Baseline's E_pos-l);
(b) the minimal-intervention ratio, mean ‖Δ‖ without payload over mean ‖Δ‖ with it,
against the same falls (target <= 0.5). A hollow marker is one seed; a filled one, with
its name, the mean of a formulation's seeds. The formulations and their files are
`GROUPS`; budgets differ between them (their names say which).
"""

from __future__ import annotations

import argparse
import functools
from pathlib import Path

import numpy as np

from ressafe_jax import results
from ressafe_jax.plots import plt, save_figure

R = Path("experiments/ressafe")
# name -> (results file or files, the start of its members' labels: one formulation's seeds)
PULL_FULL = R / "calm-pull-full-state-gpu-53M"
GROUPS = {
    "paper (Table 1), 53 M": (R / "seeds-gpu-53M/evaluation.json", "s"),
    "full-state actor (Table 2), 53 M": (R / "seeds-gpu-53M-full-state/evaluation.json", "s"),
    "calm pull 0.3, 53 M": (R / "calm-pull-gpu-53M/evaluation.json", "calm_pull_weight=0.3"),
    "calm pull 0.3, 71 M": (R / "calm-pull-gpu-71M/evaluation.json", "calm_pull_weight=0.3"),
    "calm pull 0.3, 84 M": (R / "calm-pull-gpu-84M/evaluation.json", "calm_pull_weight=0.3"),
    "calm pull 3, 53 M (1 seed)": (R / "calm-pull-gpu-53M/link2-results.json",
                                   "calm_pull_weight=3-"),
    "calm pull 0.3, full-state actor, 53 M": (
        tuple(PULL_FULL / f"s{seed}-results.json" for seed in range(3)), "calm_pull_weight=0.3"),
    **{f"λ curriculum to {lam}, 25 M": (R / "pareto-gpu-25M/results.json",
                                        f"min_norm_final={lam}-")
       for lam in ("0.07", "0.3", "1", "3")},
}
BASELINE = "baseline-m0@37 alone"
FALL_TARGET, TRACKING_RATIO, DELTA_RATIO = 5.0, 1.25, 0.5


@functools.cache
def file_rows(path: Path) -> list[dict]:
    """The rows of one results file, read once (several formulations share a file)."""
    return results.read(path)["rows"]


def seed_rows(path: Path | tuple[Path, ...], prefix: str) -> list[dict]:
    """The filter rows of `path` (or of each of several files, one seed each) whose labels
    start with `prefix` (one per seed)."""
    rows = [r for one in (path if isinstance(path, tuple) else (path,)) for r in file_rows(one)
            if not r["label"].endswith(" alone") and r["label"].startswith(prefix)]
    if not rows:
        raise SystemExit(f"{path}: no rows labelled {prefix}...")
    return rows


def axes_of(row: dict) -> tuple[float, float, float]:
    """(loaded falls %, unloaded E_pos-l mm, unloaded / loaded mean ‖Δ‖) of one row."""
    loaded, unloaded = row["payload"], row["no_payload"]
    ratio = unloaded.get("delta_norm_mean", 0.0) / max(loaded.get("delta_norm_mean", 0.0), 1e-9)
    return loaded["fall_rate_pct"], unloaded["e_pos_l_mm_mean"], ratio


def lever_figure(groups: dict[str, np.ndarray], baseline: tuple, path: Path) -> plt.Figure:
    """The two panels (module docstring) of `groups` {name: [seeds, 3] axes_of}."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(13.0, 5.5))
    colours = plt.get_cmap("tab20" if len(groups) > 10 else "tab10")
    for i, (name, xyz) in enumerate(groups.items()):
        mean = xyz.mean(axis=0)
        for ax, col in ((left, 1), (right, 2)):
            ax.scatter(xyz[:, 0], xyz[:, col], facecolors="none", edgecolors=colours(i), s=30)
            ax.scatter([mean[0]], [mean[col]], color=colours(i), s=60, label=name, zorder=3)
    left.scatter([baseline[0]], [baseline[1]], marker="*", s=160, color="black",
                 label="the Baseline alone", zorder=4)
    track_max = TRACKING_RATIO * baseline[1]
    for ax, y_max, what in ((left, track_max, f"E_pos-l <= {track_max:.1f} mm"),
                            (right, DELTA_RATIO, f"ratio <= {DELTA_RATIO:g}")):
        ax.fill_between([0.0, FALL_TARGET], 0.0, y_max, color="tab:green", alpha=0.15,
                        label=f"targets: falls <= {FALL_TARGET:g} %, {what}")
        ax.set_xlabel("falls with payload (%)")
        ax.grid(alpha=0.3)
    left.set_xlim(0.0, max(baseline[0], max(g[:, 0].max() for g in groups.values())) + 3.0)
    right.set_xlim(0.0, max(g[:, 0].max() for g in groups.values()) + 3.0)
    left.set_ylim(0.8 * min(baseline[1], min(g[:, 1].min() for g in groups.values())),
                  left.get_ylim()[1])
    left.set_ylabel("E_pos-l without payload (mm)")
    right.set_ylabel("mean ‖Δ‖ without payload / with payload")
    left.set_title("(a) tracking kept against loaded safety", fontsize=10)
    right.set_title("(b) a correction only where it is needed", fontsize=10)
    left.legend(fontsize=7, loc="upper right")
    save_figure(fig, path, dpi=120)
    return fig


def main(argv: list[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    if args.out.exists():
        raise SystemExit(f"--out {args.out} exists; remove it first")
    groups = {name: np.array([axes_of(r) for r in seed_rows(path, prefix)])
              for name, (path, prefix) in GROUPS.items()}
    alone = next(r for r in file_rows(GROUPS["calm pull 0.3, 53 M"][0])
                 if r["label"] == BASELINE)
    lever_figure(groups, axes_of(alone), args.out)
    print(f"wrote {args.out}: {sum(len(g) for g in groups.values())} points in "
          f"{len(groups)} formulations")
    return args.out


if __name__ == "__main__":
    main()
