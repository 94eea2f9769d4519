"""Figures. Imported lazily: matplotlib is only needed when plotting."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402  (matplotlib's own dependency)

DH_COLOR = "tab:blue"
RES_COLOR = "tab:brown"
REF_COLOR = "tab:gray"


def save_figure(fig: plt.Figure, path: Path, dpi: int = 110, rect=None) -> None:
    """Lays out (within `rect`, figure fractions, if given), writes (making its folder)
    and closes a figure. A PNG is written as a 256-colour palette image (`compact_png`)."""
    fig.tight_layout(rect=rect)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    if path.suffix.lower() == ".png":
        compact_png(path)


def compact_png(path: Path) -> None:
    """Rewrites an opaque PNG in place as a 256-colour palette image: a line or bar plot
    looks the same and takes about a third of the bytes (the committed figures share the
    tree's size budget). A PNG with transparency is left as it is."""
    with Image.open(path) as image:
        image.load()
    if image.mode == "P":
        return
    if image.mode in ("RGBA", "LA") and image.getchannel("A").getextrema()[0] < 255:
        return
    image.convert("RGB").quantize(256).save(path, optimize=True)


def _valid(traj: dict, i: int):
    alive = traj["alive"][:, i] > 0
    return alive


def cartpole_figure(traj: dict, cfg, path: Path, u_ref, u_dh, u_res, hyperplane
                    ) -> plt.Figure:
    """Fig. 3: (a) reference p(t); (b) DH and residual p(t); (c) along the first
    residual-filtered trajectory: a_ref, the DH- and residual-filtered actions, and
    DH's safe action set {u in [-1, 1] : a u >= b} shaded green.

    traj: {"reference", "dh", "residual"} evaluation rollouts of one seed;
    u_ref, u_dh, u_res [T']: actions at that trajectory's states; hyperplane [T', 2]: (a, b)."""
    dt = cfg.cartpole.dt
    T = traj["reference"]["position"].shape[0]
    t = np.arange(1, T + 1) * dt
    n = min(cfg.plot_episodes, traj["reference"]["position"].shape[1])
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))

    ax = axes[0]
    for i in range(n):
        m = _valid(traj["reference"], i)
        ax.plot(t[m], traj["reference"]["position"][m, i], color=REF_COLOR, alpha=0.8)
    _bounds(ax, cfg)
    ax.set_title("(a) reference policy")

    ax = axes[1]
    for i in range(n):
        for name, color in (("dh", DH_COLOR), ("residual", RES_COLOR)):
            m = _valid(traj[name], i)
            label = {"dh": "DH filter", "residual": "residual (ResSafe)"}[name]
            ax.plot(t[m], traj[name]["position"][m, i], color=color, alpha=0.8,
                    label=label if i == 0 else None)
    _bounds(ax, cfg)
    ax.legend(loc="lower right")
    ax.set_title("(b) safety-filtered")

    _filtered_actions(axes[2], t, u_ref, u_dh, u_res, hyperplane)
    save_figure(fig, path, dpi=120)
    return fig


def _filtered_actions(ax, t, u_ref, u_dh, u_res, hyperplane) -> None:
    """Fig. 3 (c): a_ref, both filtered actions and DH's safe set along one trajectory."""
    a, b = np.asarray(hyperplane)[:, 0], np.asarray(hyperplane)[:, 1]
    bound = np.clip(np.where(np.abs(a) > 1e-6, b / np.where(np.abs(a) > 1e-6, a, 1.0), -1.0), -1, 1)
    lo = np.where(a > 0, bound, -1.0)
    hi = np.where(a > 0, 1.0, np.where(np.abs(a) > 1e-6, bound, 1.0))
    tc = t[: len(u_ref)]
    ax.fill_between(tc, lo, hi, color="tab:green", alpha=0.25, step="mid",
                    label="DH safe action set")
    ax.plot(tc, u_ref, color=REF_COLOR, ls=":", label="$a_{ref}$")
    ax.plot(tc, u_dh, color=DH_COLOR, label="DH filtered")
    ax.plot(tc, u_res, color=RES_COLOR, label="residual filtered")
    ax.set_ylim(-1.05, 1.05)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("u")
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title("(c) filtered actions along a residual trajectory")


def _bounds(ax, cfg) -> None:
    ax.axhline(cfg.cartpole.constraint_position, color="tab:red", ls="--",
               label="constraint p = 0.5")
    ax.axhline(cfg.cartpole.target_position, color="k", ls=":", label="target p = 0.6")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("cart position p (m)")


REFERENCE_PANELS = (("episode/return", "episode return"), ("env/e_pos_l_mm", "E_pos-l (mm)"),
                    ("episode/termination_rate", "fall rate of finished episodes"),
                    ("curriculum/push_vmax", "push v_max (m/s)"))


def training_figure(history: list[dict], labels: list[str], path: Path,
                    panels=REFERENCE_PANELS) -> None:
    """Training curves of a pipeline run, one line per member: each (metric, title)
    panel against env steps; a metric no chunk logged hides its panel, a flat one
    says so in its title (`_panel_title`)."""
    if not history:
        return
    steps = np.array([r["env_steps"] for r in history]) / 1e6
    cols = math.ceil(math.sqrt(len(panels)))
    rows = math.ceil(len(panels) / cols)
    fig, grid = plt.subplots(rows, cols, figsize=(4.4 * cols, 3.2 * rows), squeeze=False)
    axes = list(grid.flat)
    for extra in axes[len(panels):]:  # a grid with a cell to spare
        fig.delaxes(extra)
    for ax, (key, title) in zip(axes, panels):
        if key not in history[0]:
            ax.set_visible(False)
            continue
        values = np.array([np.atleast_1d(r[key]) for r in history], float)  # [chunks, members]
        for m in range(values.shape[1]):
            ax.plot(steps, values[:, m], label=labels[m] if m < len(labels) else str(m))
        ax.set_title(_panel_title(title, values, key), fontsize=9)
        ax.set_xlabel("env steps per member (M)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    save_figure(fig, path, dpi=110)


def _panel_title(title: str, values: np.ndarray, key: str) -> str:
    """`title`, saying so when every member's curve is flat: a line at 0 reads as a
    result, but is a curriculum (or metric) that never moved. One point is no curve."""
    if values.shape[0] < 2:
        return title
    columns = [c[np.isfinite(c)] for c in values.T]
    columns = [c for c in columns if c.size]
    if not columns or any(c.min() != c.max() for c in columns):
        return title
    lo, hi = min(c[0] for c in columns), max(c[0] for c in columns)
    level = f"{lo:.2f}" if lo == hi else f"per member, {lo:.2f} to {hi:.2f}"
    why = ", curriculum did not move" if key.startswith("curriculum/") else ""
    return f"{title}: constant {level}{why}"


def _motion_value(per_motion: dict, motion: int, key: str) -> float:
    """per_motion[motion][key], keyed by int motion ids (rows in memory, as
    `evaluate.summarize` returns them) or by their strings (rows read from
    results.json); NaN for a motion the row lacks."""
    entry = per_motion.get(motion, per_motion.get(str(motion)))
    return np.nan if entry is None else entry[key]


MAX_BARS = 6  # per_motion_figure: more policies than this are drawn as heatmap rows
_MOTION_CONDITIONS = [("no_payload", "without payload"), ("payload", "with payload")]
_MOTION_PANELS = [("fall_rate_pct", "fall rate (%)"), ("e_pos_l_mm_mean", "E_pos-l (mm)")]


def per_motion_figure(rows: list[dict], path: Path, held_out: list[int] | None = None) -> bool:
    """Per-motion evaluation of tracking policies (evaluate's or train_reference's
    result rows): fall rate and E_pos-l on each motion, without and with payload; one
    bar per policy, or, for more than MAX_BARS policies (e.g. two filters around 16
    checkpoints), one heatmap row per policy. Motions in `held_out` (those a filter
    never trained on) are shaded grey (bars) or framed (heatmaps). Returns False,
    writing nothing, when no row covers more than one motion (a single-motion policy's
    table says it all). Only the conditions that every row holds are drawn (evaluate
    --conditions payload: the loaded panels alone)."""
    conditions = [(c, t) for c, t in _MOTION_CONDITIONS if all(c in r for r in rows)]
    rows = [r for r in rows if len(r[conditions[0][0]]["per_motion"]) > 1] if conditions else []
    if not rows:
        return False
    motions = sorted({int(m) for r in rows for c, _ in conditions for m in r[c]["per_motion"]})
    held = [j for j, m in enumerate(motions) if m in (held_out or ())]
    draw = _motion_bars if len(rows) <= MAX_BARS else _motion_heatmap
    width = max(8.0, 0.32 * len(motions)) * len(conditions) / 1.6
    height = 6.4 if draw is _motion_bars else 2.0 + 0.28 * len(rows) * len(_MOTION_PANELS)
    fig, axes = plt.subplots(len(_MOTION_PANELS), len(conditions), squeeze=False,
                             figsize=(width, height))
    for col, (cond, cond_title) in enumerate(conditions):
        for row_i, (key, title) in enumerate(_MOTION_PANELS):
            ax = axes[row_i, col]
            values = np.array([[_motion_value(r[cond]["per_motion"], m, key) for m in motions]
                               for r in rows])
            draw(ax, rows, values, held, key, f"{title}, {cond_title}", cond, col == 0)
            ax.set_xticks(np.arange(len(motions)), [str(m) for m in motions], fontsize=6)
            if row_i == len(_MOTION_PANELS) - 1:
                ax.set_xlabel("motion")
    if draw is _motion_bars:
        axes[0, 0].legend(fontsize=7)
    save_figure(fig, path, dpi=110)
    return True


def _motion_bars(ax, rows, values, held, key, title, cond, first_column) -> None:
    """One bar per policy and motion; the held-out motions shaded."""
    width = 0.8 / len(rows)
    x = np.arange(values.shape[1])
    for i, r in enumerate(rows):
        ax.bar(x - 0.4 + (i + 0.5) * width, values[i], width, label=r["label"])
    overall = " / ".join(f"{r[cond][key]:.1f}" for r in rows)
    ax.set_title(f"{title} (overall {overall})", fontsize=9)
    for j in held:
        ax.axvspan(j - 0.5, j + 0.5, color="0.85", zorder=0,
                   label="held out of training" if j == held[0] else None)
    ax.set_xlim(-0.6, len(x) - 0.4)
    ax.grid(axis="y", alpha=0.3)
    if key == "fall_rate_pct":
        ax.set_ylim(0, 100)


def _motion_heatmap(ax, rows, values, held, key, title, cond, first_column) -> None:
    """One row per policy (its label and overall value), one column per motion; the
    held-out motions framed."""
    falls = key == "fall_rate_pct"
    image = ax.imshow(np.ma.masked_invalid(values), aspect="auto", interpolation="nearest",
                      cmap="Reds" if falls else "viridis",
                      **({"vmin": 0.0, "vmax": 100.0} if falls else {}))
    ax.figure.colorbar(image, ax=ax, fraction=0.03, pad=0.01)
    ax.set_yticks(np.arange(len(rows)),
                  [f"{r['label']} ({r[cond][key]:.1f})" for r in rows] if first_column
                  else [f"{r[cond][key]:.1f}" for r in rows], fontsize=6)
    for j in held:
        ax.add_patch(plt.Rectangle((j - 0.5, -0.5), 1.0, len(rows), fill=False,
                                   edgecolor="black", linewidth=1.2))
    framed = ", held-out motions framed" if held else ""
    ax.set_title(f"{title} (overall in brackets{framed})", fontsize=9)


def kick_figure(rows: list[tuple[str, dict]], condition: str, path: Path) -> bool:
    """The falls after a kick (evaluate's `by_kick` of `condition`) as one heatmap per
    policy: kick direction against speed, each cell's fall rate and episodes written in.
    `rows`: (name, result row); a name met again (the same reference alone beside two
    filters) is drawn once. Returns False, writing nothing, when no row holds one."""
    held = list({name: r[condition]["by_kick"] for name, r in rows  # a name once
                 if "by_kick" in r.get(condition, {})}.items())
    if not held:
        return False
    cols = min(len(held), 2)
    fig, axes = plt.subplots(math.ceil(len(held) / cols), cols, squeeze=False,
                             figsize=(5.2 * cols, 2.6 * math.ceil(len(held) / cols)))
    for ax, (name, table) in zip(axes.flat, held):
        rate, episodes = np.array(table["fall_rate_pct"], float), np.array(table["episodes"])
        ax.imshow(np.ma.masked_invalid(rate), cmap="Reds", vmin=0.0, vmax=100.0,
                  aspect="auto", interpolation="nearest")
        for (d, b), n in np.ndenumerate(episodes):
            if n:
                ax.text(b, d, f"{rate[d, b]:.0f}\n({n})", ha="center", va="center",
                        fontsize=6, color="white" if rate[d, b] > 60 else "black")
        edges = table["speed_edges_mps"]
        ax.set_xticks(np.arange(len(edges)), [f"{e:g}-" for e in edges], fontsize=7)
        ax.set_yticks(np.arange(len(table["directions"])), table["directions"], fontsize=7)
        ax.set_xlabel("kick speed (m/s, bin start)", fontsize=7)
        ax.set_title(name, fontsize=8)
    for ax in list(axes.flat)[len(held):]:
        ax.axis("off")
    fig.suptitle(f"falls (%) after a kick, {condition} (episodes in brackets)", fontsize=9)
    save_figure(fig, path, dpi=110)
    return True


def pareto_front(points: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated points of [N, 2] (both coordinates minimised),
    sorted by the first coordinate."""
    order = np.lexsort((points[:, 1], points[:, 0]))
    front, best = [], np.inf
    for i in order:
        if points[i, 1] < best:
            front.append(i)
            best = points[i, 1]
    return np.asarray(front, int)


def _point_names(rows: list[dict]) -> tuple[list[str], str]:
    """Short names of sweep members: their grid values joined by '/' (and the key
    naming the order, e.g. 'min_norm_weight / payload_max_mass'), else the labels."""
    grids = [r.get("grid") for r in rows]
    if not all(grids) or len({tuple(g) for g in grids}) != 1:
        return [r["member"] for r in rows], ""
    keys = list(grids[0])
    several_seeds = len({r.get("seed") for r in rows}) > 1
    names = ["/".join(f"{g[k]:g}" for k in keys) + (f" s{r['seed']}" if several_seeds else "")
             for g, r in zip(grids, rows)]
    return names, " / ".join(k.partition(".")[2] for k in keys)


def pareto_figure(rows: list[dict], overlay: list[dict], path: Path,
                  fall_condition: str = "payload",
                  error_condition: str = "no_payload",
                  target: tuple[float, float] | None = None) -> plt.Figure:
    """E_pos-l under `error_condition` (the tracking a filter costs where the reference
    alone is safe) against the fall rate under `fall_condition` (what it saves), one
    point per sweep member (grid values in the label), the members' Pareto front
    drawn, `overlay` rows (evaluate's: Baseline, Baseline*, Safety(w), ResSafe) as
    labelled stars and, given `target` (the most falls, the most E_pos-l), the region
    where a point meets both shaded."""
    point = lambda r: [r[fall_condition]["fall_rate_pct"], r[error_condition]["e_pos_l_mm_mean"]]
    xy = np.array([point(r) for r in rows], float)
    fig, ax = plt.subplots(figsize=(8.0, 6.0))
    ax.scatter(xy[:, 0], xy[:, 1], color="tab:brown", label="sweep members", zorder=3)
    names, key = _point_names(rows)
    for name, (x, y) in zip(names, xy):
        ax.annotate(name, (x, y), fontsize=7, xytext=(3, 3), textcoords="offset points")
    if key:
        ax.set_title(f"members labelled {key}", fontsize=9)
    front = pareto_front(xy)
    # Ringed markers on the line, so that a front of one point still shows.
    ax.plot(xy[front, 0], xy[front, 1], color="tab:brown", ls="--", marker="o", ms=11,
            mfc="none", label="Pareto front")
    for r in overlay:
        x, y = point(r)
        ax.scatter([x], [y], marker="*", s=120, color="tab:blue", zorder=4)
        ax.annotate(r["label"], (x, y), fontsize=7, xytext=(4, -8), textcoords="offset points")
    if target is not None:  # the region within the points' axes, the axes kept
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        ax.fill_between([0.0, target[0]], 0.0, target[1], color="tab:green", alpha=0.15,
                        label=f"target: falls <= {target[0]:g} %, E_pos-l <= {target[1]:.1f} mm")
        ax.set_xlim(min(x0, 0.0), x1)
        ax.set_ylim(y0, y1)
    ax.set_xlabel(f"fall rate, {fall_condition.replace('_', ' ')} (%)")
    ax.set_ylabel(f"E_pos-l, {error_condition.replace('_', ' ')} (mm)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, path, dpi=120)
    return fig


def generalisation_figure(summary: dict, path: Path) -> plt.Figure:
    """Fig. 4: fall rate per reference checkpoint, (a) of the single-checkpoint filters
    (the checkpoint they trained with marked) and (b) of the multi-checkpoint ones
    (train checkpoints, then the unseen test ones), each beside the checkpoint alone;
    rows: the evaluation's conditions (with and without payload, and pushed where it
    pushed). `summary`: `generalisation.summarize`'s."""
    table, train, test = summary["fall_rate_pct"], summary["train"], summary["test"]
    order = list(train) + list(test)
    series = {"a": [("reference", "reference alone", REF_COLOR),
                    ("residual-single", "residual", RES_COLOR), ("dh-single", "DH", DH_COLOR)],
              "b": [("reference", "reference alone", REF_COLOR),
                    ("residual-multi", "residual", RES_COLOR), ("dh-multi", "DH", DH_COLOR)]}
    titles = {"payload": "with payload", "no_payload": "without payload",
              "push_payload": "pushed, with payload", "push_no_payload": "pushed, without payload"}
    present = next(iter(table.values()))  # every row's conditions, in the titles' order
    conditions = [(c, title) for c, title in titles.items() if c in present]
    fig, axes = plt.subplots(len(conditions), 2, figsize=(14, 3.5 * len(conditions)),
                             squeeze=False)
    x = np.arange(len(order))
    for row, (cond, cond_title) in enumerate(conditions):
        for col, panel in enumerate(("a", "b")):
            ax = axes[row, col]
            shown = [s for s in series[panel] if s[0] in table]
            width = 0.8 / max(len(shown), 1)
            for i, (name, label, color) in enumerate(shown):
                values = [table[name][cond][j] for j in order]
                ax.bar(x - 0.4 + (i + 0.5) * width, values, width, color=color, label=label)
            ax.axvline(len(train) - 0.5, color="k", lw=1.2, ls="--", zorder=3)  # train | test
            if panel == "a":
                for j in summary["trained_on"].get("residual-single", []):
                    ax.axvspan(order.index(j) - 0.45, order.index(j) + 0.45, color="gold",
                               alpha=0.3, label="trained with")
                title = "(a) trained with one checkpoint"
            else:
                title = "(b) trained with the 8 train checkpoints"
            ax.set_title(f"{title}, {cond_title}: train | unseen test", fontsize=9)
            ax.set_xticks(x, [str(j) for j in order], fontsize=7)
            ax.set_ylim(0, 100)
            ax.set_ylabel("fall rate (%)")
            ax.grid(axis="y", alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=len(labels), fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("reference checkpoint (catalogue index)")
    save_figure(fig, path, dpi=110, rect=(0, 0, 1, 0.95))  # the legend above the panels
    return fig
