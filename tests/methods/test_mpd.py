"""MPD's walk (ALGORITHM §5): x ← x + step·v*/‖v*‖ on the fixed GP while P(x) > threshold."""

from types import SimpleNamespace

import numpy as np
import pytest

from bps.methods.mpd import mpd_walk
from tests.methods import oracle


class ConeGP:
    """A stand-in GP whose ascent direction is always (3, 4) (unit: (0.6, 0.8)) and whose
    ascent probability falls by 0.1 per 0.01 walked from the origin: P(x) = 0.9 − 10‖x‖."""

    def ascent(self, x):
        return SimpleNamespace(direction=np.array([3.0, 4.0]),
                               probability=0.9 - 10 * float(np.linalg.norm(x)))


def test_walk_steps_while_the_probability_exceeds_the_threshold():
    # P = 0.9, 0.8, 0.7 at 0, 1, 2 steps: step; 0.6 after 3 steps: stop
    x, metrics = mpd_walk(ConeGP(), np.zeros(2), 0.01, 0.65, 1000)
    np.testing.assert_allclose(x, 3 * 0.01 * np.array([0.6, 0.8]))
    assert metrics["ascent/walk_steps"] == 3
    assert metrics["ascent/probability"] == pytest.approx(0.9)
    assert metrics["ascent/final_probability"] == pytest.approx(0.6)


def test_walk_stops_at_max_steps_and_never_below_the_start():
    x, metrics = mpd_walk(ConeGP(), np.zeros(2), 0.01, 0.65, 2)
    np.testing.assert_allclose(x, 2 * 0.01 * np.array([0.6, 0.8]))
    assert (metrics["ascent/walk_steps"], metrics["ascent/final_probability"]) == (2, pytest.approx(0.7))
    start = np.array([0.0, 0.03])  # P = 0.6 already: the center stays where it is
    x, metrics = mpd_walk(ConeGP(), start, 0.01, 0.65, 1000)
    np.testing.assert_array_equal(x, start)
    assert metrics["ascent/walk_steps"] == 0


def test_walk_on_a_real_gp_matches_an_independent_walk():
    x = np.zeros(2)
    path = []
    v, p = oracle.ascent(x)
    first = p
    while len(path) < 1000 and p > 0.65:
        x = x + 0.01 * v / np.linalg.norm(v)
        path.append(x)
        v, p = oracle.ascent(x)
    assert 3 <= len(path) <= 20  # a walk of several steps that ends on its own
    walked, metrics = mpd_walk(oracle.small_gp(), np.zeros(2), 0.01, 0.65, 1000)
    np.testing.assert_allclose(walked, path[-1], rtol=1e-8)
    assert metrics["ascent/walk_steps"] == len(path)
    assert metrics["ascent/probability"] == pytest.approx(first, rel=1e-8)
    assert metrics["ascent/final_probability"] == pytest.approx(p, rel=1e-8)
