"""One tiny finished ARS run, shared by the tests that read run folders."""

import pytest

from bps.run.runner import Runner
from tests.run.tiny import tiny_config


@pytest.fixture(scope="session")
def finished_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("finished") / "ars"
    Runner(tiny_config("ars", folder, episodes=24)).run()
    return folder
