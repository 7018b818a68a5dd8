"""bps show: a run folder's method, task, budget, best return, time split and files."""

import pytest

from bps.cli import main
from bps.run.records import read_metrics
from bps.run.summary import describe, summarize_run


def test_the_summary_adds_up_the_metrics(finished_run):
    rows = read_metrics(finished_run)
    s = summarize_run(finished_run)
    assert (s.method, s.task, s.status, s.budget) == ("ars", "inverted-pendulum", "finished", 24)
    assert (s.episodes, s.iterations) == (rows[-1]["episodes"], len(rows))
    assert s.best_return == max(r["best_return"] for r in rows)
    assert s.seconds["total"] == pytest.approx(sum(r["time/total"] for r in rows))
    # the parts of every record add up to its total, so their sums add up to the sum of totals
    assert sum(v for k, v in s.seconds.items() if k != "total") == pytest.approx(s.seconds["total"])
    names = [name for name, _ in s.files]
    assert {"config.json", "metrics.jsonl", "best_policy.npz", "final_policy.npz"} <= set(names)
    assert ".lock" not in names


def test_bps_show_prints_it(finished_run, capsys):
    assert main(["show", str(finished_run)]) == 0
    out = capsys.readouterr().out
    rows = read_metrics(finished_run)
    assert "ars on inverted-pendulum" in out and "finished" in out
    assert f"{rows[-1]['episodes']} of 24 learning episodes" in out
    assert f"return {rows[-1]['best_return']:.1f}" in out and "simulation" in out


def test_bps_show_of_a_folder_that_is_not_a_run(tmp_path, capsys):
    assert main(["show", str(tmp_path)]) == 1
    assert "not a readable BPS run folder" in capsys.readouterr().err


def test_a_damaged_metrics_line_is_a_problem_of_the_summary(finished_run, tmp_path):
    import shutil

    folder = tmp_path / "copy"
    shutil.copytree(finished_run, folder)
    with (folder / "metrics.jsonl").open("a") as f:
        f.write('{"iteration": 9, "epis')  # cut by a crash
    s = summarize_run(folder)
    assert s.iterations == len(read_metrics(finished_run))
    (problem,) = s.problems
    assert problem.startswith(f"{folder / 'metrics.jsonl'} line {s.iterations + 1} is not a JSON "
                              "object (Unterminated string")
    assert "  problem     " + problem in describe(s)


def test_late_median_skips_early_iterations_missing_and_non_finite_values():
    from bps.run.records import late_median

    rows = [{"iteration": 0, "x": 100.0}, {"iteration": 2, "x": -100.0}, {"iteration": 3, "x": 1.0},
            {"iteration": 4}, {"iteration": 5, "x": float("nan")}, {"iteration": 6, "x": 3.0},
            {"iteration": 7, "x": 2.5}]
    assert late_median(rows, "x") == 2.5
    assert late_median(rows, "x", first=0) == 2.5  # 100, −100, 1, 3, 2.5
    assert late_median(rows, "y") != late_median(rows, "y")  # NaN: nothing logged
