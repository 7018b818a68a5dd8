"""A saved policy with the exact environment it was trained on (`bps.load_run`).

A policy alone is not enough to deploy: an `ant` policy reads the 27 numbers of the
v4-compatible observation, while `gymnasium.make("Ant-v5")` gives 105. The run folder's
config.json holds the environment's id, keyword arguments, v4 settings and episode limit, and
`make_env` rebuilds it from them in the same way the run did.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal, NamedTuple

from bps.config import EnvConfig
from bps.envs.make import make_env, require_trusted_env
from bps.errors import CheckpointError
from bps.policies.saved import Policy
from bps.run import files
from bps.run.records import BEST_POLICY, FINAL_POLICY, read_config, read_policy, resume_command

PolicyChoice = Literal["best", "final"]
POLICY_FILES: dict[str, str] = {"best": BEST_POLICY, "final": FINAL_POLICY}
"""`best`: the best-so-far candidate (highest fresh-episode return); `final`: the last center."""


class LoadedRun(NamedTuple):
    """A run's policy and a function that builds its environment.

    `make_env(**kwargs)` returns a new Gymnasium environment as the run made it (time limit,
    keyword arguments, v4-compatible settings); `kwargs` are added to gymnasium.make's, e.g.
    `render_mode="rgb_array"`.
    """

    policy: Policy
    make_env: Callable[..., Any]
    env: EnvConfig
    """What `make_env` builds: id, keyword arguments, v4 settings, episode limit, objective."""
    folder: Path


def env_factory(env: EnvConfig) -> Callable[..., Any]:
    """A function `(**kwargs) -> gymnasium.Env` that makes the environment `env` describes."""

    def build(**kwargs: Any) -> Any:
        return make_env(dataclasses.replace(env, env_kwargs={**env.env_kwargs, **kwargs}))

    return build


def env_from_policy_file(path: Path, meta: dict[str, str]) -> EnvConfig:
    """The environment stored with a policy file (runs since policies carry their `env`)."""
    if "env" not in meta:
        raise CheckpointError(
            f"{path} does not say which environment it was trained on (written before policies "
            "carried their environment). Load it from its run folder: bps.load_run(RUN_DIR).")
    values = json.loads(meta["env"])
    known = {f.name for f in dataclasses.fields(EnvConfig)}
    return EnvConfig(**{k: v for k, v in values.items() if k in known})


def load_run(path: str | Path, policy: PolicyChoice = "best",
             trust_env_entry_point: bool = False) -> LoadedRun:
    """The `policy` ("best" or "final") of the finished run in the folder `path`, or the policy
    file `path` itself, with a function that makes its environment.

        run = bps.load_run("runs/ars-ant-s0")
        env = run.make_env()  # Ant-v5 with the v4 observation: 27 numbers, as the policy reads
        obs, _ = env.reset(seed=0)
        action = run.policy(obs)
    """
    path = Path(path)
    if policy not in POLICY_FILES:
        raise CheckpointError(f"Unknown policy {policy!r}: expected 'best' or 'final'.")
    if path.is_file() or path.is_symlink():
        loaded, meta = read_policy(path)
        env = env_from_policy_file(path, meta)
        require_trusted_env(env, path, trust_env_entry_point)
        return LoadedRun(loaded, env_factory(env), env, path.parent)
    config = read_config(path)
    require_trusted_env(config.env, path, trust_env_entry_point)
    file = path / POLICY_FILES[policy]
    if not files.check_regular(file):
        raise CheckpointError(
            f"{file} is missing: the run in {path} has not finished (policies are written at "
            f"the end). Finish it with `{resume_command(path)}`, or take the policy from a "
            "finished run.")
    loaded, _ = read_policy(file)
    return LoadedRun(loaded, env_factory(config.env), config.env, path)
