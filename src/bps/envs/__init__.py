"""Environments: construction, episodes, parallel evaluation, seeds."""

from bps.envs.evaluator import EvalJob, Evaluator
from bps.envs.make import EnvSpec, inspect_env, make_env
from bps.envs.rollout import Episode, Transitions, play_episode

__all__ = ["EnvSpec", "EvalJob", "Evaluator", "Episode", "Transitions", "inspect_env", "make_env",
           "play_episode"]
