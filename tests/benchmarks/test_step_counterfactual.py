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


def test_the_offset_arms_are_the_prior_means_the_same_window_gives_with_and_without_it(tmp_path):
    """offset_arms of a run with a fitted offset: "anchored" = what ABS's own validation computes
    on the same window with `--abs.mean-offset none` (weights, gate and all), m_θ(θ) = Ĵ(θ);
    "flat_offset" = the flat mean through the window's mean score; a run without the offset
    gets no such arms."""
    import dataclasses

    import numpy as np

    from bps.run import Runner
    from bps.run.checkpoint import load_checkpoint
    from tests.run.tiny import tiny_config

    config = tiny_config("abs", tmp_path / "r", episodes=30)
    Runner(config.replace(abs=dataclasses.replace(
        config.abs, aggregation="stacked", mean_offset="fitted"))).run()
    m = load_checkpoint(tmp_path / "r").method
    for gate_r2 in (-np.inf, np.inf):  # the gate open, then closed
        m.config = m.config.replace(abs=dataclasses.replace(
            m.config.abs, mean_offset="fitted", weight_gate="held-out", gate_r2=gate_r2))
        m._validate()
        arms = step_counterfactual.offset_arms(m)
        m.config = m.config.replace(abs=dataclasses.replace(m.config.abs, mean_offset="none"))
        m._validate()
        assert m.offset == 0.0 and step_counterfactual.offset_arms(m) == {}
        np.testing.assert_array_equal(arms["anchored"].w.numpy(), m.mean.w.numpy())
        assert m.weights.any() == (gate_r2 < 0)
        assert arms["anchored"].offset == 0.0
        np.testing.assert_allclose(arms["anchored"](m.theta[None]), [m.center_return],
                                   atol=1e-12)
        # the flat mean with the offset passes through the window's mean score
        flat = arms["flat_offset"]
        assert not flat.w.any()
        window = np.array(m.y[-m.config.bo.window:])
        np.testing.assert_allclose(flat(m.theta[None]), [window.mean()], atol=1e-12)


def test_the_summary_compares_the_offset_with_the_anchor_where_both_were_logged(tmp_path, capsys):
    def row(i, critic, anchored, flat, flat_offset):
        arm = {"noise": 0.1, "outputscale": 0.2, "step": 0.2, "capped": 1.0}
        return {"seed": 0, "iteration": i, "held_out_r2": None, "capped": 1.0,
                "actual": arm, "critic": arm, "flat": arm, "cosine_critic_flat": 1.0,
                "anchored": {**arm, "outputscale": 0.4, "step": 0.1, "capped": 0.0},
                "flat_offset": arm, "cosine_critic_anchored": 0.5,
                "J": {"center": 0.5, "actual": critic, "critic": critic, "flat": flat,
                      "half": critic, "anchored": anchored, "flat_offset": flat_offset}}

    path = tmp_path / "run.jsonl"
    path.write_text("".join(json.dumps(row(i, 0.5, 0.6 + i / 10, 0.5, 0.45 + i / 10)) + "\n"
                            for i in range(2)))
    step_counterfactual.summarize([path])
    out = capsys.readouterr().out
    # J(offset) − J(anchored) = −0.1, −0.2; flat: −0.05, +0.05; the offset's fit has half
    # the anchored output scale and twice its step, capped in both steps against none
    assert "| run | 0 | 2 | -0.1500 ± 0.0500 | +0.0000 ± 0.0500 | 0.50 | 1.00 | 2.00 | 0.500 | " \
           "100% / 0% |" in out
    assert "J(offset) − J(anchored) = -0.1500 ± 0.0500 over 2 steps" in out


def test_bps_run_options_go_over_the_preset_and_the_run_keeps_one_worker():
    step_counterfactual = script("step_counterfactual")
    config = step_counterfactual.run_config("abs-critic-v6", "hopper", 3, 600,
                                            ["--bo.queries", "4", "--bo.window", "15"])
    assert (config.bo.queries, config.bo.window) == (4, 15)
    assert (config.run.seed, config.run.episodes, config.run.workers) == (3, 600, 1)
    assert config.abs.mean_offset == "fitted"  # the preset's own options stay
    assert step_counterfactual.run_config("abs", "hopper", 0, 600).bo.queries == 16
