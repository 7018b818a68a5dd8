"""Environment construction and the checks that make bad tasks fail early and clearly."""

from __future__ import annotations

import logging
import re
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from bps.config import EnvConfig
from bps.envs.contract import check_spaces
from bps.errors import EnvironmentSpecError, UntrustedEntryPointError

V4_WALKER_XML = "walker2d.xml"
"""Gymnasium ships the v4 Walker2d model (left foot friction 0.9) beside the v5 one."""


class EnvSpec(NamedTuple):
    """What a policy needs to know of an environment: `obs` and `act` dimensions, action box."""

    obs_dim: int
    act_dim: int
    action_low: np.ndarray
    action_high: np.ndarray

    @property
    def policy_dim(self) -> int:
        return self.obs_dim * self.act_dim


def make_kwargs(config: EnvConfig) -> dict[str, Any]:
    kwargs = dict(config.env_kwargs)
    if config.reset_noise_scale is not None:
        kwargs["reset_noise_scale"] = config.reset_noise_scale
    if config.v4_compatible and config.env_id.startswith("Walker2d"):
        kwargs.setdefault("xml_file", V4_WALKER_XML)
    return kwargs


def is_entry_point(env_id: str) -> bool:
    """`module:attr` (or Gymnasium's `module:EnvId`): making it imports `module`, i.e. runs code."""
    return ":" in env_id


FILE_KEYS = ("xml_file",)
FILE_KEY_ENDINGS = ("_file", "_path", "_dir")
FILE_SUFFIX = re.compile(r"\.[A-Za-z0-9]{1,8}$")


def names_a_file(key: str, value: Any) -> bool:
    """An environment keyword argument that names a file: its key (xml_file, …_file, …_path,
    …_dir), or a text value that looks like a path (a separator, a leading ~ or ., a suffix
    such as .xml). The environment would read that file: a model can load meshes, plugins and
    more from wherever it points."""
    if key in FILE_KEYS or key.endswith(FILE_KEY_ENDINGS):
        return True
    return isinstance(value, str) and (
        "/" in value or "\\" in value or value.startswith(("~", "."))
        or FILE_SUFFIX.search(value) is not None)


def require_trusted_env(config: EnvConfig, folder: Path, trusted: bool) -> None:
    """Refuse an entry point, or keyword arguments that name files, read from a run folder
    unless the user allowed it.

    A folder from someone else could name any importable callable as its environment, or a
    model file anywhere on the machine for a registered one to load; a registered Gymnasium id
    with plain keyword arguments only selects installed code, so it needs no permission.
    """
    if trusted:
        return
    if is_entry_point(config.env_id):
        raise UntrustedEntryPointError(
            f"The run folder {folder} names the environment entry point {config.env_id!r} "
            f"(with env_kwargs {config.env_kwargs}); making it would import and run that code, "
            "so BPS refuses to do it on the folder's word alone. If you trust that code, add "
            "--trust-env-entry-point (or, for `bps run ... --resume`, give the same entry point "
            "as the task on the command line).")
    named = {k: v for k, v in config.env_kwargs.items() if names_a_file(k, v)}
    if named:
        raise UntrustedEntryPointError(
            f"The run folder {folder} gives the environment {config.env_id!r} keyword arguments "
            f"that name files ({', '.join(f'{k}={v!r}' for k, v in named.items())}); the "
            "environment would load them, and a model file can make it load code, so BPS "
            "refuses to do it on the folder's word alone. If you trust those files, add "
            "--trust-env-entry-point (or, for `bps run ... --resume`, give the same options on "
            "the command line).")


def _kwargs_hint(config: EnvConfig) -> str:
    if config.reset_noise_scale is not None:
        return ("--env.reset-noise-scale passes reset_noise_scale to the environment, which does "
                "not take it: only Gymnasium's MuJoCo tasks do; leave it out for this one.")
    if not make_kwargs(config):
        return ("BPS passes no keyword arguments here, so the environment's constructor itself "
                "raised this TypeError; fix the constructor.")
    return (f"The keyword arguments {make_kwargs(config)} come from the task preset (its "
            "v4-compatible settings) on the command line: choose the task that matches "
            "--env.env-id, or its plain name with -v5 (e.g. hopper-v5), which passes none; in "
            "Python, fix EnvConfig(env_kwargs=...).")


log = logging.getLogger(__name__)

GYMNASIUM_XML_WARNING = "compiler attribute 'settotalmass' is deprecated"
"""MuJoCo's warning about Gymnasium's own model files (HalfCheetah's), printed on every make."""


def mujoco_warning(message: str) -> None:
    """MuJoCo's warnings as log records, less the one Gymnasium's bundled models cause."""
    if not message.startswith(GYMNASIUM_XML_WARNING):
        log.warning("MuJoCo: %s", message.strip())


def _route_mujoco_warnings() -> None:
    try:
        import mujoco
    except ImportError:  # a task without MuJoCo
        return
    mujoco.set_mju_user_warning(mujoco_warning)


def make_env(config: EnvConfig) -> Any:
    """gymnasium.make with the time limit, the v4-compatible settings and no env checker."""
    import gymnasium as gym

    _route_mujoco_warnings()
    env_id: Any = config.env_id
    if is_entry_point(env_id) and env_id.split(":")[-1] not in gym.registry:
        # "package.module:EnvClass": an entry point rather than a registered id
        env_id = gym.envs.registration.EnvSpec(id=env_id.split(":")[-1], entry_point=env_id)
    try:
        env = gym.make(env_id, max_episode_steps=config.max_episode_steps,
                       disable_env_checker=True, **make_kwargs(config))
    except (gym.error.Error, ImportError, AttributeError) as e:
        raise EnvironmentSpecError(
            f"Gymnasium cannot make {config.env_id!r}: {e}. Check the task or --env.env-id "
            "(`bps list` shows the presets; a custom environment is 'module:Class' with its "
            "module importable).") from e
    except TypeError as e:
        raise EnvironmentSpecError(
            f"Bad keyword arguments for {config.env_id!r}: {e}. {_kwargs_hint(config)}") from e
    except Exception as e:  # a user's environment may raise anything while it is built
        raise EnvironmentSpecError(
            f"The environment {config.env_id!r} raised {type(e).__name__} while being made: "
            f"{e}. Fix the environment's constructor (or its keyword arguments "
            f"{make_kwargs(config)}).") from e
    if config.action_noise > 0 or config.observation_noise > 0:
        if not isinstance(env.action_space, gym.spaces.Box):
            return env  # inspect_env refuses it with its own message
        from bps.envs.noise import NoisyWorld

        env = NoisyWorld(env, config.action_noise, config.observation_noise)
    return env


def inspect_env(config: EnvConfig) -> EnvSpec:
    """Make the environment once and check that a linear tanh policy can drive it (its spaces:
    Gymnasium's passive checks, then a flat Box of observations and a bounded Box of actions)."""
    import gymnasium as gym

    env = make_env(config)
    try:
        check_spaces(env)
        obs_space, act_space = env.observation_space, env.action_space
    finally:
        _close_quietly(env)
    if not isinstance(act_space, gym.spaces.Box):
        raise EnvironmentSpecError(
            f"{config.env_id} has a {type(act_space).__name__} action space; BPS's policies are "
            "continuous (a = tanh(W s)) and need a Box action space. Use a continuous-control "
            "task, or wrap the environment so that its actions are a Box.")
    if not isinstance(obs_space, gym.spaces.Box) or len(obs_space.shape) != 1:
        raise EnvironmentSpecError(
            f"{config.env_id} has observation space {obs_space}; BPS needs a flat Box. "
            "Wrap it with gymnasium.wrappers.FlattenObservation.")
    low, high = np.asarray(act_space.low, float), np.asarray(act_space.high, float)
    if len(act_space.shape) != 1 or not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
        raise EnvironmentSpecError(
            f"{config.env_id} has action space {act_space}; BPS needs a flat, bounded Box "
            "(tanh is rescaled onto it).")
    return EnvSpec(int(obs_space.shape[0]), int(act_space.shape[0]), low, high)


def _close_quietly(env: Any) -> None:
    """Close, reporting a failing close as the environment's fault rather than a traceback."""
    try:
        env.close()
    except Exception as e:  # a user's environment may raise anything
        name = getattr(getattr(env, "spec", None), "id", type(env).__name__)
        raise EnvironmentSpecError(
            f"The environment {name!r} raised {type(e).__name__} in close(): {e}. Fix its "
            "close method.") from e
