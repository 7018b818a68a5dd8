"""What BPS needs of an environment, checked where it is made and on every step.

Gymnasium's API (`reset` → (observation, info), `step` → (observation, reward, terminated,
truncated, info)) with the environment's own declared spaces: every observation a NumPy array
of the observation space's shape, every reward a real number. Gymnasium's passive checker
(`gymnasium.utils.passive_env_checker`) checks the spaces when the environment is made. On each
step it would only warn about an observation that is no array or of another shape, and its
`check_obs` (`obs in space` among its tests) takes about six times as long as the checks here
(12 µs against 2 µs beside a Hopper step, measured), which are the few tests that a linear
policy needs, in place of the finiteness test the rollout always made. Only a failing step pays
for its message, which names the environment, the call, the step and what arrived against what
was expected.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from bps.errors import EnvironmentContractError, EnvironmentSpecError, RolloutError

NUMBER_KINDS = "biuf"
"""NumPy dtype kinds a policy can read: booleans, integers and floats."""


def env_name(env: Any) -> str:
    """The environment's id (Gymnasium's, or the class name of one made without a spec)."""
    return getattr(getattr(env, "spec", None), "id", None) or type(env.unwrapped).__name__


def check_spaces(env: Any) -> None:
    """Gymnasium's passive checks of the observation and action spaces (a Box whose bounds
    have its shape, a space that is Gymnasium's), as an EnvironmentSpecError."""
    from gymnasium.utils.passive_env_checker import check_action_space, check_observation_space

    for kind, check, space in (("observation", check_observation_space, env.observation_space),
                               ("action", check_action_space, env.action_space)):
        try:
            check(space)
        except (AssertionError, TypeError) as e:
            raise EnvironmentSpecError(
                f"The environment {env_name(env)!r} declares an unusable {kind} space "
                f"{space!r}: {e}. Fix its {kind}_space.") from e


def check_observation(env: Any, obs: Any, shape: tuple[int, ...] | None, what: str, t: int,
                      seed: int) -> None:
    """`obs`, returned by `what`() ("reset" or "step") at step `t`, is a finite NumPy array of
    the observation space's `shape`."""
    if not (isinstance(obs, np.ndarray) and obs.shape == shape
            and obs.dtype.kind in NUMBER_KINDS and math.isfinite(obs.sum())):
        raise _observation_error(env, obs, what, t, seed)


def _observation_error(env: Any, obs: Any, what: str, t: int, seed: int) -> RolloutError:
    space = env.observation_space
    where = f"from {what}() at step {t} (episode seed {seed})"
    if isinstance(obs, np.ndarray) and obs.shape == space.shape and obs.dtype.kind in NUMBER_KINDS:
        return RolloutError(
            f"The environment {env_name(env)!r} returned a non-finite observation {where}: {obs}. "
            "Check the environment; BPS cannot learn from NaN or inf.")
    if isinstance(obs, np.ndarray):
        got = (f"an array of shape {obs.shape}" if obs.shape != space.shape
               else f"an array of dtype {obs.dtype}")
        fix = f"Fix the environment's {what}() or its observation_space, so that they agree."
    else:
        size = f" of length {len(obs)}" if hasattr(obs, "__len__") else ""
        got = f"a {type(obs).__name__}{size} ({_short(obs)})"
        fix = (f"Return np.asarray(observation, dtype=np.float64) from the environment's "
               f"{what}().")
    return EnvironmentContractError(
        f"The environment {env_name(env)!r} returned {got} as the observation {where}, but its "
        f"observation space {space} promises a NumPy array of shape {space.shape}. {fix}")


def step_values(env: Any, reward: Any, terminated: Any, truncated: Any, t: int,
                seed: int) -> tuple[float, bool]:
    """The reward of step `t` as a float and whether the episode ended; an
    EnvironmentContractError where they are not a real number and two truth values."""
    try:
        return float(reward), bool(terminated or truncated)
    except (TypeError, ValueError):
        pass
    where = f"from step() at step {t} (episode seed {seed})"
    try:
        float(reward)
    except (TypeError, ValueError):
        raise EnvironmentContractError(
            f"The environment {env_name(env)!r} returned the reward {_short(reward)} (a "
            f"{type(reward).__name__}) {where}; Gymnasium's API expects a real number (a float "
            "or an int). Fix the environment's step().") from None
    raise EnvironmentContractError(
        f"The environment {env_name(env)!r} returned terminated={_short(terminated)}, "
        f"truncated={_short(truncated)} {where}; Gymnasium's API expects two booleans. Fix the "
        "environment's step().") from None


def non_finite_reward(env: Any, reward: float, obs: np.ndarray, action: np.ndarray, t: int,
                      seed: int) -> RolloutError:
    """The error for a NaN or infinite reward: the environment's, unless the policy gave it a
    non-finite action (then BPS's own numbers are at fault)."""
    if not np.all(np.isfinite(action)):
        return RolloutError(
            f"The policy gave the non-finite action {action} at step {t} (episode seed {seed}) "
            f"for a finite observation of magnitude {np.abs(obs).max():.3g}, and the environment "
            f"{env_name(env)!r} returned the reward {reward} for it. The policy's parameters or "
            "its observation normalizer hold non-finite numbers (or W ŝ overflowed), not the "
            "environment's reward: scale the environment's observations down.")
    return RolloutError(
        f"The environment {env_name(env)!r} returned a non-finite reward {reward} at step {t} "
        f"(seed {seed}). Check the environment's reward function.")


def _short(value: Any, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 1] + "…"
