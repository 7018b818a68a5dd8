"""Shared test settings."""

from tests.run.finished import finished_run  # noqa: F401  (a fixture for every test folder)
