"""The shared standard error: scipy's for two or more values, NaN for one."""

import numpy as np
import pytest
from scipy import stats

from bps.report.stats import standard_error


@pytest.mark.parametrize("values", [[1.0, 2.0], [0.3, -1.2, 4.0, 2.5, 2.5]])
def test_standard_error_is_scipys(values):
    assert standard_error(values) == pytest.approx(stats.sem(values))
    assert standard_error(np.array(values)) == pytest.approx(stats.sem(values))


@pytest.mark.parametrize("values", [[], [0.7]])
def test_fewer_than_two_values_have_no_standard_error(values):
    assert np.isnan(standard_error(values))
