"""benchmarks/step_counterfactual.py --summary: paired differences per step, and the capped
steps against half of themselves."""

import json

from tests.benchmarks import script

step_counterfactual = script("step_counterfactual")


def test_the_summary_pairs_each_step_and_compares_capped_steps_with_their_halves(tmp_path, capsys):
    def row(i, critic, flat, actual, half, capped):
        arm = {"noise": 0.1, "step": 0.2}
        return {"seed": 0, "iteration": i, "held_out_r2": None, "capped": capped,
                "actual": arm, "critic": arm, "flat": arm, "cosine_critic_flat": 1.0,
                "J": {"center": 0.5, "actual": actual, "critic": critic, "flat": flat,
                      "half": half}}

    rows = [row(0, 0.6, 0.5, 0.6, 0.7, 1.0), row(1, 0.4, 0.5, 0.4, 0.5, 1.0),
            row(2, 0.5, 0.5, 0.5, 0.9, 0.0)]  # uncapped: its half is not counted
    path = tmp_path / "run.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    step_counterfactual.summarize([path])
    out = capsys.readouterr().out
    # J(actual) − J(half) on the capped steps: −0.1 and −0.1
    assert "J(run's step) − J(half of it) = -0.1000 ± 0.0000 over 2 capped steps" in out
    assert "better in 0%, worse in 100%" in out
    # J(critic) − J(flat): +0.1, −0.1, 0 → mean 0 over 3 steps
    assert "J(critic) − J(flat) = +0.0000" in out and "over 3 steps" in out
