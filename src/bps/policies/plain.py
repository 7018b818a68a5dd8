"""A linear policy as plain arrays in a `.npz` or `.json` file, which need nothing of BPS.

The file holds what a controller computes, a = low + (high − low)/2 · (squash(W (s − μ)/σ) + 1),
as the arrays `W` (`a x o`), `obs_mean` μ and `obs_std` σ (`o`), `action_low`/`action_high`
(`a`) and the text `squash` (tanh or clip), and beside them the normalizer's running statistics
(`normalizer_count`, `normalizer_mean`, `normalizer_m2`), from which `--init-policy` goes on.
The rest is metadata (the environment's id and keyword arguments, its observation box, where
the policy comes from): strings and numbers, and in a `.npz` the dictionaries as JSON text. A
`.json` writes an unbounded observation box's infinite ends as null.

Reading one builds no object but arrays and strings: `np.load` without pickle, or `json.load`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from bps.errors import CheckpointError
from bps.policies.linear import SQUASH, LinearPolicy
from bps.policies.normalizer import Normalizer

FORMAT, VERSION = "bps-linear-policy", 1
"""The value of the files' `format` key, and the layout's version (a change bumps it)."""
ARRAYS = ("W", "obs_mean", "obs_std", "action_low", "action_high", "normalizer_mean",
          "normalizer_m2")
"""The numeric arrays of the policy; `normalizer_count` is a number, `squash` a text."""
NESTED = ("env_kwargs", "env")
"""Metadata that are dictionaries: JSON objects in a .json, JSON text in a .npz."""
BOUNDS = ("observation_low", "observation_high")
"""Metadata arrays that may hold ±inf (null in a .json)."""


def plain_arrays(policy: LinearPolicy) -> dict[str, Any]:
    """The policy's arrays: the controller's (μ and σ as the normalizer applies them) and the
    normalizer's running statistics."""
    n = policy.normalizer
    return {"format": FORMAT, "version": VERSION, "W": policy.W, "obs_mean": n.shift,
            "obs_std": n.std, "squash": policy.squash,
            "action_low": np.asarray(policy.action_low, np.float64),
            "action_high": np.asarray(policy.action_high, np.float64),
            "normalizer_count": float(n.n), "normalizer_mean": np.asarray(n.mean, np.float64),
            "normalizer_m2": np.asarray(n.m2, np.float64)}


def write_plain(path: Path, policy: LinearPolicy, metadata: dict[str, Any], kind: str) -> None:
    """Write the policy and `metadata` to `path` as `kind` ("npz" or "json")."""
    values = {**plain_arrays(policy), **metadata}
    if kind == "npz":
        arrays: dict[str, Any] = {k: np.array(json.dumps(v) if k in NESTED else v) for k, v in values.items()}
        with path.open("wb") as f:  # a path, not a name, so that savez appends no ".npz"
            np.savez(f, **arrays)
    elif kind == "json":
        plain = {k: json_value(v) for k, v in values.items()}
        path.write_text(json.dumps(plain, indent=1, allow_nan=False) + "\n")
    else:
        raise ValueError(f"unknown kind {kind!r}")


def json_value(value: Any) -> Any:
    """`value` as JSON writes it: arrays as (nested) lists, a vector's ±inf as null."""
    if isinstance(value, np.ndarray):
        return [None if not np.isfinite(v) else float(v) for v in value.ravel()] \
            if value.ndim == 1 else value.tolist()
    return value


def read_plain(path: Path) -> tuple[LinearPolicy, dict[str, Any]]:
    """The policy in a file that `write_plain` wrote, with its metadata."""
    values = read_values(path)
    if values.get("format") != FORMAT:
        raise CheckpointError(
            f"{path} is not a policy exported by `bps export` (its 'format' is "
            f"{values.get('format')!r}, expected {FORMAT!r}). Export one with `bps export RUN_DIR "
            "--out FILE.npz` (or .json), or give the run folder itself.")
    version = values.get("version")
    if not isinstance(version, int) or version > VERSION:
        raise CheckpointError(
            f"{path} has layout version {version!r}; this BPS reads version {VERSION}. Export it "
            "again with this BPS, or read it with the BPS that wrote it.")
    missing = [k for k in (*ARRAYS, "normalizer_count", "squash") if k not in values]
    if missing:
        raise CheckpointError(f"{path} lacks {', '.join(missing)}: it is not a complete "
                              "export. Export the policy again with `bps export`.")
    try:
        a = {k: np.asarray(values[k], dtype=np.float64) for k in ARRAYS}
        count = float(values["normalizer_count"])
    except (TypeError, ValueError) as e:
        raise CheckpointError(f"{path} holds a non-numeric policy array ({e}); export the policy "
                              "again with `bps export`.") from e
    squash = str(values["squash"])
    if squash not in SQUASH:
        raise CheckpointError(f"{path} has squash {squash!r}; expected one of {sorted(SQUASH)}.")
    act, obs = a["W"].shape if a["W"].ndim == 2 else (-1, -1)
    shapes = {"W": (act, obs), "obs_mean": (obs,), "obs_std": (obs,), "action_low": (act,),
              "action_high": (act,), "normalizer_mean": (obs,), "normalizer_m2": (obs,)}
    wrong = [f"{k} has shape {a[k].shape}" for k, shape in shapes.items() if a[k].shape != shape]
    if act < 1 or obs < 1 or wrong:
        raise CheckpointError(
            f"{path} has arrays of inconsistent shapes ({'; '.join(wrong) or 'W is empty'}): "
            "expected W of shape (actions, observations), obs_mean, obs_std, normalizer_mean "
            "and normalizer_m2 of (observations,), action_low and action_high of (actions,).")
    normalizer = Normalizer(count, a["normalizer_mean"], a["normalizer_m2"])
    applied = (normalizer.shift, normalizer.std)
    if not all(np.array_equal(x, a[k]) for x, k in zip(applied, ("obs_mean", "obs_std"), strict=True)):
        raise CheckpointError(
            f"{path}: obs_mean and obs_std disagree with the normalizer's statistics "
            "(normalizer_count, normalizer_mean, normalizer_m2) they are computed from; the file "
            "was edited. Export the policy again with `bps export`.")
    policy = LinearPolicy(a["W"].ravel(), normalizer, a["action_low"], a["action_high"],
                          squash)  # type: ignore[arg-type]
    metadata = {k: v for k, v in values.items() if k not in (*ARRAYS, "normalizer_count")}
    return policy, metadata


def read_values(path: Path) -> dict[str, Any]:
    """The file's values as written: arrays, numbers, strings and (metadata) dictionaries."""
    try:
        if path.suffix == ".json":
            values = json.loads(path.read_text())
            if not isinstance(values, dict):
                raise ValueError("expected a JSON object")
            for key in BOUNDS:
                if isinstance(values.get(key), list):
                    sign = -1.0 if key.endswith("low") else 1.0
                    values[key] = [sign * np.inf if v is None else v for v in values[key]]
            return values
        with np.load(path, allow_pickle=False) as f:
            values = {k: f[k] for k in f.files}
    except (OSError, ValueError, EOFError) as e:
        raise CheckpointError(
            f"Cannot read {path}: {e}. Expected a policy written by `bps export` (.npz or "
            ".json).") from e
    out: dict[str, Any] = {}
    for key, value in values.items():
        if value.dtype.kind == "U":
            text = str(value)
            out[key] = json.loads(text) if key in NESTED else text
        elif value.ndim == 0:
            out[key] = value.item()
        else:
            out[key] = value
    return out


def plain_actions(arrays: dict[str, Any], states: np.ndarray) -> np.ndarray:
    """Actions for `states` (`b x o`) computed from the file's arrays alone, as a controller
    that knows nothing of BPS computes them."""
    z = ((states - np.asarray(arrays["obs_mean"])) / np.asarray(arrays["obs_std"])) \
        @ np.asarray(arrays["W"]).T
    u = np.tanh(z) if arrays["squash"] == "tanh" else np.clip(z, -1.0, 1.0)
    low, high = np.asarray(arrays["action_low"]), np.asarray(arrays["action_high"])
    return low + (high - low) / 2 * (u + 1)
