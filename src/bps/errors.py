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


class EnvironmentContractError(RolloutError):
    """An environment returned what Gymnasium's API and its own declared spaces rule out: an
    observation of another shape or type than its observation space, a reward that is not a
    number. Replaying the episode gives the same error: it is a bug of the environment."""


class ObservationScaleError(RolloutError):
    """Observations too large in magnitude for one of BPS's own components (the observation
    normalizer's spread, the critics' float32 storage) to hold."""


class NumericalError(BPSError):
    """Linear algebra failed even after the jitter retries."""


class CheckpointError(BPSError):
    """A run folder or checkpoint that cannot be used as asked."""


class WriteError(CheckpointError):
    """A file could not be written: the disk is full, the quota is reached, the disk is
    read-only. The message names the file."""


class RunFileError(CheckpointError):
    """A file of a run folder that BPS does not open: a link, a FIFO, a device, or too large."""


class UntrustedEntryPointError(EnvironmentSpecError):
    """A run folder names an environment entry point (`module:attr`) the user did not allow."""
