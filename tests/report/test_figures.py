"""Figures: one color per method in every panel; R² panels per task and ABS variant; the ablation
only where its arms ran."""

from pathlib import Path

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from bps.report.curves import RunData, method_colors, plot_learning_curves  # noqa: E402
from bps.report.figures import plot_ablation, plot_r_squared  # noqa: E402


def run(method, task, seed, with_r2=False):
    rows = [{"episodes": e, "best_return": e + seed, "best_objective": e / 100, "center_return": e,
             **({"critics/r2_aggregate": 0.1 * seed, "critics/test_r2": -0.1} if with_r2 else {})}
            for e in range(10, 101, 10)]
    return RunData(Path("."), method, task, seed, 100, rows, True)


def saved_axes(monkeypatch):
    """The axes of every figure saved from now on."""
    axes, save = [], plt.Figure.savefig

    def capture(fig, *args, **kwargs):
        axes.extend(fig.axes)
        return save(fig, *args, **kwargs)

    monkeypatch.setattr(plt.Figure, "savefig", capture)
    return axes


def test_a_method_keeps_its_color_across_tasks(tmp_path, monkeypatch):
    # hopper has all three methods, swimmer lacks "abs": its "ars" and "mpd" must keep their colors
    runs = [run(m, "hopper", 0) for m in ("abs", "ars", "mpd")] + \
           [run(m, "swimmer", 0) for m in ("ars", "mpd")]
    assert len(set(method_colors(runs).values())) == 3
    axes = saved_axes(monkeypatch)
    plot_learning_curves(runs, tmp_path / "curves.png")
    colors: dict[str, set[str]] = {}
    for ax in axes:
        for line in ax.get_lines():
            colors.setdefault(line.get_label().split(" (")[0], set()).add(line.get_color())
    assert {m: len(c) for m, c in colors.items()} == {"abs": 1, "ars": 1, "mpd": 1}


def test_r_squared_has_a_panel_per_task_and_variant(tmp_path, monkeypatch):
    runs = [run(m, "hopper", s, with_r2=True) for m in ("abs", "abs-critic-v2") for s in (0, 1)]
    runs.append(run("mpd", "hopper", 0))
    axes = saved_axes(monkeypatch)
    plot_r_squared(runs, tmp_path / "r2.png")
    titles = [ax.get_title() for ax in axes if ax.get_title()]
    assert titles == ["hopper, abs (2 runs)", "hopper, abs-critic-v2 (2 runs)"]


def test_ablation_shows_the_arms_and_abs_only_on_tasks_where_arms_ran(tmp_path, monkeypatch):
    runs = [run(m, "swimmer", 0) for m in ("abs", "abs-single", "abs-average", "mpd")]
    runs += [run(m, "hopper", 0) for m in ("abs", "mpd")]  # no ablation arm on hopper
    axes = saved_axes(monkeypatch)
    assert plot_ablation(runs, tmp_path / "ablation.png") is not None
    assert [ax.get_title() for ax in axes if ax.get_title()] == ["swimmer"]
    labels = {line.get_label().split(" (")[0] for ax in axes for line in ax.get_lines()}
    assert labels == {"abs", "abs-single", "abs-average"}
    assert plot_ablation(runs[-2:], tmp_path / "none.png") is None
    # the method the arms ablate (the paper's ABS) is drawn beside them too
    axes.clear()
    plot_ablation(runs + [run("abs-paper", "swimmer", 0)], tmp_path / "both.png")
    labels = {line.get_label().split(" (")[0] for ax in axes for line in ax.get_lines()}
    assert labels == {"abs", "abs-paper", "abs-single", "abs-average"}


def test_r_squared_adds_the_held_out_curve_where_the_weights_were_fitted(tmp_path, monkeypatch):
    stacked = [run("abs", "hopper", s, with_r2=True) for s in (0, 1)]
    for r in stacked:  # the first iterations have too few points for a held-out score
        for i, row in enumerate(r.rows):
            row["critics/r2_aggregate_held_out"] = float("nan") if i < 2 else -0.05
    softmax = [run("abs-paper", "hopper", 0, with_r2=True)]
    axes = saved_axes(monkeypatch)
    plot_r_squared(stacked + softmax, tmp_path / "r2.png")
    curves = {ax.get_title(): [line.get_label() for line in ax.get_lines()]
              for ax in axes if ax.get_title()}
    assert curves == {"hopper, abs (2 runs)": ["validation R²", "test R²", "validation R², held out"],
                      "hopper, abs-paper (1 runs)": ["validation R²", "test R²"]}
    held = [ax for ax in axes if not ax.get_title()][0]  # the histograms under the abs panel
    assert any("held out (median -0.05)" in t.get_text() for t in held.get_legend().get_texts())


def test_r_squared_draws_the_papers_best_critic_curve_where_it_was_logged(tmp_path, monkeypatch):
    new = [run("abs", "swimmer", 0, with_r2=True)]
    for i, row in enumerate(new[0].rows):
        row["critics/r2_best"] = 0.3 if i % 2 else 0.7
    old = [run("abs", "hopper", 0, with_r2=True)]  # a run folder from before the metric
    axes = saved_axes(monkeypatch)
    plot_r_squared(new + old, tmp_path / "r2.png")
    curves = {ax.get_title(): [line.get_label() for line in ax.get_lines()]
              for ax in axes if ax.get_title()}
    best = "best critic's R² (the paper's validation R²)"
    assert curves == {"swimmer, abs (1 runs)": ["validation R²", "test R²", best],
                      "hopper, abs (1 runs)": ["validation R²", "test R²"]}
    legends = [t.get_text() for ax in axes if not ax.get_title() and ax.get_legend()
               for t in ax.get_legend().get_texts()]
    assert f"{best} (median 0.50)" in legends


def test_the_curves_are_also_drawn_against_environment_steps_and_seconds(tmp_path, monkeypatch):
    def timed(seed, steps_per_episode):
        rows = [{"episodes": e, "env_steps": steps_per_episode * e, "time/elapsed": 3.0 * e + seed,
                 "best_return": float(e * (seed + 1)), "best_objective": e / 100}
                for e in range(10, 101, 10)]
        return RunData(Path("."), "sac", "hopper", seed, 100, rows, True)

    runs = [timed(0, 20), timed(1, 50)]
    for axis, key in (("env_steps", "env_steps"), ("seconds", "time/elapsed")):
        axes = saved_axes(monkeypatch)
        plot_learning_curves(runs, tmp_path / f"{axis}.png", axis=axis)
        ax = axes[1]  # best undiscounted return
        assert ax.get_xscale() == "log" and ax.get_xlabel().split()[0] in ("environment",
                                                                         "wall-clock")
        (line,) = ax.get_lines()
        for x, y in zip(line.get_xdata(), line.get_ydata(), strict=True):
            known = [max((r["best_return"] for r in run.rows if r[key] <= x), default=None)
                     for run in runs if x <= run.rows[-1][key]]
            known = [k for k in known if k is not None]
            assert (np.isnan(y) and not known) or y == pytest.approx(np.mean(known))
        monkeypatch.undo()


def test_a_metric_per_figure_wraps_the_tasks_into_rows(tmp_path, monkeypatch):
    """Fig. 3's layout: four tasks in rows of three panels, the fifth and sixth places empty."""
    from bps.report import curves

    figures = []
    monkeypatch.setattr(curves, "save_figure", lambda fig, out: figures.append(fig) or out)
    rows = [{"episodes": e, "best_return": e, "best_objective": e / 100} for e in (10, 20)]
    runs = [curves.RunData(tmp_path, "mpd", task, 0, 20, rows, True)
            for task in ("a", "b", "c", "d")]
    curves.plot_learning_curves(runs, tmp_path / "f.png", (curves.METRICS[0],), columns=3)
    axes = figures[0].axes
    assert len(axes) == 6
    assert [ax.get_visible() for ax in axes] == [True] * 4 + [False] * 2
    assert [ax.get_title() for ax in axes[:4]] == ["a", "b", "c", "d"]
    curves.plot_learning_curves(runs, tmp_path / "g.png", columns=3)  # both metrics: 4 rows
    axes = figures[1].axes
    assert len(axes) == 12 and sum(ax.get_visible() for ax in axes) == 8
    assert axes[6].get_visible() and axes[6].get_title() == "a"  # the second metric's first
