"""Every method's state dict holds all it has learned and drawn: a method built afresh (with
another seed) and given the state of one part way through an iteration goes on with the same
numbers, and its state after them is the same, array for array."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from bps.envs.evaluator import EvalJob, Evaluator
from bps.envs.make import inspect_env
from bps.errors import CheckpointError
from bps.methods.registry import METHODS, get_method
from bps.run.encoding import encode
from tests.run.tiny import tiny_config
from tests.state_copy import through_checkpoint

DERIVED = {"config", "spec", "shape", "aggregation", "reset_worst", "seed", "_es", "_asked"}
"""Attributes that the constructor derives from the configuration, the task and the seed (θ's
layout; CMA-ES: its seed, and pycma's strategy and asked generation, which the told history
replays)."""
VARIANTS = Path(__file__).resolve().parents[2] / "benchmarks" / "variants"
SHARED = {"advantage_means", "center_advantages", "gp_mean"}
"""ABS's state keys that are no attributes: the advantage means and their computed advantages,
each once, which its attributes (and its GP's mean) name by index."""


def build(method, seed=0, **changes):
    config = tiny_config(method, None)
    for section, values in changes.items():
        config = config.replace(**{section: dataclasses.replace(getattr(config, section),
                                                                **values)})
    spec = get_method(config.method)
    return spec.build(spec.validate(config), inspect_env(config.env), seed)


def advance(m, tells, first_seed=0):
    """Play `tells` requests of `m` with real episodes; the metrics of each tell, times left out."""
    metrics = []
    with Evaluator(m.config.env, 1) as evaluator:
        for t in range(tells):
            request = m.ask()
            seed = first_seed + 100 * t
            result = m.tell(evaluator([EvalJob(p, tuple(range(seed + 10 * i,
                                                              seed + 10 * i + request.episodes)))
                                       for i, p in enumerate(request.policies)]))
            metrics.append({k: v for k, v in result.items() if not k.startswith("time/")})
    return metrics


def untimed(m):
    """The state of `m`, its seconds (wall-clock, not state) left out."""
    state = m.state_dict()
    if "metrics" in state:
        state["metrics"] = {k: v for k, v in state["metrics"].items() if not k.startswith("time/")}
    return state


def same_state(a, b):
    tree_a, arrays_a = encode(untimed(a))
    tree_b, arrays_b = encode(untimed(b))
    assert tree_a == tree_b
    assert arrays_a == arrays_b


@pytest.mark.parametrize("method", [m for m in sorted(METHODS) if not METHODS[m].reference])
def test_the_state_dict_holds_every_attribute_but_what_the_constructor_derives(method):
    m = build(method)
    advance(m, 4)
    assert list(m.state_dict()) == m.state_keys()
    assert set(vars(m)) - DERIVED == set(m.state_keys()) - SHARED


@pytest.mark.parametrize("method,changes,tells", [
    ("mpd", {}, 4), ("gibo", {}, 5), ("ars", {}, 2), ("ars-original", {}, 1),
    ("abs", {}, 4), ("abs", {"env": {"normalize_observations": True}}, 7),
    ("abs", {"bo": {"take_back": 0.01, "take_back_recheck": True}}, 6),
    ("abs-paper", {}, 5), ("abs-released", {}, 4), ("abs-softmax", {}, 5),
    (str(VARIANTS / "abs-stacked.toml"), {}, 6), (str(VARIANTS / "abs-fast.toml"), {}, 5),
    ("mpd", {"policy": {"hidden": 4}}, 4), ("abs", {"policy": {"hidden": 4}}, 5),
    ("ars", {"policy": {"hidden": 4}}, 2),
], ids=lambda v: Path(v).stem if isinstance(v, str) else None)
def test_a_method_restored_part_way_through_an_iteration_goes_on_bit_for_bit(method, changes,
                                                                            tells):
    original = build(method, **changes)
    advance(original, tells)
    copy = build(method, seed=9, **changes)  # other draws and critics: the state replaces them
    copy.load_state_dict(through_checkpoint(original.state_dict()))
    same_state(original, copy)
    assert advance(copy, 6, first_seed=7) == advance(original, 6, first_seed=7)
    same_state(original, copy)
    np.testing.assert_array_equal(original.theta, copy.theta)


def test_a_state_of_another_method_or_task_is_refused():
    state = build("mpd").state_dict()
    with pytest.raises(CheckpointError, match="lacks"):
        build("abs").load_state_dict(state)
    with pytest.raises(CheckpointError, match="unexpected keys"):
        build("ars").load_state_dict(state)
    m = build("mpd")
    advance(m, 3)
    other = build("mpd", env={"env_id": "Pendulum-v1"})  # 3 observations, not 4
    with pytest.raises(CheckpointError, match=r"theta is a float64 array of shape \(4,\), "
                                              r"expected a float64 array of shape \(3\)"):
        other.load_state_dict(m.state_dict())


def test_a_window_or_take_back_that_does_not_fit_the_method_is_refused():
    """Each window point and kept center is checked against the method's configuration: its
    type, θ's shape, the count of points, and ABS's critics' extras."""
    from bps.methods.take_back import Center
    from bps.methods.window import Point

    mpd, abs_ = build("mpd"), build("abs")
    advance(mpd, 3)
    advance(abs_, 3)

    def refused(m, message, **changes):
        state = {**m.state_dict(), **changes}
        with pytest.raises(CheckpointError, match=message):
            build(m.name).load_state_dict(state)

    points, critic_points = mpd.window.points, abs_.window.points
    first, critic = points[0], critic_points[0]
    refused(mpd, r"window holds 12 points, expected at most 6 \(bo.window\)",
            window=points + points)
    refused(mpd, r"window\[0\].theta is a float64 array of shape \(3,\)",
            window=[dataclasses.replace(first, theta=np.zeros(3)), *points[1:]])
    refused(mpd, r"window\[0\] is a CriticPoint, expected a Point", window=critic_points[:1])
    refused(abs_, r"window\[1\] is a Point, expected a CriticPoint",
            window=[critic, Point(critic.theta, 1.0, None)])
    refused(abs_, r"window\[0\].validation_sample is a StateSample, expected None",
            window=[dataclasses.replace(critic, validation_sample=critic.sample)])
    refused(abs_, r"window\[0\].sample.states is a float64 array of shape \(32, 3\)",
            window=[dataclasses.replace(critic, sample=critic.sample._replace(
                states=np.zeros((32, 3))))])
    kept = abs_.take_back.kept
    refused(abs_, r"take_back.kept.extra is a NoneType, expected CenterData",
            take_back={**abs_.take_back.state_dict(), "kept": Center(kept.theta, 1.0)})
    refused(mpd, r"take_back.kept.extra is a CenterData, expected None",
            take_back={**mpd.take_back.state_dict(), "kept": kept})
