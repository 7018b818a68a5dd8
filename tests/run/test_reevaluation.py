"""Which candidates are re-evaluated, and that the schedule never touches learning."""

import dataclasses
import math

import numpy as np

from bps.run import Runner
from bps.run.records import read_metrics
from bps.run.reevaluation import Estimate, select_candidates
from tests.run.tiny import tiny_config

ESTIMATES = [Estimate(100.0, 0.50), Estimate(80.0, 0.30), Estimate(60.0, 0.58), Estimate(74.0, 0.1)]


def test_all_and_centers_schedules():
    assert select_candidates("all", ESTIMATES, 90.0, 0.6, 0.25) == [0, 1, 2, 3]
    assert select_candidates("centers", ESTIMATES, 90.0, 0.6, 0.25) == []


def test_promising_keeps_what_is_within_the_margin_of_either_best():
    # best return 100 → floor 75; best objective 0.6 → floor 0.45 (margin 0.25)
    assert select_candidates("promising", ESTIMATES, 100.0, 0.6, 0.25) == [0, 1, 2]
    # a negative best: the floor lies below it by the same fraction of its size
    negative = [Estimate(-12.0, -0.2), Estimate(-13.0, -0.9)]
    assert select_candidates("promising", negative, -10.0, -0.5, 0.25) == [0]
    assert select_candidates("promising", ESTIMATES, 100.0, 0.6, 0.0) == [0]  # ties kept
    # nothing measured yet: the iteration's own best estimates (100, 0.58) stand in
    assert select_candidates("promising", ESTIMATES, -math.inf, -math.inf, 0.25) == [0, 1, 2]


def test_a_cheaper_schedule_changes_no_learning(tmp_path):
    base = tiny_config("mpd", tmp_path / "all", workers=2)
    base = base.replace(run=dataclasses.replace(base.run, eval_candidates="all"))
    all_ = Runner(base).run()
    cheap = Runner(base.replace(run=dataclasses.replace(base.run, out=tmp_path / "p",
                                                        eval_candidates="promising"))).run()
    np.testing.assert_array_equal(all_.method.theta, cheap.method.theta)
    a, p = read_metrics(tmp_path / "all"), read_metrics(tmp_path / "p")
    learning = ("gp/lengthscale_mean", "gp/noise", "ascent/probability", "episodes")
    assert [[r[k] for k in learning] for r in a] == [[r[k] for k in learning] for r in p]
    assert [r["center_return"] for r in a] == [r["center_return"] for r in p]  # same seeds
    assert all(rp["best_return"] <= ra["best_return"] for ra, rp in zip(a, p, strict=True))
    assert p[-1]["eval_episodes"] < a[-1]["eval_episodes"]
