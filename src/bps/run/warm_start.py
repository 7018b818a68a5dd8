"""Warm starts (`--init-policy`): a run that starts from a given policy instead of θ₀.

The policy comes from a run folder (its best policy), a policy file of one (`best_policy.npz`,
`final_policy.npz`) or a `bps export` in npz or json. It brings its observation normalizer,
which the method goes on updating where it updates one. Every method starts from it alike
(`Method.start_at`), and the run folder keeps a copy (`init_policy.npz`).

Reading any of these runs no code: config.json is JSON, the policies are NumPy arrays read
without pickle.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import NamedTuple

import numpy as np

from bps.config import Config
from bps.envs.make import EnvSpec
from bps.errors import CheckpointError, ConfigError
from bps.policies.linear import LinearPolicy
from bps.policies.plain import read_plain
from bps.policies.saved import Policy
from bps.policies.shape import PolicyShape
from bps.run import files
from bps.run.records import BEST_POLICY, read_config, read_policy, resume_command

GIVE = ("Give a policy of this task: a finished run folder of it (its best policy), its "
        "best_policy.npz, or `bps export RUN_DIR --out FILE.npz` (or .json) of it.")


class StartPolicy(NamedTuple):
    policy: Policy
    env_id: str | None
    """The environment the policy was trained on, where its file says."""
    source: Path


def read_start(source: Path) -> StartPolicy:
    """The policy at `source`: a run folder, a run's policy .npz, or an export (.npz, .json)."""
    where = f"--init-policy {source}"
    if not source.exists():
        raise ConfigError(f"{where} does not exist. {GIVE}")
    try:
        if source.is_dir():
            config = read_config(source)
            file = source / BEST_POLICY
            if not files.check_regular(file):
                raise ConfigError(
                    f"{where}: the run has not finished, so it has no {BEST_POLICY} yet. Finish "
                    f"it with `{resume_command(source)}`, or give another policy.")
            return StartPolicy(read_policy(file)[0], config.env.env_id, source)
        files.check_regular(source)  # a link, a FIFO or a device is refused, never read
        if source.suffix.lower() == ".onnx":
            raise ConfigError(
                f"{where} is an ONNX graph, which cannot start a run (its arrays are compiled "
                "into the graph). Give the run folder it was exported from, or export the policy "
                "as arrays: `bps export RUN_DIR --out FILE.npz` (or .json).")
        if source.suffix.lower() == ".json" or _npz_keys(source) & {"format"}:
            policy, meta = read_plain(source)
            env_id = meta.get("env_id")
            return StartPolicy(policy, env_id if isinstance(env_id, str) else None, source)
        if "theta" not in _npz_keys(source):
            raise ConfigError(
                f"{where} is a .npz without a policy (no 'theta', nor the 'format' of an "
                f"export). {GIVE}")
        saved, meta = read_policy(source)
        return StartPolicy(saved, _trained_on(meta), source)
    except CheckpointError as e:
        raise ConfigError(f"{where}: {e}") from e


def _npz_keys(path: Path) -> set[str]:
    if not zipfile.is_zipfile(path):  # what np.load would take for a pickle
        raise ConfigError(f"--init-policy {path} is neither a run folder, a .npz nor a .json. "
                          f"{GIVE}")
    try:
        with np.load(path, allow_pickle=False) as f:
            return set(f.files)
    except (OSError, ValueError, EOFError) as e:
        raise ConfigError(
            f"--init-policy {path} cannot be read as a .npz ({e}). {GIVE}") from e


def _trained_on(meta: dict[str, str]) -> str | None:
    if "env" in meta:
        try:
            env_id = json.loads(meta["env"]).get("env_id")
            return env_id if isinstance(env_id, str) else None
        except (ValueError, AttributeError):
            return None
    return meta.get("env_id")


def check_start(start: StartPolicy, config: Config, spec: EnvSpec) -> LinearPolicy:
    """`start`'s policy, if it fits the run's task and policy form; else a ConfigError that says
    what was expected and what to give instead."""
    p, where, task = start.policy, f"--init-policy {start.source}", config.env.env_id
    if not isinstance(p, LinearPolicy):
        raise ConfigError(f"{where} is the MLP actor of a deep-RL run (sac, td3); --init-policy "
                          "starts a run from a policy that BPS searches (linear, or with a hidden "
                          f"layer: --policy.hidden). {GIVE}")
    if start.env_id is not None and start.env_id != task:
        raise ConfigError(f"{where} was trained on {start.env_id}, but this run's task is "
                          f"{config.task} ({task}). {GIVE}")
    n = p.normalizer
    shapes_ok = (p.theta.ndim == 1 and n.mean.ndim == 1 and n.m2.shape == n.mean.shape
                 and p.action_low.ndim == 1 and p.action_high.shape == p.action_low.shape
                 and p.hidden >= 0 and p.theta.size == p.shape.dim)
    if not shapes_ok:
        raise ConfigError(
            f"{where} has inconsistent arrays (θ of shape {p.theta.shape}, normalizer of "
            f"{n.mean.shape}, action box of {p.action_low.shape}, {p.hidden} hidden units); "
            "expected θ of observations × actions numbers (with a hidden layer of H units, "
            "H·observations + H + actions·H). Export the policy again with `bps export`.")
    ours = PolicyShape(spec.obs_dim, spec.act_dim, config.policy.hidden)
    if (p.obs_dim, p.act_dim) != (spec.obs_dim, spec.act_dim):
        raise ConfigError(
            f"{where} maps {p.obs_dim} observations to {p.act_dim} actions (d = {p.theta.size}), "
            f"but {config.task} ({task}) has {spec.obs_dim} observations and {spec.act_dim} "
            f"actions (d = {ours.dim}): it is a policy of another task. {GIVE}")
    if p.hidden != ours.hidden:
        def form(h: int) -> str:
            return f"a hidden layer of {h} units" if h else "no hidden layer (linear)"

        raise ConfigError(
            f"{where} has {form(p.hidden)} (d = {p.theta.size}), but this run's policy has "
            f"{form(ours.hidden)} (d = {ours.dim}): it would start from another policy than "
            f"the file's. Add --policy.hidden {p.hidden}, or give a policy with "
            f"{form(ours.hidden)}.")
    if not (np.array_equal(p.action_low, spec.action_low)
            and np.array_equal(p.action_high, spec.action_high)):
        raise ConfigError(
            f"{where} rescales its actions to the box [{p.action_low}, {p.action_high}], but "
            f"{task}'s action box is [{spec.action_low}, {spec.action_high}]: it is a policy of "
            f"another task. {GIVE}")
    if p.squash != config.policy.squash:
        raise ConfigError(
            f"{where} squashes W ŝ with {p.squash}, but this run's policy.squash is "
            f"{config.policy.squash}: it would start from another policy than the file's. Add "
            f"--policy.squash {p.squash}, or give a policy trained with {config.policy.squash}.")
    values = (p.theta, n.mean, n.m2, np.array([n.n]))
    if not all(np.all(np.isfinite(v)) for v in values) or n.n < 0 or np.any(n.m2 < 0):
        raise ConfigError(f"{where} holds non-finite or negative statistics (θ, or the "
                          f"normalizer's count, mean or m2). {GIVE}")
    return p


def start_policy(config: Config, spec: EnvSpec) -> LinearPolicy | None:
    """The policy `config.run.init_policy` names, checked against the task (None: θ₀)."""
    if config.run.init_policy is None:
        return None
    return check_start(read_start(Path(config.run.init_policy)), config, spec)
