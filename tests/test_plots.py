"""Each figure draws the data it is given (not just axes): the artists of the saved
figure are read back and compared with the inputs."""

import json
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from ressafe_jax import plots
from ressafe_jax.evaluation.g1 import kick_table


@pytest.fixture
def figures(monkeypatch):
    """The figures the plotting functions save, kept for inspection, none written."""
    drawn = []
    monkeypatch.setattr(Figure, "savefig", lambda self, *args, **kwargs: drawn.append(self))
    monkeypatch.setattr(plots, "compact_png", lambda path: None)  # nothing was written
    return drawn


def _xy(line):
    return np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)


# --- per_motion_figure ---------------------------------------------------------------

def _eval_row(label: str, falls: dict, offset: float) -> dict:
    """An evaluation row with int motion ids, as `evaluate.summarize` returns them."""
    def cond(scale):
        return {"fall_rate_pct": 40.0, "e_pos_l_mm_mean": 30.0,
                "per_motion": {m: {"fall_rate_pct": scale * f,
                                   "e_pos_l_mm_mean": offset + 10.0 * m}
                               for m, f in falls.items()}}
    return {"label": label, "no_payload": cond(1.0), "payload": cond(0.5)}


@pytest.mark.parametrize("source", ["memory", "results.json"])
def test_per_motion_bars_are_the_values(figures, tmp_path, source):
    rows = [_eval_row("a", {0: 10.0, 1: 90.0, 3: 30.0}, 20.0),
            _eval_row("b", {0: 50.0, 1: 0.0}, 5.0)]  # b lacks motion 3
    if source == "results.json":  # keys become "0", "1", ... strings
        rows = json.loads(json.dumps(rows))
    assert plots.per_motion_figure(rows, tmp_path / "per_motion.png")
    (fig,) = figures
    # Axes row-major: (fall rate, E_pos-l) x (without, with payload); one bar set per row.
    panels = [("fall_rate_pct", 1.0), ("fall_rate_pct", 0.5),
              ("e_pos_l_mm_mean", None), ("e_pos_l_mm_mean", None)]
    expected_falls = {"a": [10.0, 90.0, 30.0], "b": [50.0, 0.0, np.nan]}
    expected_err = {"a": [20.0, 30.0, 50.0], "b": [5.0, 15.0, np.nan]}
    for ax, (key, scale) in zip(fig.axes, panels):
        assert len(ax.containers) == 2
        for bars, label in zip(ax.containers, "ab"):
            heights = [patch.get_height() for patch in bars]
            want = (np.array(expected_falls[label]) * scale if key == "fall_rate_pct"
                    else expected_err[label])
            np.testing.assert_allclose(heights, want)
    assert [t.get_text() for t in fig.axes[0].get_xticklabels()] == ["0", "1", "3"]


def test_per_motion_draws_only_the_conditions_evaluated(figures, tmp_path):
    """`evaluate --conditions payload`: rows without no_payload get the loaded panels alone
    (one column), and single-motion rows of that kind still write nothing, without an
    error."""
    rows = [_eval_row("a", {0: 10.0, 1: 90.0}, 20.0), _eval_row("b", {0: 50.0, 1: 0.0}, 5.0)]
    for r in rows:
        del r["no_payload"]
    assert plots.per_motion_figure(rows, tmp_path / "loaded.png")
    (fig,) = figures
    assert len(fig.axes) == 2 and "with payload" in fig.axes[0].get_title()
    np.testing.assert_allclose([p.get_height() for p in fig.axes[0].containers[0]], [5.0, 45.0])
    single = _eval_row("c", {0: 10.0}, 1.0)
    del single["no_payload"]
    assert not plots.per_motion_figure([single], tmp_path / "single.png")


def test_per_motion_heatmap_for_many_policies(figures, tmp_path):
    """More than MAX_BARS policies (two filters around 16 checkpoints: 32 rows): one
    heatmap row per policy, its cells the values (NaN where a row lacks the motion),
    its label with the overall value, the held-out motions framed."""
    rows = [_eval_row(f"p{i}", {0: 10.0 * i, 1: 5.0, 3: 1.0 * i}, float(i))
            for i in range(plots.MAX_BARS + 2)]
    del rows[0]["payload"]["per_motion"][3]
    assert plots.per_motion_figure(rows, tmp_path / "per_motion.png", held_out=[1])
    (fig,) = figures
    heatmaps = [ax for ax in fig.axes if ax.images]  # the colour bars are axes too
    assert len(heatmaps) == 4
    falls_without, falls_with = heatmaps[0], heatmaps[1]
    np.testing.assert_allclose(falls_without.images[0].get_array().filled(np.nan)[:, 0],
                               [10.0 * i for i in range(len(rows))])
    with_payload = falls_with.images[0].get_array()
    assert with_payload.mask[0, 2] and not with_payload.mask[1, 2]
    assert with_payload[1, 2] == pytest.approx(0.5)  # p1's motion 3: 1.0, half with payload
    assert [t.get_text() for t in falls_without.get_yticklabels()][:2] == ["p0 (40.0)",
                                                                           "p1 (40.0)"]
    frames = [p for p in falls_without.patches if isinstance(p, Rectangle)]
    assert [f.get_x() for f in frames] == [0.5]  # motion 1, the second column
    assert "held-out motions framed" in falls_without.get_title()


# --- training_figure -------------------------------------------------------

def _history(vmax):
    return [{"env_steps": 1e6 * (c + 1), "episode/return": [1.0 * c, 2.0 * c],
             "env/e_pos_l_mm": [50.0 - c, 60.0 - c],
             "episode/termination_rate": [0.5 / (c + 1), 0.4 / (c + 1)],
             "curriculum/push_vmax": vmax(c)} for c in range(4)]


def test_reference_training_lines_are_the_history(figures, tmp_path):
    history = _history(lambda c: [0.1 * c, 0.0])
    plots.training_figure(history, ["s0", "s1"], tmp_path / "training.png")
    (fig,) = figures
    steps = np.array([1.0, 2.0, 3.0, 4.0])  # millions
    keys = ["episode/return", "env/e_pos_l_mm", "episode/termination_rate",
            "curriculum/push_vmax"]
    for ax, key in zip(fig.axes, keys):
        assert [line.get_label() for line in ax.lines] == ["s0", "s1"]
        for m, line in enumerate(ax.lines):
            x, y = _xy(line)
            np.testing.assert_allclose(x, steps)
            np.testing.assert_allclose(y, [r[key][m] for r in history])
    assert fig.axes[3].get_title() == "push v_max (m/s)"  # it moved for s0


def test_flat_panels_say_so_in_their_titles(figures, tmp_path):
    plots.training_figure(_history(lambda c: [0.0, 0.0]), ["s0", "s1"],
                                    tmp_path / "a.png")
    plots.training_figure(_history(lambda c: [0.0, 0.5]), ["s0", "s1"],
                                    tmp_path / "b.png")
    flat, per_member = figures
    assert flat.axes[3].get_title() == ("push v_max (m/s): constant 0.00, "
                                        "curriculum did not move")
    assert per_member.axes[3].get_title() == ("push v_max (m/s): constant per member, "
                                              "0.00 to 0.50, curriculum did not move")
    assert flat.axes[3].lines and all(np.all(_xy(l)[1] == 0.0) for l in flat.axes[3].lines)
    assert flat.axes[0].get_title() == "episode return"


def test_missing_metrics_hide_their_panel(figures, tmp_path):
    history = [{k: v for k, v in r.items() if k != "env/e_pos_l_mm"}
               for r in _history(lambda c: [0.0, 0.0])]
    plots.training_figure(history, ["s0", "s1"], tmp_path / "training.png")
    (fig,) = figures
    assert [ax.get_visible() for ax in fig.axes] == [True, False, True, True]


# --- pareto_figure -------------------------------------------------------------------

def test_pareto_points_front_and_overlay_are_the_rows(figures, tmp_path):
    cond = lambda fall, err: {"fall_rate_pct": fall, "e_pos_l_mm_mean": err}
    # x: falls with payload; y: E_pos-l without payload (the tracking a filter costs).
    rows = [{"member": m, "payload": cond(f, 99.0), "no_payload": cond(50.0, e)}
            for m, f, e in (("a", 5.0, 40.0), ("b", 2.0, 50.0), ("c", 6.0, 60.0),
                            ("d", 1.0, 70.0))]
    overlay = [{"label": "Baseline*", "payload": cond(3.3, 1.0), "no_payload": cond(9, 85.0)}]
    plots.pareto_figure(rows, overlay, tmp_path / "pareto.png")
    (fig,) = figures
    ax = fig.axes[0]
    points = np.asarray(ax.collections[0].get_offsets())
    np.testing.assert_allclose(points, [[5, 40], [2, 50], [6, 60], [1, 70]])
    # c (6 %, 60 mm) is dominated by a (5 %, 40 mm); the front runs d, b, a.
    x, y = _xy(next(l for l in ax.lines if l.get_label() == "Pareto front"))
    np.testing.assert_allclose(x, [1, 2, 5])
    np.testing.assert_allclose(y, [70, 50, 40])
    np.testing.assert_allclose(np.asarray(ax.collections[1].get_offsets()), [[3.3, 85.0]])
    assert "Baseline*" in [t.get_text() for t in ax.texts]


# --- cartpole_figure -----------------------------------------------------------------

def test_cartpole_figure_draws_the_trajectories(figures, tmp_path):
    T, N = 12, 3
    rng = np.random.default_rng(0)
    alive = np.ones((T, N), np.float32)
    alive[8:, 1] = 0.0  # episode 1 ends early: drawn only while alive
    traj = {name: {"position": rng.uniform(-0.5, 0.6, (T, N)).astype(np.float32),
                   "alive": alive} for name in ("reference", "dh", "residual")}
    cfg = SimpleNamespace(plot_episodes=2, cartpole=SimpleNamespace(
        dt=0.1, constraint_position=0.5, target_position=0.6))
    u_ref = rng.uniform(-1, 1, T)
    u_dh, u_res = np.minimum(u_ref, 0.2), np.minimum(u_ref, 0.3)
    # Panel (c)'s set: u <= 0.2 (a < 0) on the first half, u >= -0.5 (a > 0) after.
    hyperplane = np.array([[-1.0, -0.2]] * 6 + [[2.0, -1.0]] * 6)
    plots.cartpole_figure(traj, cfg, tmp_path / "figure.png", u_ref, u_dh, u_res, hyperplane)
    (fig,) = figures
    t = np.arange(1, T + 1) * 0.1
    ref_ax, filtered_ax, action_ax = fig.axes
    for i in range(2):  # plot_episodes of the 3
        m = alive[:, i] > 0
        x, y = _xy(ref_ax.lines[i])
        np.testing.assert_allclose(x, t[m])
        np.testing.assert_allclose(y, traj["reference"]["position"][m, i])
        for j, name in enumerate(("dh", "residual")):
            x, y = _xy(filtered_ax.lines[2 * i + j])
            np.testing.assert_allclose(y, traj[name]["position"][m, i])
    # Panel (c): a_ref, the DH- and the residual-filtered action, as given.
    for line, want in zip(action_ax.lines[:3], (u_ref, u_dh, u_res)):
        np.testing.assert_allclose(_xy(line)[1], want)
    # The shaded set: [-1, 0.2] where a < 0, [-0.5, 1] where a > 0.
    (band,) = action_ax.collections
    ys = np.concatenate([p.vertices[:, 1] for p in band.get_paths()])
    assert np.isclose(ys.min(), -1.0) and np.isclose(ys.max(), 1.0)
    assert np.any(np.isclose(ys, 0.2)) and np.any(np.isclose(ys, -0.5))


def test_pareto_names_sweep_members_by_their_grid_values(figures, tmp_path):
    cond = lambda fall, err: {"fall_rate_pct": fall, "e_pos_l_mm_mean": err}
    rows = [{"member": f"lam={lam:g},m={m:g}-s0", "grid": {"f.lam": lam, "e.m": m},
             "payload": cond(fall, 40.0), "no_payload": cond(0.0, 20.0)}
            for lam, m, fall in ((0.07, 3, 5.0), (1, 0, 9.0))]
    plots.pareto_figure(rows, [], tmp_path / "pareto.png")
    (fig,) = figures
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.texts] == ["0.07/3", "1/0"]
    assert ax.get_title() == "members labelled lam / m"
    # Members of several seeds carry their seed.
    seeded = [{**r, "seed": seed} for r, seed in zip(rows, (0, 1))]
    plots.pareto_figure(seeded, [], tmp_path / "pareto-seeds.png")
    assert [t.get_text() for t in figures[-1].axes[0].texts] == ["0.07/3 s0", "1/0 s1"]


def test_save_figure_writes_a_png_as_a_palette_image_of_the_same_picture(tmp_path):
    """plots.save_figure: a PNG comes out as a 256-colour palette image, smaller than the
    RGBA that matplotlib writes and the same picture to within a few grey levels; another
    format is written as matplotlib writes it."""
    from PIL import Image

    def figure():
        fig, ax = plots.plt.subplots(figsize=(4, 3))
        x = np.linspace(0, 6, 200)
        for k in range(5):
            ax.plot(x, np.sin(x + k), label=str(k))
        ax.legend()
        return fig

    raw = tmp_path / "raw.png"
    fig = figure()
    fig.tight_layout()
    fig.savefig(raw, dpi=110)
    plots.save_figure(figure(), tmp_path / "compact.png")
    plots.save_figure(figure(), tmp_path / "figure.pdf")
    compact = Image.open(tmp_path / "compact.png")
    assert compact.mode == "P" and Image.open(raw).mode == "RGBA"
    assert (tmp_path / "compact.png").stat().st_size < 0.7 * raw.stat().st_size
    diff = np.abs(np.asarray(compact.convert("RGB"), np.int16)
                  - np.asarray(Image.open(raw).convert("RGB"), np.int16))
    assert diff.mean() < 2.0 and np.percentile(diff, 99) < 40
    assert (tmp_path / "figure.pdf").read_bytes().startswith(b"%PDF")


# --- kick_figure ---------------------------------------------------------------------------

def test_kick_figure_draws_each_policys_falls_by_kick_once(figures, tmp_path):
    """kick_figure: one heatmap per policy name (a reference alone met twice is drawn once),
    its image the by_kick fall rates, each cell with episodes written as `rate (n)`; no
    figure when no row holds by_kick under the condition."""
    forward, left = np.array([0.15, 0.45, 0.0, 0.0]), np.array([0.0, 0.0, 0.35, -0.25])
    table = lambda fell: kick_table(np.array(fell, bool), forward, left)
    rows = [("filter", {"push_no_payload": {"by_kick": table([0, 1, 1, 0])}}),
            ("ref alone", {"push_no_payload": {"by_kick": table([1, 1, 1, 1])}}),
            ("ref alone", {"push_no_payload": {"by_kick": table([1, 1, 1, 1])}})]
    assert plots.kick_figure(rows, "push_no_payload", tmp_path / "kicks.png")
    (fig,) = figures
    titled = [ax for ax in fig.axes if ax.get_title()]
    assert [ax.get_title() for ax in titled] == ["filter", "ref alone"]
    image = np.ma.filled(titled[0].get_images()[0].get_array(), np.nan)
    np.testing.assert_array_equal(image, np.array(rows[0][1]["push_no_payload"]["by_kick"][
        "fall_rate_pct"]))
    assert sorted(t.get_text() for t in titled[0].texts) == ["0\n(1)", "0\n(1)", "100\n(1)",
                                                            "100\n(1)"]
    assert not plots.kick_figure([("x", {"no_payload": {}})], "push_no_payload",
                                 tmp_path / "none.png")
