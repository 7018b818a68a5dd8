"""The MLP actor: its forward pass against torch's, its file, and files that must not load."""

import numpy as np
import pytest
import torch

from bps.errors import CheckpointError
from bps.policies import LinearPolicy, MLPPolicy, Normalizer, load_policy


def random_actor(rng, sizes=(4, 8, 6, 2), low=(-2.0, -0.5), high=(2.0, 1.5)):
    weights = tuple(rng.standard_normal((o, i)).astype(np.float32)
                    for i, o in zip(sizes[:-1], sizes[1:], strict=True))
    biases = tuple(rng.standard_normal(o).astype(np.float32) for o in sizes[1:])
    return MLPPolicy(weights, biases, np.array(low), np.array(high))


def test_the_forward_pass_is_torchs_relu_stack_with_tanh_rescaled_to_the_box():
    rng = np.random.default_rng(0)
    policy = random_actor(rng)
    layers = []
    for W, b in zip(policy.weights, policy.biases, strict=True):
        linear = torch.nn.Linear(W.shape[1], W.shape[0])
        linear.weight.data, linear.bias.data = torch.from_numpy(W), torch.from_numpy(b)
        layers += [linear, torch.nn.ReLU()]
    net = torch.nn.Sequential(*layers[:-1], torch.nn.Tanh())
    obs = rng.standard_normal((50, 4)) * 3
    with torch.no_grad():
        squashed = net(torch.from_numpy(obs.astype(np.float32))).numpy()
    expected = policy.action_low + (squashed + 1) / 2 * (policy.action_high - policy.action_low)
    np.testing.assert_allclose(policy(obs), expected, rtol=1e-6, atol=1e-6)
    act = policy.actor()
    np.testing.assert_allclose(act(obs[3]), expected[3], rtol=1e-6, atol=1e-6)
    assert (policy.obs_dim, policy.act_dim, policy.hidden) == (4, 2, (8, 6))


def test_a_saved_actor_loads_back_as_it_was_and_load_policy_tells_the_kinds_apart(tmp_path):
    policy = random_actor(np.random.default_rng(1))
    policy.save(tmp_path / "mlp.npz", env_id="Hopper-v5", method="sac")
    loaded, meta = load_policy(tmp_path / "mlp.npz")
    assert isinstance(loaded, MLPPolicy) and meta == {"env_id": "Hopper-v5", "method": "sac"}
    for a, b in zip(loaded.weights + loaded.biases, policy.weights + policy.biases, strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(loaded.action_high, policy.action_high)
    linear = LinearPolicy(np.arange(8.0), Normalizer.identity(4), -np.ones(2), np.ones(2))
    linear.save(tmp_path / "linear.npz")
    assert isinstance(load_policy(tmp_path / "linear.npz")[0], LinearPolicy)


class WritesMarker:
    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        import os

        return os.system, (f"touch {self.marker}",)


def test_a_policy_file_holding_a_pickle_is_refused_and_runs_nothing(tmp_path):
    policy = random_actor(np.random.default_rng(2))
    policy.save(tmp_path / "p.npz")
    arrays = dict(np.load(tmp_path / "p.npz"))
    marker = tmp_path / "pwned"
    hostile = np.empty(1, dtype=object)
    hostile[0] = WritesMarker(marker)
    np.savez(tmp_path / "p.npz", **{**arrays, "weight_0": hostile})
    with pytest.raises(CheckpointError, match="Cannot read an MLP policy"):
        load_policy(tmp_path / "p.npz")
    assert not marker.exists()


@pytest.mark.parametrize("broken, expected", [
    (lambda p: MLPPolicy(p.weights, p.biases[:-1], p.action_low, p.action_high), "bias vectors"),
    (lambda p: MLPPolicy((p.weights[0], p.weights[2]), (p.biases[0], p.biases[2]), p.action_low,
                         p.action_high), "reads 6 numbers"),
    (lambda p: MLPPolicy(p.weights, p.biases, np.zeros(3), np.ones(3)), "action box"),
])
def test_layers_that_do_not_fit_are_refused(broken, expected):
    with pytest.raises(ValueError, match=expected):
        broken(random_actor(np.random.default_rng(3)))
