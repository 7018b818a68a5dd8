"""Which candidates are re-evaluated, how the screen's error is bounded, and that the schedule
never touches learning."""

import dataclasses
import math

import numpy as np
import pytest
from scipy import stats

from bps.envs.rollout import Episode
from bps.run import Runner
from bps.run.records import read_metrics
from bps.run.reevaluation import (
    Estimate,
    Noise,
    could_reach,
    first_round,
    second_round,
)
from tests.run.tiny import tiny_config

ESTIMATES = [Estimate(100.0, 0.50), Estimate(80.0, 0.30), Estimate(60.0, 0.58), Estimate(74.0, 0.1)]
NOISE = Noise(5.0, 0.01)


def episode(ret: float, objective: float) -> Episode:
    return Episode(ret=ret, objective=objective, length=1, weights=np.ones(1), transitions=None)


def test_all_and_centers_schedules():
    best = (90.0, 0.6)
    assert first_round("all", ESTIMATES, best, NOISE, 2.0, 5) == [5, 5, 5, 5]
    assert first_round("centers", ESTIMATES, best, NOISE, 2.0, 5) == [0, 0, 0, 0]
    fresh = [[] for _ in ESTIMATES]
    assert second_round("all", ESTIMATES, fresh, best, NOISE, 2.0, 5) == [0, 0, 0, 0]
    assert second_round("centers", ESTIMATES, fresh, best, NOISE, 2.0, 5) == [0, 0, 0, 0]


def test_the_first_round_plays_one_episode_of_each_query_that_could_reach_either_best():
    # one learning episode: sd of the 5-episode mean = σ·√(1 + 1/5); return 100 + 2·5.48 ≥ 90,
    # 80 + 10.95 ≥ 90; objective 0.58 + 0.022 ≥ 0.6; 74 and 0.1 reach neither
    assert first_round("screened", ESTIMATES, (90.0, 0.6), NOISE, 2.0, 5) == [1, 1, 1, 0]
    # no best yet, or no spread to judge by: wait for the center, or play
    assert first_round("screened", ESTIMATES, (-math.inf, -math.inf), NOISE, 2.0, 5) == [0] * 4
    assert first_round("screened", ESTIMATES, (90.0, 0.6), None, 2.0, 5) == [1] * 4


def test_the_second_round_completes_what_one_fresh_episode_leaves_plausible():
    fresh = [[episode(70.0, 0.5)], [episode(95.0, 0.3)], [], [episode(0.0, 0.0)] * 5]
    # 0: (70 + 4·(100+70)/2)/5 = 82 and sd 4/5·5·√(1/4 + 1/2) = 3.46: 82 + 6.9 < 90 → dropped
    # 1: (95 + 4·87.5)/5 = 89 → plays the other 4; 2: no fresh episode, objective 0.58 → all 5;
    # 3: already complete
    assert second_round("screened", ESTIMATES, fresh, (90.0, 0.6), NOISE, 2.0, 5) == [0, 4, 5, 0]


def test_the_screen_keeps_the_chance_of_dropping_a_curve_mover_below_its_bound():
    """Monte Carlo: queries whose true mean lies near the best, normal episode noise of known
    σ. A query whose 5-episode fresh mean beats the best is dropped (in either round) with
    probability at most Φ(−z)."""
    rng = np.random.default_rng(0)
    sigma, best, z, full, m = 1.0, 0.0, 2.0, 5, 3
    noise = Noise(sigma, sigma)
    movers = dropped = 0
    for mu in rng.uniform(-3.0, 3.0, 20_000):
        learned = rng.normal(mu, sigma, m).mean()
        fresh_eps = rng.normal(mu, sigma, full)
        if fresh_eps.mean() <= best:
            continue
        movers += 1
        estimate = Estimate(learned, learned, m)
        if not could_reach(estimate, [], (best, best), noise, z, full):
            dropped += 1
            continue
        first = [episode(fresh_eps[0], fresh_eps[0])]
        if not could_reach(estimate, first, (best, best), noise, z, full):
            dropped += 1
    assert movers > 5000
    assert dropped / movers <= stats.norm.sf(z)


@pytest.mark.parametrize("method", ["mpd", "ars", "abs"])
def test_screening_changes_no_learning_and_never_lifts_the_curve(tmp_path, method):
    base = tiny_config(method, tmp_path / "all", workers=2)
    base = base.replace(run=dataclasses.replace(base.run, eval_candidates="all"))
    all_ = Runner(base).run()
    cheap = Runner(base.replace(run=dataclasses.replace(base.run, out=tmp_path / "s",
                                                        eval_candidates="screened"))).run()
    np.testing.assert_array_equal(all_.method.theta, cheap.method.theta)
    a, p = read_metrics(tmp_path / "all"), read_metrics(tmp_path / "s")
    timed = {"eval_episodes", "best_return", "best_objective", "eval/candidates", "eval/episodes"}
    learning = [[{k: v for k, v in r.items() if k not in timed and not k.startswith("time/")}
                 for r in rows] for rows in (a, p)]
    assert learning[0] == learning[1]  # center returns included: the same seeds
    for ra, rp in zip(a, p, strict=True):
        assert rp["best_return"] <= ra["best_return"]
        assert rp["best_objective"] <= ra["best_objective"]
    assert p[-1]["eval_episodes"] < a[-1]["eval_episodes"]
