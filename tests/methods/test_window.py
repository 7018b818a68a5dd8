"""The window holds the newest points, oldest first, and gives the GP and the critics their data."""

import numpy as np
import pytest

from bps.errors import CheckpointError
from bps.methods.window import Point, Window, checked_point


def test_the_window_keeps_the_newest_points_and_their_data():
    window = Window(3)
    rng = np.random.default_rng(0)
    points = [Point(rng.standard_normal(2), float(i), None if i % 2 else 0.1 * (i + 1))
              for i in range(5)]
    for p in points:
        window.add(p)
    assert len(window) == 3 and window.points == points[2:] and window.last is points[4]
    np.testing.assert_array_equal(window.X, np.array([p.theta for p in points[2:]]))
    np.testing.assert_array_equal(window.y, [2.0, 3.0, 4.0])
    assert window.noise_std(floor=9.0) == pytest.approx((0.3 + 0.5) / 2)  # points 2 and 4
    window.add(Point(np.zeros(2), 5.0, None))
    window.add(Point(np.zeros(2), 6.0, None))
    assert window.noise_std(floor=9.0) == pytest.approx(0.5)  # point 4 alone
    assert Window(3).noise_std(floor=9.0) == 9.0  # no center yet: the floor


def test_a_restored_point_of_another_kind_or_shape_is_refused():
    point = Point(np.zeros(2), 1.0, 0.5)
    assert checked_point(point, Point, 2, "p") is point
    for bad, message in [(point, r"p.theta is a float64 array of shape \(2,\), expected"),
                         (Point(np.zeros(3), 1, None), "p.objective is a int, expected float"),
                         (Point(np.zeros(3), 1.0, "x"), "p.noise is a str, expected float"),
                         ((np.zeros(3), 1.0, None), "p is a tuple, expected a Point")]:
        with pytest.raises(CheckpointError, match=message):
            checked_point(bad, Point, 3, "p")
