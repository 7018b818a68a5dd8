"""benchmarks/r2_over_run.py: logged medians per bin of episodes, beside the checkpoints' ceiling."""

import json

from tests.benchmarks import script

r2_over_run = script("r2_over_run")


def test_bins_hold_their_upper_end_and_skip_the_first_iterations():
    rows = [{"iteration": i, "episodes": e, "critics/r2_aggregate": v}
            for i, (e, v) in enumerate([(50, -9.0), (100, -9.0), (150, -9.0), (200, 0.1),
                                        (250, 0.3), (400, float("nan")), (500, 0.5),
                                        (501, -0.2), (1000, 0.0)])]
    # iterations 0–2 are not scored; 500 closes the first bin, 501 opens the second
    assert r2_over_run.logged_bins(rows, "critics/r2_aggregate", 500) == {0: 0.3, 1: -0.1}
    assert r2_over_run.bin_of(5000, 500) == 9 and r2_over_run.bin_of(0, 500) == 0


def test_the_table_puts_each_checkpoint_in_its_bin_and_prefers_the_ceiling_as_played(tmp_path):
    run = tmp_path / "abs-hopper-s0"
    run.mkdir()
    rows = [{"iteration": 3 + i, "episodes": 250 * (i + 1), "critics/r2_aggregate": 0.1 * i,
             "critics/r2_aggregate_held_out": -0.1} for i in range(4)]
    (run / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    ceiling = [{"episodes": 1000, "r2_J_known_corrected": 0.9, "r2_J_known_as_played": 0.6,
                "r2_J_known_as_played_corrected": 0.7},
               {"episodes": 300, "r2_J_known_corrected": 0.8}]  # no normalizer: today's
    lines = r2_over_run.table(run, ceiling, 500).splitlines()
    assert lines[-2] == "| 0–500 | 0.050 | -0.100 | 300: 0.80 |"
    assert lines[-1] == "| 500–1000 | 0.250 | -0.100 | 1000: 0.70 |"
