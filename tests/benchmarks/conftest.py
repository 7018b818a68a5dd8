"""What several tests of the benchmark scripts share."""

import pytest

from tests.run.tiny import tiny_config


@pytest.fixture(scope="session")
def checkpoint(tmp_path_factory):
    """A finished tiny ABS run's checkpoint: InvertedPendulum, whose episodes end by falls and by
    time limits. The tests read it and must not change it."""
    from bps.run import Runner

    out = tmp_path_factory.mktemp("abs")
    Runner(tiny_config("abs", out, episodes=40)).run()
    return out / "checkpoint.zip"
