"""ABS's state as a checkpoint holds it: its center data, the checks of the critics' data a
restored state brings, and the advantage means and the advantages they share, each stored once
and named by index."""

from __future__ import annotations

from typing import Any, NamedTuple

import torch

from bps.critics.advantage_mean import AdvantageMean, CenterAdvantages
from bps.critics.ensemble import CriticEnsemble
from bps.critics.state_sample import StateSample
from bps.critics.targets import CenterReturns
from bps.errors import CheckpointError
from bps.methods.window import CriticPoint, checked_point
from bps.state import State, array, check_keys, instance, normalizer, tensor


class CenterData(NamedTuple):
    """A center measurement as m_θ uses it: its states, its Ĵ and, with
    --abs.center-return-fraction, its rollouts' returns for the TD targets."""

    sample: StateSample
    objective: float
    returns: CenterReturns | None


class AdvantageMeans(NamedTuple):
    """ABS's advantage means: m_θ, the GP's (m_θ, or the one it was fitted with before the
    critics moved on) and the advantages A_k(x) on the center's states, which they may share."""

    mean: AdvantageMean | None
    gp_mean: Any  # an AdvantageMean, or None without a GP
    advantages: CenterAdvantages | None


def advantage_means_state(means: AdvantageMeans) -> State:
    """The advantage means and the center advantages as a state stores them: each object
    once, named by its index wherever it is used."""
    distinct_means = _distinct([means.mean, means.gp_mean])
    tables = _distinct([means.advantages, *[m.advantages for m in distinct_means]])
    return {"center_advantages": [t.state_dict() for t in tables],
            "advantage_means": [{**m.state_dict(), "advantages": _index(tables, m.advantages)}
                                for m in distinct_means],
            "mean": _index(distinct_means, means.mean),
            "gp_mean": _index(distinct_means, means.gp_mean),
            "advantages": _index(tables, means.advantages)}


def restored_advantage_means(state: State, ensemble: CriticEnsemble,
                             policy_dim: int) -> AdvantageMeans:
    """The advantage means of `advantage_means_state`'s keys of a state, shared as they were."""
    tables = [CenterAdvantages.from_state_dict(t, ensemble, policy_dim)
              for t in instance(state["center_advantages"], list, "center_advantages")]
    means = []
    for i, m in enumerate(instance(state["advantage_means"], list, "advantage_means")):
        m = check_keys(m, ("w", "center_return", "offset", "advantages"), f"advantage_means[{i}]")
        shared = _entry(tables, m["advantages"], f"advantage_means[{i}].advantages")
        means.append(AdvantageMean.from_state_dict(
            {k: v for k, v in m.items() if k != "advantages"}, shared))
    return AdvantageMeans(_entry(means, state["mean"], "mean"),
                          _entry(means, state["gp_mean"], "gp_mean"),
                          _entry(tables, state["advantages"], "advantages"))


def _distinct(items: list[Any]) -> list[Any]:
    """The objects among `items` (None left out), each once, in order."""
    out: list[Any] = []
    for item in items:
        if item is not None and not any(item is o for o in out):
            out.append(item)
    return out


def _index(items: list[Any], item: Any) -> int | None:
    """The position of the object `item` among `items` (None: None)."""
    return None if item is None else next(i for i, o in enumerate(items) if o is item)


def _entry(items: list[Any], position: Any, owner: str) -> Any:
    """The entry a state's `position` names (None: none)."""
    if position is None:
        return None
    if not isinstance(position, int) or isinstance(position, bool) \
            or not 0 <= position < len(items):
        raise CheckpointError(f"{owner} is {position!r}, expected an index below {len(items)}")
    return items[position]


def stacked(rows: list[torch.Tensor], ensemble: CriticEnsemble) -> torch.Tensor:
    """`rows` (each `e`) as one `n x e` tensor."""
    if not rows:
        return torch.zeros(0, ensemble.critics, dtype=ensemble.dtype)
    return torch.stack(rows)


def state_sample(value: Any, obs_dim: int, owner: str) -> StateSample:
    """A StateSample of a state: `m x o` states and their `m` weights."""
    instance(value, StateSample, owner)
    m = array(value.states, (None, obs_dim), f"{owner}.states", None).shape[0]
    array(value.weights, (m,), f"{owner}.weights")
    return value


def center_returns(value: Any, obs_dim: int, owner: str) -> CenterReturns | None:
    """A center's returns of a state, or None."""
    if value is None:
        return None
    instance(value, CenterReturns, owner)
    n = tensor(value.obs, (None, obs_dim), f"{owner}.obs").shape[0]
    tensor(value.boot_obs, (n, obs_dim), f"{owner}.boot_obs")
    tensor(value.actions, (n, None), f"{owner}.actions")
    for name in ("base", "discount"):
        tensor(getattr(value, name), (n,), f"{owner}.{name}")
    return value


def center_data(value: Any, obs_dim: int, owner: str) -> CenterData:
    """A center measurement (states, Ĵ, returns) of a state."""
    instance(value, CenterData, owner)
    state_sample(value.sample, obs_dim, f"{owner}.sample")
    instance(value.objective, float, f"{owner}.objective")
    center_returns(value.returns, obs_dim, f"{owner}.returns")
    return value


def critic_point(value: Any, dim: int, obs_dim: int, validation: bool, owner: str) -> CriticPoint:
    """A restored window point of ABS, checked with its critics' extras: a validation sample
    exactly when the configuration draws one (`validation`)."""
    value = checked_point(value, CriticPoint, dim, owner)
    instance(value.serial, int, f"{owner}.serial")
    state_sample(value.sample, obs_dim, f"{owner}.sample")
    if validation:
        state_sample(value.validation_sample, obs_dim, f"{owner}.validation_sample")
    elif value.validation_sample is not None:
        raise CheckpointError(f"{owner}.validation_sample is a "
                              f"{type(value.validation_sample).__name__}, expected None "
                              "(abs.validation_states is 0)")
    normalizer(value.normalizer, obs_dim, f"{owner}.normalizer")
    instance(value.transitions, int, f"{owner}.transitions")
    return value
