"""Shared by the benchmarks that replay a run's own problems: run a method with one function
wrapped, and keep what each call received."""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

import bps


def record_calls(module: ModuleType, name: str, keep: Callable[..., Any], method: str, task: str,
                 episodes: int) -> list[Any]:
    """Run `method` on `task` for `episodes` (one worker) with `module.name` wrapped; returns
    `keep(*args, **kwargs)` of every call, in order."""
    original, calls = getattr(module, name), []

    def spy(*args: Any, **kwargs: Any) -> Any:
        calls.append(keep(*args, **kwargs))
        return original(*args, **kwargs)

    setattr(module, name, spy)
    try:
        with tempfile.TemporaryDirectory() as out:
            bps.run(bps.make_config(method, task, episodes=episodes, workers=1,
                                    out=Path(out) / "run"))
    finally:
        setattr(module, name, original)
    return calls
