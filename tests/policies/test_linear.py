"""The searched policy's files: a policy (linear, or with a hidden layer) reads back as itself,
and a file whose θ does not fit its shape is refused."""

import numpy as np
import pytest

from bps.errors import CheckpointError
from bps.policies import LinearPolicy, load_policy
from tests.policies.test_plain import a_policy


@pytest.mark.parametrize("hidden,squash", [(0, "tanh"), (0, "clip"), (4, "tanh"), (4, "clip")])
def test_a_policy_file_reads_back_as_the_same_policy(tmp_path, hidden, squash):
    policy = a_policy(squash, obs=6, act=2, hidden=hidden)
    policy.save(tmp_path / "p.npz", env_id="Toy-v0")
    back, meta = load_policy(tmp_path / "p.npz")
    assert isinstance(back, LinearPolicy) and meta == {"env_id": "Toy-v0"}
    assert (back.hidden, back.squash) == (hidden, squash)
    np.testing.assert_array_equal(back.theta, policy.theta)
    states = np.random.default_rng(1).normal(0.0, 4.0, (100, 6))
    np.testing.assert_array_equal(back(states), policy(states))
    with np.load(tmp_path / "p.npz") as f:  # a linear policy's file is as it was before
        assert ("hidden" in f.files) == (hidden > 0)


def test_a_file_whose_theta_does_not_fit_its_hidden_layer_is_refused(tmp_path):
    policy = a_policy(obs=6, act=2, hidden=4)
    LinearPolicy(policy.theta[:-1], policy.normalizer, policy.action_low, policy.action_high,
                 "tanh", 4).save(tmp_path / "p.npz")
    with pytest.raises(CheckpointError, match="θ has shape \\(35,\\), but a policy from 6 "
                       "observations to 2 actions with 4 hidden units has 36 parameters"):
        load_policy(tmp_path / "p.npz")
