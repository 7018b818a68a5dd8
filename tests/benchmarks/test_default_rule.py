import json
from pathlib import Path

from tests.benchmarks import script

DATA = Path(__file__).parents[2] / "results" / "decisions" / "2026-12-25-default-abs.json"


def candidate(swimmer, hopper, departures, one=True):
    return {"swimmer": swimmer, "hopper": hopper, "departures": ["x"] * departures,
            "one_configuration": one}


def test_the_recorded_evidence_chooses_abs_gated():
    chosen, lines = script("default_rule").decide(json.loads(DATA.read_text()))
    assert chosen == "abs-gated"
    assert any("abs-critic-v8`: not a candidate" in line for line in lines)


def test_within_noise_the_fewer_departures_win_and_outside_noise_the_score():
    mpd = {"swimmer": [0.5] * 10, "hopper": [0.5] * 5}
    spread = [0.4, 0.6] * 5
    data = {"mpd": mpd, "candidates": {
        "many": candidate([v + 0.02 for v in spread], [0.5, 0.6, 0.4, 0.55, 0.45], 3),
        "few": candidate(spread, [0.5, 0.6, 0.4, 0.55, 0.45], 1),
        "per-task": candidate([2.0] * 10, [2.0] * 5, 0, one=False),
        "short": candidate([2.0] * 9, [2.0] * 5, 0)}}
    decide = script("default_rule").decide
    assert decide(data)[0] == "few"  # "many" scores higher, but by noise
    data["candidates"]["many"] = candidate([1.0] * 10, [1.0] * 5, 3)
    assert decide(data)[0] == "many"  # far above: the score decides
