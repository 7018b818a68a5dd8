"""benchmarks/acceptance.py: medians over iterations ≥ 3 only, and the pooled learning cost."""

import math

from tests.benchmarks import script

acceptance = script("acceptance")


def test_medians_skip_the_first_iterations_and_the_cost_pools_the_seconds():
    rows = [{"iteration": i, "critics/r2_aggregate": r2, "critics/r2_best": r2 - 0.1,
             "time/total": total, "time/evaluation": evaluation, "time/simulation": 1.0}
            for i, (r2, total, evaluation) in enumerate(
                [(-9.0, 30.0, 0.0), (-9.0, 2.0, 0.0), (-9.0, 2.0, 0.0),
                 (0.2, 4.0, 1.0), (0.6, 5.0, 2.0), (0.7, 6.0, 0.0)])]
    rows[4]["critics/r2_aggregate_held_out"] = 0.3
    rows[5]["critics/r2_aggregate_held_out"] = float("nan")  # a window too small to hold out
    s = acceptance.summary(rows)
    assert s["critics/r2_aggregate"] == 0.6 and math.isclose(s["critics/r2_best"], 0.5)
    assert s["critics/r2_aggregate_held_out"] == 0.3
    # pooled, not a mean of per-iteration ratios: (49 − 3) / 6
    assert math.isclose(s["cost"], 46 / 6) and s["iterations"] == 3
    assert math.isnan(acceptance.summary(rows[:3])["critics/r2_best"])


def test_a_folder_without_metrics_is_named_in_a_short_error(tmp_path):
    import subprocess
    import sys

    result = subprocess.run([sys.executable, acceptance.__file__, str(tmp_path / "typo")],
                            capture_output=True, text=True)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "no metrics.jsonl in" in result.stderr and "typo" in result.stderr


def test_episodes_keeps_the_iterations_that_ended_within_the_budget():
    rows = [{"iteration": i, "episodes": e} for i, e in enumerate([40, 120, 399, 400, 401])]
    assert [r["iteration"] for r in acceptance.within(rows, 400)] == [0, 1, 2, 3]
    assert acceptance.within(rows, None) == rows


def test_fit_summary_counts_the_open_gate_on_scored_iterations_and_the_capped_steps():
    rows = [{"iteration": i, "critics/gated": g, "gp/noise": n, "gp/outputscale": 10 * n,
             "step/capped": c, "best_objective": 0.1 * i}
            for i, (g, n, c) in enumerate([(1.0, 9.0, 1.0), (1.0, 0.1, 0.0), (0.0, 0.3, 1.0),
                                           (1.0, 0.2, 1.0), (0.0, 0.4, 0.0), (0.0, 0.5, 0.0)])]
    f = acceptance.fit_summary(rows)
    assert math.isclose(f["open"], 2 / 3)  # iterations 3, 4, 5
    assert math.isclose(f["noise"], 0.3) and math.isclose(f["outputscale"], 3.0)  # iteration 0 left out
    assert math.isclose(f["capped"], 2 / 5) and math.isclose(f["best"], 0.5)
