"""One episode of a deterministic policy, and what it leaves behind."""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial
from typing import Any, NamedTuple

import numpy as np

from bps.envs.contract import check_observation, env_name, non_finite_reward, step_values
from bps.envs.time_limit import EpisodeTimeout
from bps.errors import RolloutError
from bps.policies.saved import Policy


class Transitions(NamedTuple):
    """(s, a, r, s', terminated) of an episode of length `T`, raw (unscaled, unnormalized)."""

    observations: np.ndarray  # T x o
    actions: np.ndarray  # T x a
    rewards: np.ndarray  # T
    next_observations: np.ndarray  # T x o
    terminated: np.ndarray  # T, bool


class Episode(NamedTuple):
    """The result of one episode.

    `objective` is J = Σ γ^t (r_t − bonus) / scale, `ret` the plain sum of raw rewards.
    `weights` (shape `T`) are γ^t for the visited states `transitions.observations`.
    `transitions` is None for evaluation episodes, which do not keep their data.
    """

    objective: float
    ret: float
    length: int
    weights: np.ndarray | None
    transitions: Transitions | None


API = {"reset": "(observation, info)", "step": "(observation, reward, terminated, truncated, info)"}
"""What Gymnasium's environment API returns from each call."""
ARITY = {what: returns.count(",") + 1 for what, returns in API.items()}


def _call_env(env: Any, what: str, seed: int, t: int, call: Callable[..., Any],
              *args: Any) -> tuple[Any, ...]:
    """`call(*args)`, with any exception of the user's environment, or a result of the wrong
    shape, turned into a RolloutError that names it (as plain text, which crosses process
    boundaries even where the original exception would not pickle)."""
    try:
        out = call(*args)
    except EpisodeTimeout as e:
        raise RolloutError(
            f"The environment {env_name(env)!r} did not return from {what}() at step {t} "
            f"(episode seed {seed}) within the episode's limit of {e.seconds:g} s: it hangs, or "
            f"needs more time. Fix the environment's {what}(), or raise --episode-timeout "
            "(run.episode_timeout; 0: no limit).") from None
    except Exception as e:  # environments are user code: they may raise anything
        raise RolloutError(
            f"The environment {env_name(env)!r} raised {type(e).__name__} in {what}() at step "
            f"{t} (episode seed {seed}): {e}. Fix the environment's {what}().") from e
    if not isinstance(out, tuple) or len(out) != ARITY[what]:
        raise RolloutError(
            f"The environment {env_name(env)!r} returned {type(out).__name__} from {what}() at "
            f"step {t}; Gymnasium's API returns {API[what]}. Fix the environment's {what}().")
    return out


def play_episode(env: Any, policy: Policy, seed: int, gamma: float, reward_scale: float,
                 survival_bonus: float = 0.0, record: bool = True) -> Episode:
    """Run `policy` from `env.reset(seed=seed)` until termination or truncation; what the
    environment returns is checked on every step (`bps.envs.contract`)."""
    act = policy.actor()
    shape = env.observation_space.shape
    obs, _ = _call_env(env, "reset", seed, 0, partial(env.reset, seed=seed))
    check_observation(env, obs, shape, "reset", 0, seed)
    observations, actions, rewards, next_obs, terminated_flags = [], [], [], [], []
    objective, ret, discount, t = 0.0, 0.0, 1.0, 0
    while True:
        action = act(obs)
        next_o, reward, terminated, truncated, _ = _call_env(env, "step", seed, t, env.step,
                                                             action)
        check_observation(env, next_o, shape, "step", t, seed)
        reward, done = step_values(env, reward, terminated, truncated, t, seed)
        if not math.isfinite(reward):
            raise non_finite_reward(env, reward, obs, action, t, seed)
        if record:
            observations.append(obs)
            actions.append(action)
            rewards.append(reward)
            next_obs.append(next_o)
            terminated_flags.append(terminated)
        objective += discount * (reward - survival_bonus) / reward_scale
        ret += reward
        discount *= gamma
        t += 1
        obs = next_o
        if done:
            break
    if not record:
        return Episode(objective, ret, t, None, None)
    transitions = Transitions(np.asarray(observations, np.float64), np.asarray(actions, np.float64),
                              np.asarray(rewards, np.float64), np.asarray(next_obs, np.float64),
                              np.asarray(terminated_flags, bool))
    return Episode(objective, ret, t, gamma ** np.arange(t, dtype=np.float64), transitions)
