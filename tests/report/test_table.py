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
    assert "ars,hopper,300,2,0,best_return_shared,0.333" in csv.read_text()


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
