"""The results table: fractions of the budget, mean ± SE, and the shared budget of a task."""

from pathlib import Path

import numpy as np

from bps.report.curves import RunData
from bps.report.table import build_rows, write_table


def run(method, seed, budget, best, logged=None):
    """A run whose best return is `best(e)` at each logged episode count e; it finished unless
    it `logged` fewer episodes than its budget."""
    logged = budget if logged is None else logged
    rows = [{"episodes": e, "best_return": best(e), "best_objective": best(e) / 100,
             "center_return": best(e)} for e in range(10, logged + 1, 10)]
    return RunData(Path("."), method, "hopper", seed, budget, rows, logged == budget)


def test_rows_compare_at_the_tasks_shared_budget(tmp_path):
    runs = [run("ars", s, 300, lambda e, s=s: e + s) for s in (0, 2)]
    runs += [run("abs", s, 100, lambda e, s=s: 2 * e + s) for s in (0, 2)]
    rows = {r.method: r for r in build_rows(runs)}
    assert rows["ars"].budget == 300 and rows["abs"].budget == 100
    assert rows["ars"].shared_budget == rows["abs"].shared_budget == 100
    assert rows["ars"].shared.mean == 101.0 and rows["ars"].shared.sem == 1.0
    assert rows["abs"].shared.mean == 201.0 and rows["ars"].undiscounted[-1].mean == 301.0
    assert rows["ars"].undiscounted[1].mean == 151.0  # 50% of 300 episodes
    md, csv = write_table(list(rows.values()), tmp_path / "t.md", tmp_path / "t.csv")
    assert "101.0 ± 1.0 @ 100" in md.read_text()
    assert "ars,hopper,screened,300,2,0,best_return_shared,0.333" in csv.read_text()


def test_no_shared_column_when_budgets_agree(tmp_path):
    md, _ = write_table(build_rows([run("ars", 0, 100, float), run("abs", 0, 100, float)]),
                        tmp_path / "t.md", tmp_path / "t.csv")
    assert "shared" not in md.read_text()


def test_a_partial_run_counts_only_where_it_got_to(tmp_path):
    whole = [run("ars", s, 200, lambda e, s=s: e + s) for s in (0, 2)]
    partial = run("ars", 4, 200, lambda e: 1000.0, logged=80)
    (row,) = build_rows([*whole, partial])
    assert row.seeds == 3 and row.partial == 1
    assert row.undiscounted[0].n == 3 and row.undiscounted[0].mean == (50 + 52 + 1000) / 3
    assert row.undiscounted[-1].n == 2 and row.undiscounted[-1].mean == 201.0
    assert row.center.n == 2
    md, _ = write_table([row], tmp_path / "t.md", tmp_path / "t.csv")
    assert "201.0 ± 1.0 (n=2)" in md.read_text()


def test_one_seed_shows_its_value_without_a_spread(tmp_path):
    """One seed has no standard error: the table gives its value alone, not '± 0'."""
    rows = build_rows([run("ars", 0, 100, lambda e: e + 0.5)])
    assert np.isnan(rows[0].undiscounted[-1].sem)
    md, _ = write_table(rows, tmp_path / "t.md", tmp_path / "t.csv")
    assert "100.5 |" in md.read_text() and "±" not in md.read_text()


def test_rows_keep_apart_what_was_measured_and_seeds_give_every_runs_values(tmp_path):
    from bps.report.table import write_seeds

    def run(seed, measured, best):
        rows = [{"episodes": 50, "best_return": best / 2, "best_objective": best / 200,
                 "center_return": 0.0},
                {"episodes": 100, "best_return": best, "best_objective": best / 100,
                 "center_return": 0.0}]
        return RunData(Path("."), "abs", "ant", seed, 100, rows, True, (), measured)

    runs = [run(0, "centers", 10.0), run(1, "centers", 30.0), run(0, "screened", 50.0)]
    rows = {r.measured: r for r in build_rows(runs)}
    assert rows["centers"].undiscounted[-1].mean == 20.0 and rows["centers"].seeds == 2
    assert rows["screened"].undiscounted[-1].mean == 50.0 and rows["screened"].seeds == 1
    lines = write_seeds(runs, tmp_path / "s.csv").read_text().splitlines()
    assert lines[0].startswith("method,task,measured,seed,budget,finished,episodes,best_return_0.25")
    # before its first record (25 of 100 episodes) a run has no value yet
    assert lines[1:] == ["abs,ant,centers,0,100,1,100,nan,5.0,10.0,nan,0.05,0.1",
                         "abs,ant,centers,1,100,1,100,nan,15.0,30.0,nan,0.15,0.3",
                         "abs,ant,screened,0,100,1,100,nan,25.0,50.0,nan,0.25,0.5"]


def test_the_centers_only_measurement_of_a_run_equals_a_centers_run(tmp_path):
    """Two runs of one seed, one measuring every candidate and one only the centers: the
    report's centers-only rows of the first are the second's records."""
    import dataclasses

    from bps.report.curves import find_runs
    from bps.report.table import centers_only, with_centers_only
    from bps.run.runner import Runner
    from tests.run.tiny import tiny_config

    for schedule in ("all", "centers"):
        config = tiny_config("mpd", tmp_path / schedule, episodes=40)
        Runner(config.replace(run=dataclasses.replace(config.run,
                                                      eval_candidates=schedule))).run()
    full, centers = (next(r for r in find_runs([tmp_path]) if r.measured == m)
                     for m in ("all", "centers"))
    derived = centers_only(full)
    assert derived.measured == "centers"
    for key in ("best_return", "best_objective"):
        assert [r[key] for r in derived.rows] == [r[key] for r in centers.rows]
    # the queries did raise the full measurement somewhere, so the check is not vacuous
    assert any(a["best_objective"] > b["best_objective"] for a, b in zip(full.rows, centers.rows,
                                                                         strict=True))
    assert len(with_centers_only([full, centers])) == 3


def test_curves_use_the_measurement_of_the_tasks_preset():
    from bps.report.table import as_task_measures

    rows = [{"episodes": 10, "best_return": 9.0, "best_objective": 0.9, "center_return": 5.0,
             "center_objective": 0.5}]
    pendulum = RunData(Path("."), "abs", "inverted-pendulum", 0, 10, rows, True)  # screened
    walker = RunData(Path("."), "abs", "walker2d", 0, 10, rows, True)
    custom = RunData(Path("."), "abs", "Pendulum-v1", 0, 10, rows, True)
    shown = as_task_measures(pendulum)
    assert shown.measured == "centers" and shown.rows[0]["best_return"] == 5.0
    assert as_task_measures(walker) is walker  # Walker2d's preset measures screened
    assert as_task_measures(custom) is custom
