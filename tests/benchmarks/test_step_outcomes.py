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
