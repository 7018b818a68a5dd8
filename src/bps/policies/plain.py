"""A policy as plain arrays in a `.npz` or `.json` file, which need nothing of BPS.

The file holds what a controller computes, a = low + (high − low)/2 · (squash(W (s − μ)/σ) + 1),
as the arrays `W` (`a x o`), `obs_mean` μ and `obs_std` σ (`o`), `action_low`/`action_high`
(`a`) and the text `squash` (tanh or clip), and beside them the normalizer's running statistics
(`normalizer_count`, `normalizer_mean`, `normalizer_m2`), from which `--init-policy` goes on.
A policy with a hidden layer of H units computes squash(W2 tanh(W1 (s − μ)/σ + b1)) instead,
and its file holds `W1` (`H x o`), `b1` (`H`), `W2` (`a x H`) and the number `hidden` in place of
`W`: layout version 2 (a linear policy is still written in layout 1, which every BPS reads).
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

FORMAT, VERSION = "bps-linear-policy", 2
"""The value of the files' `format` key, and the newest layout's version (a change bumps it):
1 holds `W`, 2 the hidden layer's `W1`, `b1`, `W2` and `hidden`."""
LINEAR_VERSION = 1
"""The layout of a linear policy's file."""
COMMON = ("obs_mean", "obs_std", "action_low", "action_high", "normalizer_mean",
          "normalizer_m2")
MAPS = {1: ("W",), 2: ("W1", "b1", "W2")}
"""The arrays of each layout's map from the normalized observation to the pre-squash action."""
ARRAYS = ("W", "W1", "b1", "W2", *COMMON)
"""The numeric arrays a policy file may hold; `normalizer_count` (and `hidden`) is a number,
`squash` a text."""
NESTED = ("env_kwargs", "env")
"""Metadata that are dictionaries: JSON objects in a .json, JSON text in a .npz."""
BOUNDS = ("observation_low", "observation_high")
"""Metadata arrays that may hold ±inf (null in a .json)."""


def plain_arrays(policy: LinearPolicy) -> dict[str, Any]:
    """The policy's arrays: the controller's (μ and σ as the normalizer applies them) and the
    normalizer's running statistics."""
    n = policy.normalizer
    if policy.hidden:
        W1, b1, W2 = policy.shape.layers(np.asarray(policy.theta, np.float64))
        maps: dict[str, Any] = {"version": VERSION, "hidden": policy.hidden, "W1": W1,
                                "b1": b1, "W2": W2}
    else:
        maps = {"version": LINEAR_VERSION, "W": policy.W}
    return {"format": FORMAT, **maps, "obs_mean": n.shift,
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
    if not isinstance(version, int) or version not in MAPS:
        raise CheckpointError(
            f"{path} has layout version {version!r}; this BPS reads versions "
            f"{', '.join(map(str, MAPS))}. Export it again with this BPS, or read it with the BPS "
            "that wrote it.")
    names = (*MAPS[version], *COMMON)
    missing = [k for k in (*names, "normalizer_count", "squash", *(("hidden",) * (version > 1)))
               if k not in values]
    if missing:
        raise CheckpointError(f"{path} lacks {', '.join(missing)}: it is not a complete "
                              "export. Export the policy again with `bps export`.")
    try:
        a = {k: np.asarray(values[k], dtype=np.float64) for k in names}
        count = float(values["normalizer_count"])
    except (TypeError, ValueError) as e:
        raise CheckpointError(f"{path} holds a non-numeric policy array ({e}); export the policy "
                              "again with `bps export`.") from e
    squash = str(values["squash"])
    if squash not in SQUASH:
        raise CheckpointError(f"{path} has squash {squash!r}; expected one of {sorted(SQUASH)}.")
    hidden = values.get("hidden", 0) if version > 1 else 0
    if not isinstance(hidden, int) or isinstance(hidden, bool) or (version > 1 and hidden < 1):
        raise CheckpointError(f"{path} has hidden {hidden!r}; expected a whole number ≥ 1 (the "
                              "hidden layer's units). Export the policy again with `bps export`.")
    first = a["W"] if version == 1 else a["W1"]
    last = a["W"] if version == 1 else a["W2"]
    act = last.shape[0] if last.ndim == 2 else -1
    obs = first.shape[1] if first.ndim == 2 else -1
    shapes = {"obs_mean": (obs,), "obs_std": (obs,), "action_low": (act,),
              "action_high": (act,), "normalizer_mean": (obs,), "normalizer_m2": (obs,),
              **({"W": (act, obs)} if version == 1 else
                 {"W1": (hidden, obs), "b1": (hidden,), "W2": (act, hidden)})}
    wrong = [f"{k} has shape {a[k].shape}" for k, shape in shapes.items() if a[k].shape != shape]
    if act < 1 or obs < 1 or wrong:
        maps = ("W of shape (actions, observations)" if version == 1 else
                "W1 of shape (hidden, observations), b1 of (hidden,), W2 of (actions, hidden)")
        raise CheckpointError(
            f"{path} has arrays of inconsistent shapes ({'; '.join(wrong) or 'W is empty'}): "
            f"expected {maps}, obs_mean, obs_std, normalizer_mean "
            "and normalizer_m2 of (observations,), action_low and action_high of (actions,).")
    normalizer = Normalizer(count, a["normalizer_mean"], a["normalizer_m2"])
    applied = (normalizer.shift, normalizer.std)
    if not all(np.array_equal(x, a[k]) for x, k in zip(applied, ("obs_mean", "obs_std"), strict=True)):
        raise CheckpointError(
            f"{path}: obs_mean and obs_std disagree with the normalizer's statistics "
            "(normalizer_count, normalizer_mean, normalizer_m2) they are computed from; the file "
            "was edited. Export the policy again with `bps export`.")
    theta = np.concatenate([a[k].ravel() for k in MAPS[version]])
    policy = LinearPolicy(theta, normalizer, a["action_low"], a["action_high"],
                          squash, hidden)  # type: ignore[arg-type]
    metadata = {k: v for k, v in values.items()
                if k not in (*ARRAYS, "normalizer_count", "hidden")}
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
    s = (states - np.asarray(arrays["obs_mean"])) / np.asarray(arrays["obs_std"])
    if "W1" in arrays:
        W1, b1, W2 = (np.asarray(arrays[k]) for k in ("W1", "b1", "W2"))
        z = np.tanh(s @ W1.T + b1) @ W2.T
    else:
        z = s @ np.asarray(arrays["W"]).T
    u = np.tanh(z) if arrays["squash"] == "tanh" else np.clip(z, -1.0, 1.0)
    low, high = np.asarray(arrays["action_low"]), np.asarray(arrays["action_high"])
    return low + (high - low) / 2 * (u + 1)
