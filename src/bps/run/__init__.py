"""Running methods: the loop, checkpoints and metrics."""

from bps.run.runner import RunInterrupted, Runner, RunState, resume, run

__all__ = ["RunInterrupted", "RunState", "Runner", "resume", "run"]
