"""Pairwise comparisons: the default first, finished runs measured alike, both tests."""

from pathlib import Path

import numpy as np
from scipy import stats

from bps.report.comparisons import comparisons, write_comparisons
from bps.report.curves import RunData


def run(method, seed, final, finished=True, measured="centers", task="hopper"):
    rows = [{"episodes": e, "best_return": final * e / 100, "best_objective": final * e / 1e4}
            for e in (50, 100)]
    return RunData(Path("."), method, task, seed, 100, rows, finished, measured=measured)


ABS = [310.0, 290.0, 330.0, 305.0]
MPD = [250.0, 270.0, 240.0, 260.0, 265.0]


def test_each_pair_is_compared_at_the_budget_with_the_default_first():
    runs = [run("mpd", s, v) for s, v in enumerate(MPD)] + [run("abs", s, v)
                                                           for s, v in enumerate(ABS)]
    runs += [run("ars", 0, 999.0), run("mpd", 9, 999.0, finished=False),
             run("abs", 9, 1.0, measured="screened")]
    found = {(c.first, c.second, c.metric): c for c in comparisons(runs)}
    assert set(found) == {("abs", "mpd", "best_return"), ("abs", "mpd", "best_objective")}
    c = found[("abs", "mpd", "best_return")]
    assert c.first_values == tuple(ABS) and c.second_values == tuple(MPD)
    assert c.difference == np.mean(ABS) - np.mean(MPD)
    expected = stats.ttest_ind(ABS, MPD, equal_var=False)
    np.testing.assert_allclose(c.welch, (expected.statistic, expected.pvalue))
    # all 126 splits of the 9 seeds: the observed one is the most extreme in its direction
    assert c.permutation == 2 / 126
    assert found[("abs", "mpd", "best_objective")].first_values == tuple(v / 100 for v in ABS)


def test_the_table_names_every_pair_and_nothing_is_written_without_a_pair(tmp_path):
    runs = [run("mpd", s, v) for s, v in enumerate(MPD)] + [run("abs", s, v)
                                                           for s, v in enumerate(ABS)]
    text = write_comparisons(runs, tmp_path / "c.md").read_text()
    assert "| hopper | centers | best return | abs | mpd | 4, 5 | 308.8 | 257.0 | +51.8 |" in text
    assert write_comparisons([run("abs", 0, 1.0), run("mpd", 0, 2.0)], tmp_path / "n.md") is None
