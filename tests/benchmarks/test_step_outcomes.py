"""benchmarks/step_outcomes.py: each step is paired with the next center's change, by its kind."""

import pytest

from tests.benchmarks import script

step_outcomes = script("step_outcomes")


def test_steps_pair_with_the_next_centers_change_and_a_gap_or_the_last_step_pairs_with_nothing():
    def row(i, objective, capped=None):
        r = {"iteration": i, "center_objective": objective}
        return r if capped is None else {**r, "step/capped": float(capped)}

    rows = [row(0, 0.30, True), row(1, 0.05, False), row(2, 0.15, True),  # iteration 3 is missing
            row(4, 0.40, False), row(5, 0.50, True), row(6, 0.20)]       # 6 logged no step
    moves = step_outcomes.center_moves(rows)
    assert moves["capped"] == pytest.approx([-0.25, -0.30])
    assert moves["uncapped"] == pytest.approx([0.10, 0.10])
    assert step_outcomes.summary(moves["capped"], 0.2).endswith("after 100%")
    assert step_outcomes.summary(moves["uncapped"], 0.2).startswith("2 steps, +0.1000 ± 0.0000")
    assert step_outcomes.summary([], 0.2) == "0 steps"


def test_steps_split_by_the_gate_and_a_run_without_the_gate_gives_no_steps():
    rows = [{"iteration": i, "center_objective": y, "step/capped": 0.0, "critics/gated": g}
            for i, (y, g) in enumerate([(0.4, 1.0), (0.5, 0.0), (0.9, 1.0), (0.7, 1.0)])]
    moves = step_outcomes.center_moves(rows, by="gate")
    assert moves["gated"] == pytest.approx([0.1, -0.2]) and moves["weighed"] == pytest.approx([0.4])
    ungated = [{k: v for k, v in r.items() if k != "critics/gated"} for r in rows]
    assert step_outcomes.center_moves(ungated, by="gate") == {"gated": [], "weighed": []}
