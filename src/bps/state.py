"""State dicts: what a stateful object saves, as plain values, and how it takes them back.

An object's `state_dict()` returns a dict of plain values (numbers, strings, None), NumPy arrays,
tensors, value objects (`bps.run.encoding.VALUE_TYPES`), lists, tuples and str-keyed dicts of
them, and the state dicts of its components. `load_state_dict(state)` restores it on an object
built from the same configuration; the helpers here check what arrives and raise
CheckpointError naming the part that does not fit.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

import numpy as np

from bps.errors import CheckpointError

if TYPE_CHECKING:
    import torch

    from bps.policies.normalizer import Normalizer
    from bps.policies.saved import Policy
    from bps.policies.shape import PolicyShape

State = dict[str, Any]


def check_keys(state: Any, expected: Iterable[str], owner: str) -> State:
    """`state`, checked to be a dict with exactly the keys `expected`."""
    expected = list(expected)
    if not isinstance(state, dict):
        raise CheckpointError(f"the state of {owner} is a {type(state).__name__}, expected a "
                              f"dict with the keys {expected}")
    missing = [k for k in expected if k not in state]
    extra = sorted(str(k) for k in state if k not in expected)
    if missing or extra:
        found = " and ".join(([f"lacks {missing}"] if missing else [])
                             + ([f"has the unexpected keys {extra}"] if extra else []))
        raise CheckpointError(f"the state of {owner} {found} (expected exactly {expected})")
    return state


def _shape_fits(shape: tuple[int, ...], expected: tuple[int | None, ...]) -> bool:
    return len(shape) == len(expected) and all(e is None or s == e
                                               for s, e in zip(shape, expected, strict=True))


def _shown(expected: tuple[int | None, ...]) -> str:
    return "(" + ", ".join("any" if e is None else str(e) for e in expected) + ")"


def array(value: Any, shape: tuple[int | None, ...], owner: str,
          dtype: Any = np.float64) -> np.ndarray:
    """`value`, checked to be a NumPy array of `dtype` whose shape is `shape` (None: any size)."""
    if not isinstance(value, np.ndarray) or value.dtype != np.dtype(dtype) \
            or not _shape_fits(value.shape, shape):
        found = (f"a {value.dtype} array of shape {value.shape}" if isinstance(value, np.ndarray)
                 else f"a {type(value).__name__}")
        raise CheckpointError(f"{owner} is {found}, expected a {np.dtype(dtype)} array of shape "
                              f"{_shown(shape)}")
    return value


def tensor(value: Any, shape: tuple[int | None, ...], owner: str,
           dtype: torch.dtype | None = None) -> torch.Tensor:
    """`value`, checked to be a tensor (of `dtype`, when given) whose shape is `shape`."""
    import torch

    if not isinstance(value, torch.Tensor) or (dtype is not None and value.dtype != dtype) \
            or not _shape_fits(tuple(value.shape), shape):
        found = (f"a {value.dtype} tensor of shape {tuple(value.shape)}"
                 if isinstance(value, torch.Tensor) else f"a {type(value).__name__}")
        kind = "a tensor" if dtype is None else f"a {dtype} tensor"
        raise CheckpointError(f"{owner} is {found}, expected {kind} of shape {_shown(shape)}")
    return value


def instance(value: Any, kind: type | tuple[type, ...], owner: str) -> Any:
    """`value`, checked to be of the type (or types) `kind`."""
    if not isinstance(value, kind) or (isinstance(value, bool) and bool not in
                                       (kind if isinstance(kind, tuple) else (kind,))):
        names = [k.__name__ for k in (kind if isinstance(kind, tuple) else (kind,))]
        raise CheckpointError(f"{owner} is a {type(value).__name__}, expected {' or '.join(names)}")
    return value


def normalizer(value: Any, obs_dim: int, owner: str) -> Normalizer:
    """`value`, checked to be a Normalizer of observations with `obs_dim` numbers."""
    from bps.policies.normalizer import Normalizer

    instance(value, Normalizer, owner)
    array(value.mean, (obs_dim,), f"{owner}.mean")
    array(value.m2, (obs_dim,), f"{owner}.m2")
    return value


def policy(value: Any, shape: PolicyShape, owner: str) -> Policy:
    """`value`, checked to be a policy of `shape` (a linear one, or with its hidden layer), or a
    deep-RL run's MLP actor from `shape.obs` observations to `shape.act` actions."""
    from bps.policies.linear import LinearPolicy
    from bps.policies.mlp import MLPPolicy

    obs_dim, act_dim = shape.obs, shape.act
    instance(value, (LinearPolicy, MLPPolicy), owner)
    if isinstance(value, LinearPolicy):
        if instance(value.hidden, int, f"{owner}.hidden") != shape.hidden:
            raise CheckpointError(f"{owner} has {value.hidden} hidden units, expected "
                                  f"{shape.hidden} (policy.hidden)")
        array(value.theta, (shape.dim,), f"{owner}.theta")
        normalizer(value.normalizer, obs_dim, f"{owner}.normalizer")
    elif (value.obs_dim, value.act_dim) != (obs_dim, act_dim):
        raise CheckpointError(f"{owner} maps {value.obs_dim} observations to {value.act_dim} "
                              f"actions, expected {obs_dim} to {act_dim}")
    array(value.action_low, (act_dim,), f"{owner}.action_low")
    array(value.action_high, (act_dim,), f"{owner}.action_high")
    return value


def rng_state(rng: np.random.Generator) -> State:
    """A NumPy generator's state (its bit generator's, a dict of ints and a name)."""
    return dict(rng.bit_generator.state)


def load_rng_state(rng: np.random.Generator, state: Any, owner: str) -> None:
    try:
        rng.bit_generator.state = state
    except (TypeError, ValueError, KeyError) as e:
        raise CheckpointError(f"{owner} is not the state of a {type(rng.bit_generator).__name__} "
                              f"generator ({e})") from e


def torch_generator_state(generator: torch.Generator) -> np.ndarray:
    """A torch generator's state, as the uint8 array `get_state` gives."""
    return generator.get_state().numpy().copy()


def load_torch_generator_state(generator: torch.Generator, state: Any, owner: str) -> None:
    import torch

    array(state, (None,), owner, np.uint8)
    try:
        generator.set_state(torch.from_numpy(state))
    except RuntimeError as e:
        raise CheckpointError(f"{owner} is not the state of a torch generator ({e})") from e


def module_state(module: torch.nn.Module) -> State:
    """A module's parameters and buffers by name (detached copies)."""
    return {name: t.detach().clone() for name, t in module.state_dict().items()}


def load_module_state(module: torch.nn.Module, state: Any, owner: str) -> None:
    check_keys(state, module.state_dict().keys(), owner)
    for name, current in module.state_dict().items():
        tensor(state[name], tuple(current.shape), f"{owner}.{name}", current.dtype)
    module.load_state_dict(state, strict=True)


def optimizer_state(optimizer: torch.optim.Optimizer) -> State:
    """A torch optimizer's `state_dict()`, with its per-parameter states in a list (index: the
    parameter's position; None where a parameter has no state yet)."""
    d = optimizer.state_dict()
    count = sum(len(group["params"]) for group in d["param_groups"])
    per_parameter = [None if i not in d["state"] else
                     {k: v.detach().clone() if hasattr(v, "detach") else v
                      for k, v in d["state"][i].items()} for i in range(count)]
    return {"state": per_parameter, "param_groups": [dict(g) for g in d["param_groups"]]}


def load_optimizer_state(optimizer: torch.optim.Optimizer, state: Any, owner: str) -> None:
    """Restore `optimizer_state`'s dict; each state tensor must have its parameter's shape."""
    import torch

    check_keys(state, ("state", "param_groups"), owner)
    params = [p for group in optimizer.param_groups for p in group["params"]]
    per_parameter = instance(state["state"], list, f"{owner}.state")
    if len(per_parameter) != len(params):
        raise CheckpointError(f"{owner} holds the state of {len(per_parameter)} parameters, "
                              f"expected {len(params)}")
    for i, (entry, p) in enumerate(zip(per_parameter, params, strict=True)):
        if entry is None:
            continue
        instance(entry, dict, f"{owner}.state[{i}]")
        for key, value in entry.items():
            if isinstance(value, torch.Tensor) and value.dim() > 0:
                tensor(value, tuple(p.shape), f"{owner}.state[{i}].{key}", p.dtype)
    groups = instance(state["param_groups"], list, f"{owner}.param_groups")
    try:
        optimizer.load_state_dict({"state": {i: e for i, e in enumerate(per_parameter)
                                             if e is not None},
                                   "param_groups": groups})
    except (KeyError, TypeError, ValueError, RuntimeError) as e:
        raise CheckpointError(f"{owner} is not the state of this optimizer ({e})") from e
