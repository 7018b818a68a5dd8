"""The paper's tasks and hyperparameters (ALGORITHM.md §8) as Python objects.

Below the methods: nothing here knows a method. `bps.configure.make_config` combines a preset
with a method's registry entry."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from bps.config import ARSConfig, BOConfig, Config, EnvConfig, EvalSchedule, RunConfig
from bps.errors import EnvironmentSpecError


@dataclass(frozen=True, kw_only=True)
class TaskPreset:
    """One row of the tables of ALGORITHM.md §8 (ABS/MPD and ARS settings of a task)."""

    env_id: str
    """Gymnasium id."""
    gamma: float
    """Discount γ of the training objective."""
    reward_scale: float
    """Divisor of rewards, so that scaled discounted returns lie in about (−1, 1)."""
    normalize: bool
    """ARS-V2 observation normalization for the local-BO methods."""
    sigma: float
    """σ of the initial design and the acquisition restarts."""
    queries: int
    """N: acquisition queries per iteration."""
    window: int
    """n_max: the GP's window, 3·(N+1)."""
    center_rollouts: int
    """E: rollouts of each new center."""
    lengthscale_bounds: tuple[float, float]
    """[a, b]: box of the ARD lengthscales."""
    episodes: int
    """Budget of learning episodes."""
    abs_lr: float
    """ABS step size lr of Δ = lr·Σ′⁻¹μ′."""
    ars: ARSConfig
    """ARS as the ABS paper ran it."""
    v4_kwargs: tuple[tuple[str, Any], ...] = ()
    """gymnasium.make arguments of the paper's v4-compatible settings."""
    survival_bonus: float = 0.0
    """The original ARS paper subtracts this from every training reward."""
    ars_original: ARSConfig | None = None
    """The original ARS paper's settings where they differ from the ABS paper's."""
    measure: EvalSchedule = "screened"
    """Which candidates the best-so-far curve measures on fresh episodes (`--eval-candidates`):
    `centers` where re-evaluating the queries would play more episodes than learning
    (results/decisions/2026-12-25-measurement.md); the same for every method."""

    def config(self, method: str, task: str, v4_compatible: bool) -> Config:
        """The task's part of the configuration of `method`; the method's registry entry
        adapts it (`bps.configure.make_config`)."""
        env = EnvConfig(
            env_id=self.env_id, env_kwargs=dict(self.v4_kwargs) if v4_compatible else {},
            v4_compatible=v4_compatible, gamma=self.gamma, reward_scale=self.reward_scale,
            normalize_observations=self.normalize)
        bo = BOConfig(sigma=self.sigma, queries=self.queries, window=self.window,
                      center_rollouts=self.center_rollouts,
                      lengthscale_bounds=self.lengthscale_bounds)
        return Config(method=method, task=task, env=env, bo=bo, ars=self.ars,
                      run=RunConfig(episodes=self.episodes, eval_candidates=self.measure))


TASKS: dict[str, TaskPreset] = {
    "inverted-pendulum": TaskPreset(
        env_id="InvertedPendulum-v5", gamma=0.99, reward_scale=100, normalize=False, sigma=0.02,
        queries=6, window=21, center_rollouts=2, lengthscale_bounds=(0.0025, 0.05),
        episodes=1000, abs_lr=0.005,
        ars=ARSConfig(variant="v1-t", step_size=0.02, noise=0.02, directions=3, top_b=2),
        measure="centers"),
    "swimmer": TaskPreset(
        env_id="Swimmer-v5", gamma=0.995, reward_scale=65, normalize=False, sigma=0.01,
        queries=12, window=39, center_rollouts=3, lengthscale_bounds=(0.0025, 0.05),
        episodes=1000, abs_lr=0.005,
        ars=ARSConfig(variant="v1", step_size=0.02, noise=0.01, directions=1, top_b=1),
        measure="centers"),
    "hopper": TaskPreset(
        env_id="Hopper-v5", gamma=0.99, reward_scale=270, normalize=True, sigma=0.025,
        queries=16, window=51, center_rollouts=3, lengthscale_bounds=(0.00125, 0.025),
        episodes=5000, abs_lr=0.0025,
        ars=ARSConfig(variant="v2-t", step_size=0.01, noise=0.025, directions=8, top_b=4),
        survival_bonus=1.0, measure="centers"),
    "half-cheetah": TaskPreset(
        env_id="HalfCheetah-v5", gamma=0.99, reward_scale=400, normalize=True, sigma=0.03,
        queries=20, window=63, center_rollouts=4, lengthscale_bounds=(0.00625, 0.0125),
        episodes=5000, abs_lr=0.0025,
        ars=ARSConfig(variant="v2-t", step_size=0.02, noise=0.03, directions=32, top_b=4),
        measure="centers"),
    "walker2d": TaskPreset(
        env_id="Walker2d-v5", gamma=0.99, reward_scale=300, normalize=True, sigma=0.025,
        queries=24, window=75, center_rollouts=5, lengthscale_bounds=(0.000625, 0.0125),
        episodes=14000, abs_lr=0.0025,
        ars=ARSConfig(variant="v2-t", step_size=0.02, noise=0.025, directions=40, top_b=30),
        survival_bonus=1.0,
        ars_original=ARSConfig(variant="v2-t", step_size=0.03, noise=0.025, directions=40,
                               top_b=30)),
    "ant": TaskPreset(
        env_id="Ant-v5", gamma=0.99, reward_scale=400, normalize=True, sigma=0.025,
        queries=24, window=75, center_rollouts=5, lengthscale_bounds=(0.000625, 0.0125),
        episodes=14000, abs_lr=0.0025,
        ars=ARSConfig(variant="v2-t", step_size=0.015, noise=0.025, directions=60, top_b=40),
        v4_kwargs=(("include_cfrc_ext_in_observation", False), ("contact_cost_weight", 0.0)),
        survival_bonus=1.0,
        ars_original=ARSConfig(variant="v2-t", step_size=0.015, noise=0.025, directions=60,
                               top_b=20),
        measure="centers"),
}

PLAIN_V5_SUFFIX = "-v5"
"""`hopper-v5` etc.: the same presets on plain Gymnasium v5 (no v4-compatible settings)."""

CUSTOM_DEFAULTS = TaskPreset(
    env_id="", gamma=0.99, reward_scale=100, normalize=True, sigma=0.025, queries=16, window=51,
    center_rollouts=3, lengthscale_bounds=(0.00125, 0.025), episodes=5000, abs_lr=0.0025,
    ars=ARSConfig(variant="v2-t", step_size=0.01, noise=0.025, directions=8, top_b=4))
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
