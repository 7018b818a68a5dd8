"""The state of a Stable-Baselines3 off-policy learner as plain values and NumPy arrays, and back.

Stable-Baselines3 saves a model as a zip whose data part is cloudpickled, so loading it may run
code. BPS never loads that: a checkpoint holds what `algorithm_state` returns (the networks' and
optimizers' state dicts and the learned variables as arrays, the filled part of the replay buffer,
the counters and the generators' states), and `load_algorithm_state` copies it into a learner
built afresh from the run's configuration.

SB3 draws from the process-wide generators (NumPy's legacy one for minibatches and TD3's action
noise, torch's for SAC's actions and the networks' initial weights). `GlobalRandomness` holds
them as the method's own: inside `scope()` they are the method's, outside the process's are
left as they were, so a method's numbers do not depend on what else ran in the process.
"""

from __future__ import annotations

import random
from collections.abc import Iterator
from contextlib import contextmanager
from functools import reduce
from typing import Any

import numpy as np
import torch

from bps.errors import CheckpointError

State = dict[str, Any]

REPLAY_FIELDS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")
COUNTERS = ("num_timesteps", "_n_updates", "_episode_num")


def global_rng_state() -> State:
    """The states of NumPy's legacy generator, torch's CPU generator and Python's `random`."""
    version, internal, gauss = random.getstate()
    return {"numpy": np.random.get_state(legacy=False),
            "torch": torch.get_rng_state().numpy().copy(),
            "python": {"version": version, "internal": list(internal), "gauss": gauss}}


def set_global_rng_state(state: State) -> None:
    try:
        np.random.set_state(state["numpy"])
        torch.set_rng_state(torch.from_numpy(np.array(state["torch"], dtype=np.uint8)))
        py = state["python"]
        random.setstate((int(py["version"]), tuple(int(v) for v in py["internal"]), py["gauss"]))
    except (KeyError, TypeError, ValueError, RuntimeError) as e:
        raise CheckpointError(f"the generators' state in the checkpoint is not one this NumPy, "
                              f"torch and Python take ({type(e).__name__}: {e})") from e


class GlobalRandomness:
    """The process-wide generators as one method's own; `state` is None until a scope ends."""

    def __init__(self, state: State | None = None) -> None:
        self.state = state

    @contextmanager
    def scope(self) -> Iterator[None]:
        """Put the method's generators in place (as they are, the first time), and keep
        theirs and restore the process's on leaving."""
        outside = global_rng_state()
        if self.state is not None:
            set_global_rng_state(self.state)
        try:
            yield
        finally:
            self.state = global_rng_state()
            set_global_rng_state(outside)


def _attribute(model: Any, name: str) -> Any:
    return reduce(getattr, name.split("."), model)


def _arrays(tree: Any) -> Any:
    """Tensors as NumPy arrays (copies), dict keys as strings, through dicts, lists and tuples."""
    if isinstance(tree, torch.Tensor):
        return tree.detach().cpu().numpy().copy()
    if isinstance(tree, dict):
        return {str(k): _arrays(v) for k, v in tree.items()}
    if isinstance(tree, list | tuple):
        return type(tree)(_arrays(v) for v in tree)
    return tree


def _optimizer_state(optimizer: torch.optim.Optimizer) -> State:
    """An optimizer's state dict with its per-parameter states as a list (None: no state yet)."""
    d = optimizer.state_dict()
    count = sum(len(group["params"]) for group in d["param_groups"])
    return {"state": [_arrays(d["state"][i]) if i in d["state"] else None for i in range(count)],
            "param_groups": _arrays(d["param_groups"])}


def _load_optimizer_state(optimizer: torch.optim.Optimizer, state: State) -> None:
    tensors = {i: {k: torch.from_numpy(np.array(v)) if isinstance(v, np.ndarray) else v
                   for k, v in entry.items()}
               for i, entry in enumerate(state["state"]) if entry is not None}
    optimizer.load_state_dict({"state": tensors, "param_groups": state["param_groups"]})


def _load_module_state(module: torch.nn.Module, state: State) -> None:
    expected = module.state_dict()
    if sorted(state) != sorted(expected):
        raise ValueError(f"it holds the tensors {sorted(state)[:4]}…, expected {sorted(expected)[:4]}…")
    tensors = {}
    for name, current in expected.items():
        value = state[name]
        if not isinstance(value, np.ndarray) or value.shape != tuple(current.shape) \
                or value.dtype != torch.empty(0, dtype=current.dtype).numpy().dtype:
            raise ValueError(f"{name} is not a {current.dtype} array of shape "
                             f"{tuple(current.shape)}")
        tensors[name] = torch.from_numpy(np.array(value))
    module.load_state_dict(tensors, strict=True)


def _replay_state(buffer: Any) -> State:
    """The filled rows of the replay buffer (views, not copies) and where it writes next."""
    rows = buffer.buffer_size if buffer.full else buffer.pos
    return {"pos": int(buffer.pos), "full": bool(buffer.full),
            **{name: getattr(buffer, name)[:rows] for name in REPLAY_FIELDS}}


def _load_replay_state(buffer: Any, state: State) -> None:
    rows = buffer.buffer_size if state["full"] else int(state["pos"])
    if not 0 <= int(state["pos"]) < buffer.buffer_size:
        raise ValueError(f"the write position {state['pos']} lies outside a buffer of "
                         f"{buffer.buffer_size}")
    for name in REPLAY_FIELDS:
        target, value = getattr(buffer, name), state[name]
        if not isinstance(value, np.ndarray) or value.shape != (rows, *target.shape[1:]) \
                or value.dtype != target.dtype:
            raise ValueError(f"replay {name} is not a {target.dtype} array of shape "
                             f"{(rows, *target.shape[1:])}")
        target[:rows] = value
    buffer.pos, buffer.full = int(state["pos"]), bool(state["full"])


def algorithm_state(model: Any) -> State:
    """What an off-policy SB3 learner (SAC, TD3) has learned and drawn, as plain values and
    arrays. Its environment is not in it: the caller rebuilds that (see `SelfPlayedEpisodes`)."""
    module_names, variable_names = model._get_torch_save_params()
    modules = {}
    for name in module_names:
        part = _attribute(model, name)
        modules[name] = (_optimizer_state(part) if isinstance(part, torch.optim.Optimizer)
                         else _arrays(part.state_dict()))
    return {"modules": modules,
            "variables": {name: _arrays(_attribute(model, name)) for name in variable_names},
            "replay": _replay_state(model.replay_buffer),
            "counters": {name: int(getattr(model, name)) for name in COUNTERS},
            "action_space": dict(model.action_space.np_random.bit_generator.state)}


def load_algorithm_state(model: Any, state: Any, owner: str) -> None:
    """Copy `algorithm_state`'s state into `model`, a learner built from the same configuration;
    CheckpointError naming `owner` if it does not fit."""
    try:
        module_names, variable_names = model._get_torch_save_params()
        if sorted(state["modules"]) != sorted(module_names) \
                or sorted(state["variables"]) != sorted(variable_names):
            raise ValueError(f"it holds {sorted(state['modules'])} and "
                             f"{sorted(state['variables'])}, expected {sorted(module_names)} "
                             f"and {sorted(variable_names)}")
        for name in module_names:
            part = _attribute(model, name)
            if isinstance(part, torch.optim.Optimizer):
                _load_optimizer_state(part, state["modules"][name])
            else:
                _load_module_state(part, state["modules"][name])
        for name in variable_names:
            target, value = _attribute(model, name), state["variables"][name]
            if not isinstance(value, np.ndarray) or value.shape != tuple(target.shape):
                raise ValueError(f"{name} is not an array of shape {tuple(target.shape)}")
            with torch.no_grad():  # in place: the optimizers hold this very tensor
                target.copy_(torch.from_numpy(np.array(value, dtype=np.float32)))
        _load_replay_state(model.replay_buffer, state["replay"])
        for name in COUNTERS:
            setattr(model, name, int(state["counters"][name]))
        model.action_space.np_random.bit_generator.state = state["action_space"]
    except (KeyError, TypeError, ValueError, RuntimeError, AttributeError) as e:
        raise CheckpointError(f"the state of {owner} in the checkpoint does not fit the learner "
                              f"this configuration builds ({type(e).__name__}: {e})") from e
