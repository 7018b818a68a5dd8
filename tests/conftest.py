"""Shared test settings."""

from tests.run.finished import finished_mlp_run, finished_run  # noqa: F401  (fixtures for every test folder)
