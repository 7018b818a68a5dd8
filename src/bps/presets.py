"""The paper's tasks and hyperparameters (ALGORITHM.md §8) as Python objects."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from bps.config import ARSConfig, BOConfig, Config, EnvConfig, RunConfig
from bps.errors import EnvironmentSpecError


@dataclass(frozen=True)
class TaskPreset:
    """One row of the tables of ALGORITHM.md §8 (ABS/MPD and ARS settings of a task)."""

    env_id: str
    gamma: float
    reward_scale: float
    normalize: bool
    sigma: float
    queries: int
    window: int
    center_rollouts: int
    lengthscale_bounds: tuple[float, float]
    episodes: int
    abs_lr: float
    ars: ARSConfig
    v4_kwargs: tuple[tuple[str, Any], ...] = ()
    survival_bonus: float = 0.0
    """The original ARS paper subtracts this from every training reward."""
    ars_original: ARSConfig | None = None
    """The original ARS paper's settings where they differ from the ABS paper's."""


TASKS: dict[str, TaskPreset] = {
    "inverted-pendulum": TaskPreset(
        "InvertedPendulum-v5", 0.99, 100, False, 0.02, 6, 21, 2, (0.0025, 0.05), 1000, 0.005,
        ARSConfig("v1-t", 0.02, 0.02, 3, 2)),
    "swimmer": TaskPreset(
        "Swimmer-v5", 0.995, 65, False, 0.01, 12, 39, 3, (0.0025, 0.05), 1000, 0.005,
        ARSConfig("v1", 0.02, 0.01, 1, 1)),
    "hopper": TaskPreset(
        "Hopper-v5", 0.99, 270, True, 0.025, 16, 51, 3, (0.00125, 0.025), 5000, 0.0025,
        ARSConfig("v2-t", 0.01, 0.025, 8, 4), survival_bonus=1.0),
    "half-cheetah": TaskPreset(
        "HalfCheetah-v5", 0.99, 400, True, 0.03, 20, 63, 4, (0.00625, 0.0125), 5000, 0.0025,
        ARSConfig("v2-t", 0.02, 0.03, 32, 4)),
    "walker2d": TaskPreset(
        "Walker2d-v5", 0.99, 300, True, 0.025, 24, 75, 5, (0.000625, 0.0125), 14000, 0.0025,
        ARSConfig("v2-t", 0.02, 0.025, 40, 30), survival_bonus=1.0,
        ars_original=ARSConfig("v2-t", 0.03, 0.025, 40, 30)),
    "ant": TaskPreset(
        "Ant-v5", 0.99, 400, True, 0.025, 24, 75, 5, (0.000625, 0.0125), 14000, 0.0025,
        ARSConfig("v2-t", 0.015, 0.025, 60, 40),
        v4_kwargs=(("include_cfrc_ext_in_observation", False), ("contact_cost_weight", 0.0)),
        survival_bonus=1.0, ars_original=ARSConfig("v2-t", 0.015, 0.025, 60, 20)),
}

PLAIN_V5_SUFFIX = "-v5"
"""`hopper-v5` etc.: the same presets on plain Gymnasium v5 (no v4-compatible settings)."""

CUSTOM_DEFAULTS = TaskPreset(
    "", 0.99, 100, True, 0.025, 16, 51, 3, (0.00125, 0.025), 5000, 0.0025,
    ARSConfig("v2-t", 0.01, 0.025, 8, 4))
"""Settings for a Gymnasium id that is not a preset (Hopper's, the mid-sized task); set
env.reward_scale so that discounted returns divided by it lie in about (−1, 1)."""


def task_names() -> list[str]:
    return list(TASKS) + [name + PLAIN_V5_SUFFIX for name in TASKS]


def resolve_task(task: str) -> tuple[TaskPreset, bool, bool]:
    """(preset, v4_compatible, is_custom) for a preset name or a Gymnasium id."""
    if task in TASKS:
        return TASKS[task], True, False
    if task.endswith(PLAIN_V5_SUFFIX) and task[: -len(PLAIN_V5_SUFFIX)] in TASKS:
        return TASKS[task[: -len(PLAIN_V5_SUFFIX)]], False, False
    import gymnasium as gym

    if task in gym.registry or ":" in task:
        return dataclasses.replace(CUSTOM_DEFAULTS, env_id=task), False, True
    raise EnvironmentSpecError(
        f"Unknown task {task!r}. Expected one of the presets {', '.join(task_names())}, "
        "or a registered Gymnasium id such as 'Pendulum-v1' (or 'module:EnvClass'). "
        "Run `bps list` to see them all.")


def make_config(method: str, task: str, **run_fields: Any) -> Config:
    """The paper's configuration of `method` on `task`; `run_fields` override RunConfig."""
    from bps.methods.registry import get_method

    spec = get_method(method)
    preset, v4, _ = resolve_task(task)
    env = EnvConfig(
        env_id=preset.env_id, env_kwargs=dict(preset.v4_kwargs) if v4 else {}, v4_compatible=v4,
        gamma=preset.gamma, reward_scale=preset.reward_scale,
        normalize_observations=preset.normalize)
    bo = BOConfig(
        sigma=preset.sigma, queries=preset.queries, window=preset.window,
        center_rollouts=preset.center_rollouts, lengthscale_bounds=preset.lengthscale_bounds)
    config = Config(method=method, task=task, env=env, bo=bo, ars=preset.ars,
                    run=RunConfig(episodes=preset.episodes))
    config = spec.adapt(config, preset)
    return config.replace(run=dataclasses.replace(config.run, **run_fields))


def config_from_options(method: str, task: str, options: list[str]) -> Config:
    """The paper's configuration of `method` on `task`, overridden by `bps run`-style options
    (e.g. ["--episodes", "200", "--bo.gp-restarts", "8"])."""
    import tyro

    return tyro.cli(Config, default=make_config(method, task), args=options,
                    prog=f"bps run {method} {task}")
