"""The ONNX graph of a policy, run by onnxruntime, against the policy's own NumPy actions."""

import json

import numpy as np
import pytest

from bps.policies.onnx_graph import onnx_actions, onnx_metadata, policy_to_onnx
from tests.policies.test_plain import a_policy


@pytest.mark.parametrize("squash", ["tanh", "clip"])
@pytest.mark.parametrize("hidden", [0, 16])
def test_onnxruntime_gives_the_policys_actions_for_any_batch(squash, hidden):
    policy = a_policy(squash, obs=11, act=3, hidden=hidden)
    model = policy_to_onnx(policy, {"env_id": "Toy-v0", "env_kwargs": {"a": 1},
                                    "observation_low": np.array([-np.inf] * 11)})
    states = np.random.default_rng(2).normal(2.0, 8.0, size=(1000, 11))
    np.testing.assert_allclose(onnx_actions(model, states), policy(states), rtol=0, atol=1e-12)
    np.testing.assert_allclose(onnx_actions(model, states[:1]), policy(states[:1]), rtol=0,
                               atol=1e-12)  # a batch of one, though exported with two
    meta = onnx_metadata(model)
    assert meta["env_id"] == "Toy-v0" and meta["env_kwargs"] == '{"a": 1}'
    assert meta["squash"] == squash and meta["observation_low"].startswith("[null")
    np.testing.assert_array_equal(np.array(json.loads(meta["action_low"])), policy.action_low)
    assert json.loads(meta["hidden"]) == hidden if hidden else "hidden" not in meta
