"""One tiny finished ARS run, shared by the tests that read run folders."""

import pytest

from bps.run.runner import Runner
from tests.run.tiny import tiny_config, with_hidden


@pytest.fixture(scope="session")
def finished_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("finished") / "ars"
    Runner(tiny_config("ars", folder, episodes=24)).run()
    return folder


@pytest.fixture(scope="session")
def finished_mlp_run(tmp_path_factory):
    """The same run with a hidden layer of 4 tanh units (--policy.hidden 4)."""
    folder = tmp_path_factory.mktemp("finished") / "ars-mlp"
    Runner(with_hidden(tiny_config("ars", folder, episodes=24), 4)).run()
    return folder
