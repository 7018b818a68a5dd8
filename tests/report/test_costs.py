"""The cost table: per-iteration means, learning/simulation ratios, iteration 0 left out."""

from pathlib import Path

import numpy as np

from bps.report.costs import iteration_costs, write_costs
from bps.report.curves import RunData


def rows(sim, gp, evaluation):
    out = [{"iteration": 0, "time/simulation": 99.0, "time/total": 999.0}]
    for i, (s, g, e) in enumerate(zip(sim, gp, evaluation, strict=True), start=1):
        out.append({"iteration": i, "time/simulation": s, "time/gp_fit": g,
                    "time/evaluation": e, "time/total": s + g + e})
    return out


def test_ratio_is_learning_over_simulation_without_the_re_evaluations():
    costs = iteration_costs(rows([1.0, 2.0], [9.0, 2.0], [5.0, 5.0]))
    np.testing.assert_allclose(costs["learning"], [10.0, 4.0])
    np.testing.assert_allclose(costs["ratio"], [10.0, 2.0])


def test_table_pools_seeds(tmp_path: Path):
    runs = [RunData(tmp_path, "abs", "hopper", 0, 100, rows([1.0, 2.0], [9.0, 2.0], [0.0, 0.0])),
            RunData(tmp_path, "abs", "hopper", 1, 100, rows([1.0], [1.0], [3.0]))]
    text = write_costs(runs, tmp_path / "costs.md").read_text()
    # means over 3 iterations: simulation 4/3, GP 12/3, learning 16/3; ratios 10, 2, 2
    line = next(line for line in text.splitlines() if line.startswith("| abs | hopper"))
    cells = [c.strip() for c in line.split("|")[1:-1]]
    assert cells[:5] == ["abs", "hopper", "2", "3", "1.33"]
    assert cells[7] == "4.00" and cells[12] == "5.33"  # cells[10]: training (deep RL), 0 here
    assert cells[13] == "2.0×" and cells[14] == "4.0×" and cells[15] == "1.00"


def test_no_table_without_timed_iterations(tmp_path: Path):
    assert write_costs([RunData(tmp_path, "ars", "swimmer", 0, 10, rows([], [], []))],
                       tmp_path / "costs.md") is None


def test_core_hours_to_fractions_of_the_tasks_best_return(tmp_path: Path):
    """Each seed's cost is read at the first iteration whose best so far reached the fraction
    of the best any finished run found (here 200), summed from the start and times the run's
    workers; the median is over the seeds that got there."""
    from bps.report.costs import reach_table

    def run(method, seed, best, seconds, workers=1, finished=True):
        rows = [{"iteration": i, "episodes": 10 * (i + 1), "best_return": b,
                 "time/total": s + 1.0, "time/evaluation": 1.0}
                for i, (b, s) in enumerate(zip(best, seconds, strict=True))]
        return RunData(tmp_path, method, "hopper", seed, 10 * len(best), rows, finished,
                       workers=workers)

    runs = [run("abs", 0, [50, 120, 200], [3600, 3600, 3600]),
            run("abs", 1, [160, 160, 170], [1800, 1800, 1800], workers=2),
            run("mpd", 0, [10, 20, 30], [360, 360, 360]),
            run("mpd", 1, [10, 500, 500], [360, 360, 360], finished=False)]  # not counted
    lines = reach_table(runs)
    abs_line = next(x for x in lines if x.startswith("| hopper | 200.0 | abs |"))
    cells = [c.strip() for c in abs_line.split("|")[1:-1]]
    # 50% (100): seed 0 at its 2nd iteration (2 h), seed 1 at its 1st (0.5 h x 2 workers = 1 h)
    assert cells[4:6] == ["1.500", "15"]
    # 75% (150): seed 0 at 3 h, seed 1 at 1 h; 90% (180): seed 0 only, at 3 h
    assert cells[6] == "2.000" and cells[8:10] == ["3.000 (1/2)", "30"]
    mpd_line = next(x for x in lines if x.startswith("| hopper | 200.0 | mpd |"))
    assert "– (0/1)" in mpd_line
