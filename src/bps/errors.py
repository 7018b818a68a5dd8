"""The errors BPS raises on purpose.

Every message says what was expected, what arrived, and how to fix it, so that
the CLI can print it as one paragraph instead of a traceback.
"""

from __future__ import annotations


class BPSError(Exception):
    """Base class of every error BPS raises deliberately."""


class ConfigError(BPSError, ValueError):
    """Inconsistent or invalid options; the message names the fields."""


class EnvironmentSpecError(BPSError):
    """A task that BPS cannot run: unknown id, unsupported spaces, bad options."""


class RolloutError(BPSError):
    """An episode produced something unusable (NaN observation or reward)."""


class NumericalError(BPSError):
    """Linear algebra failed even after the jitter retries."""


class CheckpointError(BPSError):
    """A run folder or checkpoint that cannot be used as asked."""


class RunFileError(CheckpointError):
    """A file of a run folder that BPS does not open: a link, a FIFO, a device, or too large."""


class UntrustedEntryPointError(EnvironmentSpecError):
    """A run folder names an environment entry point (`module:attr`) the user did not allow."""
