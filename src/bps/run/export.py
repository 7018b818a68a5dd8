"""A run's policy as a controller that needs nothing of BPS (`bps export`).

`onnx` writes one ONNX graph (normalizer, linear map, squash, rescale to the action box) that
onnxruntime runs; `npz` and `json` write the plain arrays (`bps.policies.plain`) that a dozen
lines of NumPy run (docs/deploy.md). Each export records the environment's Gymnasium id, the
keyword arguments and time limit that rebuild it, and its observation and action boxes.

Before it returns, the export plays the policy in its environment to record `CHECK_STATES`
states, and checks that the written file's actions (onnxruntime's, or NumPy's from the file's
arrays) equal BPS's own there to within `TOLERANCE`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np
import tyro

from bps.config import EnvConfig, to_jsonable
from bps.envs.make import make_env, make_kwargs, require_trusted_env
from bps.envs.rollout import play_episode
from bps.envs.seeds import DEPLOY, episode_seed
from bps.errors import BPSError, ConfigError
from bps.policies.linear import LinearPolicy
from bps.policies.plain import plain_actions, read_values, write_plain
from bps.run.load import PolicyChoice, load_run
from bps.run.records import read_config

Format = Literal["onnx", "npz", "json"]
SUFFIXES: dict[str, Format] = {".onnx": "onnx", ".npz": "npz", ".json": "json"}
CHECK_STATES = 1000
TOLERANCE = 1e-6
"""The largest difference, per action component, between the export's actions and BPS's."""
EXPORT_SEED_STREAM = 1
"""The `iteration` slot of the DEPLOY seeds of the recorded states (`bps evaluate` uses 0)."""


class ExportResult(NamedTuple):
    path: Path
    format: Format
    policy: PolicyChoice
    env_id: str
    states: int
    """Recorded states the check compared the actions on."""
    max_difference: float
    """The largest |export's action − BPS's action| over those states and action components."""


def export_format(out: Path, given: Format | None) -> Format:
    """The format `given`, or the one `out`'s suffix names; a contradiction is an error."""
    named = SUFFIXES.get(out.suffix.lower())
    if given is None and named is None:
        raise ConfigError(
            f"Cannot tell the export format from {out}: name the file .onnx, .npz or .json, or "
            "give --format onnx, npz or json.")
    if given is not None and named is not None and given != named:
        raise ConfigError(
            f"--format {given} contradicts the suffix of {out} ({named}); name the file "
            f"{out.with_suffix('.' + given)}, or drop --format.")
    return given or named  # type: ignore[return-value]


def export_metadata(env: EnvConfig, policy: PolicyChoice, folder: Path, method: str, task: str,
                    observation_low: np.ndarray, observation_high: np.ndarray) -> dict[str, Any]:
    """What rebuilds the task and says where the policy comes from:
    `gymnasium.make(env_id, max_episode_steps=..., **env_kwargs)` makes the environment."""
    from bps import __version__

    return {"env_id": env.env_id, "env_kwargs": make_kwargs(env),
            "max_episode_steps": env.max_episode_steps, "env": to_jsonable(env),
            "observation_low": observation_low, "observation_high": observation_high,
            "task": task, "method": method, "policy": policy, "source": str(folder),
            "bps_version": __version__}


def recorded_states(env: EnvConfig, policy: LinearPolicy, count: int, seed: int = 0) -> np.ndarray:
    """`count` states (`count x o`) that `policy` visits in its environment, from fresh episodes
    of the DEPLOY seed stream."""
    environment = make_env(env)
    states: list[np.ndarray] = []
    try:
        episode = 0
        while sum(len(s) for s in states) < count:
            played = play_episode(environment, policy,
                                  episode_seed(seed, DEPLOY, EXPORT_SEED_STREAM, 0, episode),
                                  env.gamma, env.reward_scale)
            assert played.transitions is not None, "recorded episodes keep their transitions"
            states.append(played.transitions.observations)
            episode += 1
    finally:
        environment.close()
    return np.concatenate(states)[:count]


def observation_box(env: EnvConfig) -> tuple[np.ndarray, np.ndarray]:
    environment = make_env(env)
    try:
        space = environment.observation_space
        return np.asarray(space.low, np.float64), np.asarray(space.high, np.float64)
    finally:
        environment.close()


def export_run(folder: Path, out: Path, policy: PolicyChoice = "best", kind: Format | None = None,
               trust_env_entry_point: bool = False, check_states: int = CHECK_STATES) -> ExportResult:
    """Write the run's `policy` to `out` as `kind` (default: from the suffix), then check the
    written file's actions against BPS's on `check_states` recorded states. A file that fails
    the check is removed."""
    kind = export_format(out, kind)
    if kind == "onnx":
        from bps.policies.onnx_graph import require_onnx

        require_onnx()  # before anything is played or written
    config = read_config(folder)
    require_trusted_env(config.env, folder, trust_env_entry_point)
    run = load_run(folder, policy, trust_env_entry_point)
    if not isinstance(run.policy, LinearPolicy):
        raise BPSError(
            f"{folder} is a {config.method} run, whose policy is a deep-RL actor: `bps export` "
            "writes the policies BPS searches (linear, or with --policy.hidden a hidden layer). "
            "Its final_policy.npz and best_policy.npz already hold the "
            "actor as plain arrays (`bps.policies.MLPPolicy.load`).")
    low, high = observation_box(config.env)
    if low.shape != (run.policy.obs_dim,):
        raise BPSError(
            f"The policy of {folder} reads {run.policy.obs_dim} observations, but its "
            f"environment {config.env.env_id} gives {low.shape}: the policy file does not belong "
            "to this run folder. Restore the folder's own policy files, or rerun the run.")
    metadata = export_metadata(config.env, policy, folder, config.label, config.task, low, high)
    states = recorded_states(config.env, run.policy, check_states)
    ours = run.policy(states)
    if kind == "onnx":
        from bps.policies.onnx_graph import onnx_actions, policy_to_onnx

        model = policy_to_onnx(run.policy, metadata)
        out.write_bytes(model)
        theirs = onnx_actions(out.read_bytes(), states)
    else:
        write_plain(out, run.policy, metadata, kind)
        theirs = plain_actions(read_values(out), states)
    difference = float(np.max(np.abs(theirs - ours))) if theirs.shape == ours.shape else np.inf
    if not difference <= TOLERANCE:
        out.unlink(missing_ok=True)
        fix = ("Export --format npz or json instead, and report this with the versions of onnx "
               "and onnxruntime." if kind == "onnx" else "Report this as a bug of BPS.")
        raise BPSError(
            f"The exported {kind} policy's actions differ from BPS's by up to {difference:.3g} "
            f"(allowed: {TOLERANCE:g}) on {len(states)} recorded states of {config.env.env_id}, so "
            f"{out} was removed. {fix}")
    return ExportResult(out, kind, policy, config.env.env_id, len(states), difference)


@dataclass(frozen=True)
class ExportArgs:
    run_dir: tyro.conf.Positional[Path]
    """A finished run folder written by `bps run`."""
    out: Path
    """The file to write: FILE.onnx, FILE.npz or FILE.json (the suffix names the format)."""
    policy: Literal["best", "final"] = "best"
    """The best policy found (highest fresh-episode return) or the last center."""
    format: Format | None = None
    """onnx (one graph; extra: export), npz or json (plain arrays, NumPy only); default: from
    the suffix of --out."""
    trust_env_entry_point: bool = False
    """Make the environment (to record the check's states) even if the folder names it by a code
    entry point (module:attr)."""


def export_command(argv: list[str]) -> str:
    """`bps export RUN_DIR --out FILE`: what to print once the file is written and checked."""
    args = tyro.cli(ExportArgs, args=argv, prog="bps export")
    r = export_run(args.run_dir, args.out, args.policy, args.format, args.trust_env_entry_point)
    checker = "onnxruntime's" if r.format == "onnx" else "NumPy's (from the file's arrays)"
    return (f"wrote {r.path}: the {r.policy} policy of {args.run_dir} on {r.env_id} as {r.format}; "
            f"{checker} actions equal BPS's on {r.states} recorded states to "
            f"{r.max_difference:.1e} (at most {TOLERANCE:g} allowed). docs/deploy.md shows how "
            "to run it.")


__all__ = ["ExportArgs", "ExportResult", "export_command", "export_run"]
