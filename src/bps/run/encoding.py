"""A tree of state dicts as JSON and arrays, and back.

`encode` turns the tree into a JSON value and the arrays it names; `decode` rebuilds it. Arrays
and tensors become `.npy` members (a tensor keeps its dtype and comes back as a tensor; an array
met twice is stored once and comes back shared); tuples, NumPy scalars and torch dtypes are
tagged. Value objects are stored by their fields and rebuilt from `VALUE_TYPES`, a fixed table
of classes whose constructors only store what they are given: a name outside it is refused,
never imported. A tagged node is a JSON object whose one key (two for `$scalar` and `$value`)
begins with `$`; state dicts never use such keys.
"""

from __future__ import annotations

import dataclasses
import importlib
import io
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

from bps.errors import CheckpointError

VALUE_TYPES: dict[str, tuple[str, str]] = {
    "Normalizer": ("bps.policies.normalizer", "Normalizer"),
    "LinearPolicy": ("bps.policies.linear", "LinearPolicy"),
    "MLPPolicy": ("bps.policies.mlp", "MLPPolicy"),
    "PolicyForm": ("bps.policies.torch_form", "PolicyForm"),
    "Episode": ("bps.envs.rollout", "Episode"),
    "Transitions": ("bps.envs.rollout", "Transitions"),
    "Hyperparameters": ("bps.gp.fit", "Hyperparameters"),
    "Request": ("bps.methods.base", "Request"),
    "EvalJob": ("bps.envs.evaluator", "EvalJob"),
    "Estimate": ("bps.run.reevaluation", "Estimate"),
    "StateSample": ("bps.critics.state_sample", "StateSample"),
    "CenterReturns": ("bps.critics.targets", "CenterReturns"),
    "Point": ("bps.methods.window", "Point"),
    "CriticPoint": ("bps.methods.window", "CriticPoint"),
    "Center": ("bps.methods.take_back", "Center"),
    "CenterData": ("bps.methods.abs_state", "CenterData"),
}
"""The value classes a state tree may hold, by the name stored in the file: NamedTuples and
frozen dataclasses of values, whose constructors only store their fields."""

ADDED_FIELDS: dict[str, dict[str, Any]] = {
    "LinearPolicy": {"hidden": 0},
    "PolicyForm": {"hidden": 0},
}
"""Fields that a value class gained after the checkpoints of this format were first written,
with the value that a checkpoint without them means (0 hidden units: the linear policy). Any
other missing field is refused."""

SCALAR_TYPES = ("float64", "float32", "int64", "int32", "uint64", "uint32", "bool")
"""The NumPy scalar types a state tree may hold (they differ from Python's in arithmetic)."""

TORCH_DTYPES = ("float32", "float64")
"""The torch dtypes a state tree may name (a policy form's, a critic ensemble's)."""

_NAMES = {spec: name for name, spec in VALUE_TYPES.items()}

Arrays = dict[str, bytes]
"""Member name → the bytes of a `.npy` file."""


def _torch() -> Any:
    return sys.modules.get("torch")  # no tensor exists unless torch was imported


def _npy(a: np.ndarray) -> bytes:
    out = io.BytesIO()
    np.save(out, a, allow_pickle=False)
    return out.getvalue()


class _Encoder:
    def __init__(self) -> None:
        self.arrays: Arrays = {}
        self.names: dict[int, str] = {}
        self.kept: list[Any] = []  # the encoded arrays stay alive, so that their ids stay unique

    def member(self, a: Any, as_array: Callable[[Any], np.ndarray]) -> str:
        name = self.names.get(id(a))
        if name is None:
            name = self.names[id(a)] = f"arrays/{len(self.arrays)}.npy"
            self.arrays[name] = _npy(as_array(a))
            self.kept.append(a)
        return name

    def __call__(self, x: Any) -> Any:
        torch = _torch()
        if x is None or isinstance(x, bool | int | str) and not isinstance(x, np.generic):
            return x
        if isinstance(x, np.generic):
            kind = np.dtype(type(x)).name
            if kind not in SCALAR_TYPES:
                raise TypeError(f"a NumPy {kind} scalar cannot be stored in a checkpoint")
            return {"$scalar": kind, "value": x.item()}
        if isinstance(x, float):
            return x
        if isinstance(x, np.ndarray):
            return {"$array": self.member(x, lambda a: a)}
        if torch is not None and isinstance(x, torch.Tensor):
            return {"$tensor": self.member(x, lambda t: t.detach().cpu().numpy())}
        if torch is not None and isinstance(x, torch.dtype):
            dtype = str(x).removeprefix("torch.")
            if dtype not in TORCH_DTYPES:
                raise TypeError(f"the torch dtype {x} cannot be stored in a checkpoint")
            return {"$dtype": dtype}
        name = _NAMES.get((type(x).__module__, type(x).__qualname__))
        if name is not None:
            return {"$value": name, "fields": {f: self(v) for f, v in _fields(x).items()}}
        if isinstance(x, tuple) and not hasattr(x, "_fields"):
            return {"$tuple": [self(v) for v in x]}
        if isinstance(x, list):
            return [self(v) for v in x]
        if isinstance(x, dict):
            for k in x:
                if not isinstance(k, str) or k.startswith("$"):
                    raise TypeError(f"state dict key {k!r}: keys are strings not starting with $")
            return {k: self(v) for k, v in x.items()}
        raise TypeError(f"a {type(x).__module__}.{type(x).__qualname__} cannot be stored in a "
                        "checkpoint: give its class a state_dict, or add it to VALUE_TYPES")


def _fields(x: Any) -> dict[str, Any]:
    if dataclasses.is_dataclass(x):
        return {f.name: getattr(x, f.name) for f in dataclasses.fields(x)}
    return dict(x._asdict())


def encode(tree: Any) -> tuple[Any, Arrays]:
    """The JSON value of `tree` and the `.npy` members it names."""
    encoder = _Encoder()
    return encoder(tree), encoder.arrays


def value_type(name: str) -> type:
    """The class stored as `name`; CheckpointError for a name outside VALUE_TYPES."""
    if name not in VALUE_TYPES:
        raise CheckpointError(f"the state names the type {name!r}, which is not among the value "
                              f"types a BPS checkpoint holds ({', '.join(VALUE_TYPES)})")
    module, cls = VALUE_TYPES[name]
    return getattr(importlib.import_module(module), cls)  # type: ignore[no-any-return]


class _Decoder:
    def __init__(self, read: Callable[[str], bytes]) -> None:
        self.read = read
        self.loaded: dict[tuple[str, str], Any] = {}

    def member(self, kind: str, name: Any) -> Any:
        if not isinstance(name, str):
            raise CheckpointError(f"a {kind} node names {name!r}, expected a member name")
        key = (kind, name)
        if key not in self.loaded:
            try:
                a = np.load(io.BytesIO(self.read(name)), allow_pickle=False)
            except KeyError as e:
                raise CheckpointError(f"the state names the array {name!r}, which the file "
                                      "does not hold") from e
            except ValueError as e:
                raise CheckpointError(f"the array {name!r} is not a plain .npy array ({e})") from e
            if not isinstance(a, np.ndarray) or a.dtype.hasobject:
                raise CheckpointError(f"the array {name!r} is not a plain .npy array")
            a = np.array(a)  # writable, and owned
            if kind == "$tensor":
                import torch

                a = torch.from_numpy(a)
            self.loaded[key] = a
        return self.loaded[key]

    def __call__(self, x: Any) -> Any:
        if isinstance(x, list):
            return [self(v) for v in x]
        if not isinstance(x, dict):
            return x
        tags = [k for k in x if k.startswith("$")]
        if not tags:
            return {k: self(v) for k, v in x.items()}
        tag = tags[0]
        expected = {"$scalar": {"$scalar", "value"}, "$value": {"$value", "fields"}}.get(tag, {tag})
        if set(x) != expected:
            raise CheckpointError(f"a state node has the keys {sorted(x)}, expected {sorted(expected)}")
        if tag in ("$array", "$tensor"):
            return self.member(tag, x[tag])
        if tag == "$tuple":
            if not isinstance(x[tag], list):
                raise CheckpointError("a $tuple node holds no list")
            return tuple(self(v) for v in x[tag])
        if tag == "$scalar":
            if x[tag] not in SCALAR_TYPES or isinstance(x["value"], dict | list | str):
                raise CheckpointError(f"the scalar {x!r} is not one of {SCALAR_TYPES}")
            return np.dtype(x[tag]).type(x["value"])
        if tag == "$dtype":
            if x[tag] not in TORCH_DTYPES:
                raise CheckpointError(f"the torch dtype {x[tag]!r} is not one of {TORCH_DTYPES}")
            import torch

            return getattr(torch, x[tag])
        if tag == "$value":
            return self.value(x["$value"], x["fields"])
        raise CheckpointError(f"a state node is tagged {tag!r}, which BPS does not write")

    def value(self, name: Any, fields: Any) -> Any:
        cls = value_type(name if isinstance(name, str) else repr(name))
        expected = ([f.name for f in dataclasses.fields(cls)] if dataclasses.is_dataclass(cls)
                    else list(cls._fields))  # type: ignore[attr-defined]
        if isinstance(fields, dict):
            fields = {**{k: v for k, v in ADDED_FIELDS.get(name, {}).items() if k not in fields},
                      **fields}
        if not isinstance(fields, dict) or sorted(fields) != sorted(expected):
            found = sorted(fields) if isinstance(fields, dict) else type(fields).__name__
            raise CheckpointError(f"the {name} in the state has the fields {found}, expected "
                                  f"{expected}")
        return cls(**{k: self(v) for k, v in fields.items()})


def decode(value: Any, read: Callable[[str], bytes]) -> Any:
    """The tree `encode` gave `value` for; `read(name)` gives the bytes of a named member."""
    return _Decoder(read)(value)
