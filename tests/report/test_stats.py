"""The shared standard error: scipy's for two or more values, NaN for one; and its formatting."""

import numpy as np
import pytest
from scipy import stats

from bps.report.stats import mean_and_error, standard_error


@pytest.mark.parametrize("values", [[1.0, 2.0], [0.3, -1.2, 4.0, 2.5, 2.5]])
def test_standard_error_is_scipys(values):
    assert standard_error(values) == pytest.approx(stats.sem(values))
    assert standard_error(np.array(values)) == pytest.approx(stats.sem(values))


@pytest.mark.parametrize("values", [[], [0.7]])
def test_fewer_than_two_values_have_no_standard_error(values):
    assert np.isnan(standard_error(values))


def test_mean_and_error_shows_the_spread_only_where_there_is_one():
    assert mean_and_error([0.5, 0.7]) == f"0.600 ± {stats.sem([0.5, 0.7]):.3f}"
    assert mean_and_error([0.25], digits=2) == "0.25"
    assert mean_and_error(np.array([-0.01, 0.03]), digits=4, signed=True) == \
        f"+0.0100 ± {stats.sem([-0.01, 0.03]):.4f}"
    assert mean_and_error([]) == "–"
