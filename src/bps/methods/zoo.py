"""rl-zoo's tuned hyperparameters of SAC and TD3 on BPS's MuJoCo tasks.

Source: RL Baselines3 Zoo v2.8.0 (github.com/DLR-RM/rl-baselines3-zoo, commit
eec15dc22e1ec7167064aae0c1218eefccaf0ff4 of 2026-04-01, the last to change them),
`hyperparams/sac.yml` and `hyperparams/td3.yml`, section "Mujoco Envs". The zoo tunes the v4
tasks (HalfCheetah-v4, Ant-v4, Hopper-v4, Walker2d-v4, Humanoid-v4, Swimmer-v4); BPS applies each
entry to the task of that name, v4-compatible or plain v5 alike (the zoo lists no v5 entries).
Every entry sets `learning_starts: 10000` over Stable-Baselines3's defaults; TD3's also sets
Gaussian action noise of 0.1 and TD3's own defaults (learning rate 1e-3, batch 256, 400 × 300
networks, one gradient step per step); Swimmer sets γ = 0.999 (SAC) and 0.9999 (TD3). The zoo
uses one environment, no observation or reward normalization and no wrappers on these tasks,
as BPS does. A task the zoo does not tune (InvertedPendulum, a custom Gymnasium id) gets its
`default` entry: Stable-Baselines3's defaults, with TD3's Gaussian noise of 0.1.
"""

from __future__ import annotations

from typing import Any

from bps.config import DeepRLConfig

ZOO_VERSION = "rl-baselines3-zoo v2.8.0 (commit eec15dc2)"

SB3_DEFAULTS: dict[str, dict[str, Any]] = {
    "sac": {"learning_rate": 3e-4, "buffer_size": 1_000_000, "learning_starts": 100,
            "batch_size": 256, "tau": 0.005, "gamma": 0.99, "gradient_steps": 1,
            "net_arch": (256, 256), "ent_coef": "auto"},
    "td3": {"learning_rate": 1e-3, "buffer_size": 1_000_000, "learning_starts": 100,
            "batch_size": 256, "tau": 0.005, "gamma": 0.99, "gradient_steps": 1,
            "net_arch": (400, 300), "policy_delay": 2, "target_policy_noise": 0.2,
            "target_noise_clip": 0.5, "action_noise": 0.1},
}
"""Stable-Baselines3 2.9's constructor defaults (TD3's noise: the zoo's `default` entry)."""

_MUJOCO = {"learning_starts": 10_000}
ZOO: dict[str, dict[str, dict[str, Any]]] = {
    "sac": {"HalfCheetah": _MUJOCO, "Ant": _MUJOCO, "Hopper": _MUJOCO, "Walker2d": _MUJOCO,
            "Humanoid": _MUJOCO, "Swimmer": {**_MUJOCO, "gamma": 0.999}},
    "td3": {"HalfCheetah": _MUJOCO, "Ant": _MUJOCO, "Hopper": _MUJOCO, "Walker2d": _MUJOCO,
            "Humanoid": _MUJOCO, "Swimmer": {**_MUJOCO, "gamma": 0.9999}},
}
"""The zoo's changes to SB3_DEFAULTS, by algorithm and task name (the id before `-v`)."""


def task_name(env_id: str) -> str:
    """`Hopper-v5` → `Hopper` (a `module:Class` id → `Class`)."""
    return env_id.split(":")[-1].split("-v")[0]


def is_tuned(algorithm: str, env_id: str) -> bool:
    return task_name(env_id) in ZOO[algorithm]


def zoo_config(algorithm: str, env_id: str) -> DeepRLConfig:
    """`algorithm`'s ("sac" or "td3") settings on `env_id`: rl-zoo's where it tunes the task,
    else Stable-Baselines3's defaults."""
    return DeepRLConfig(**{**SB3_DEFAULTS[algorithm],
                           **ZOO[algorithm].get(task_name(env_id), {})})
