"""benchmarks/r2_decomposition.py: the window R² taken apart along each policy's own episodes."""

import pytest

from tests.benchmarks import script
from tests.run.tiny import tiny_config

r2_decomposition = script("r2_decomposition")


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    from bps.run import Runner

    out = tmp_path_factory.mktemp("abs")
    Runner(tiny_config("abs", out, episodes=40)).run()  # InvertedPendulum: falls and time limits
    return out / "checkpoint.pkl"


def test_the_telescoped_parts_add_up_to_each_critics_prediction(checkpoint):
    m = r2_decomposition.load(checkpoint)
    row = r2_decomposition.decompose(m)
    # the episodes found in the buffer are the window's: the played actions are the policies'
    # own, and their discounted scaled rewards are the measured scores
    assert row["action_gap"] < 1e-5
    assert row["G_minus_y"] < 1e-6
    # ŷ − Ĵ(θ) = G − V(s_0) + tail + Σ γ^t ε_t, critic by critic, to float32 rounding
    assert row["identity_error"] < 1e-4
    # "as run" is the R² the run logged for its critics and their aggregate
    from bps.run.records import read_metrics

    logged = read_metrics(checkpoint.parent)[-1]
    assert row["r2_median"]["as run"] == pytest.approx(logged["critics/r2_median"], abs=1e-9)
    assert row["r2_aggregate"]["as run"] == pytest.approx(logged["critics/r2_aggregate"], abs=1e-9)


def test_a_critic_without_bellman_residuals_is_scored_by_its_anchor_alone(checkpoint):
    row = r2_decomposition.decompose(r2_decomposition.load(checkpoint))
    # with Σ γ^t ε_t removed and its own offset fitted, what is left of y − ŷ is the spread of
    # V(s_0) (and of the tail) over the window, so R² = 1 − that spread
    assert row["r2_median"]["residuals off, own offset"] > 0.5
    assert all(s >= 0 for s in row["spread"]["residual"])
