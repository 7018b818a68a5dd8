"""The critics' torch form of the policy is the policy: same actions, both squashes."""

import itertools

import numpy as np
import pytest
import torch

from bps.policies import LinearPolicy, Normalizer
from bps.policies.torch_form import PolicyForm


@pytest.mark.parametrize("squash,box", list(itertools.product(["tanh", "clip"], [1.0, 3.0])))
def test_torch_form_gives_the_policys_squashed_action(squash, box):
    rng = np.random.default_rng(0)
    o, a = 4, 2
    norm = Normalizer.identity(o).update(rng.standard_normal((50, o)) * 3 + 1)
    thetas = rng.standard_normal((3, o * a))
    states = 2 * rng.standard_normal((7, o))
    form = PolicyForm(a, o, norm, squash, torch.float64)
    obs = form.normalize(states)
    each = form.actions_each(torch.as_tensor(thetas), obs).numpy()
    own = form.actions_own(torch.as_tensor(thetas[[0, 1, 2, 0, 1, 2, 0]]), obs).numpy()
    for q, theta in enumerate(thetas):
        policy = LinearPolicy(theta, norm, -box * np.ones(a), box * np.ones(a), squash)
        u = (policy(states) + box) / box - 1.0  # back to the squashed space (−1, 1)
        np.testing.assert_allclose(each[q], u, atol=1e-12)
        np.testing.assert_allclose(form.actions(torch.as_tensor(theta), obs).numpy(), u, atol=1e-12)
        np.testing.assert_allclose(own[q::3], u[q::3], atol=1e-12)
