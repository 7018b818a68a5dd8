"""The critics' torch form of the policy is the policy: same actions, both squashes, with and
without a hidden layer, and its gradient is the policy's."""

import itertools

import numpy as np
import pytest
import torch

from bps.policies import LinearPolicy, Normalizer
from bps.policies.shape import PolicyShape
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


def random_policy(rng, o, a, hidden, squash, box=2.0):
    norm = Normalizer.identity(o).update(rng.standard_normal((50, o)) * 3 + 1)
    theta = rng.standard_normal(PolicyShape(o, a, hidden).dim)
    return LinearPolicy(theta, norm, -box * np.ones(a), box * np.ones(a), squash, hidden)


def squashed(policy, states):
    """The NumPy policy's u in (−1, 1), from its action in the box."""
    half = (policy.action_high - policy.action_low) / 2
    return (policy(states) - policy.action_low) / half - 1.0


@pytest.mark.parametrize("hidden,squash", list(itertools.product([0, 1, 4], ["tanh", "clip"])))
@pytest.mark.parametrize("dtype,tolerance", [(torch.float64, 1e-12), (torch.float32, 1e-5)])
def test_every_torch_form_gives_the_numpy_actors_action(hidden, squash, dtype, tolerance):
    rng = np.random.default_rng(hidden)
    o, a, q, b = 5, 3, 4, 30
    policies = [random_policy(rng, o, a, hidden, squash) for _ in range(q)]
    norm = policies[0].normalizer
    policies = [LinearPolicy(p.theta, norm, p.action_low, p.action_high, squash, hidden)
                for p in policies]
    states = 2 * rng.standard_normal((b, o)) + 1
    form = PolicyForm(a, o, norm, squash, dtype, hidden)
    obs = form.normalize(states)
    thetas = torch.as_tensor(np.stack([p.theta for p in policies]), dtype=dtype)
    each = form.actions_each(thetas, obs).double().numpy()
    owner = np.arange(b) % q
    own = form.actions_own(thetas[owner], obs).double().numpy()
    for k, policy in enumerate(policies):
        u = squashed(policy, states)
        actor = policy.actor()
        np.testing.assert_allclose(np.stack([actor(s) for s in states]), policy(states),
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(form.actions(thetas[k], obs).double().numpy(), u, rtol=0,
                                   atol=tolerance)
        np.testing.assert_allclose(each[k], u, rtol=0, atol=tolerance)
        np.testing.assert_allclose(own[owner == k], u[owner == k], rtol=0, atol=tolerance)
    if squash == "clip":
        assert np.any(np.abs(np.stack([squashed(p, states) for p in policies])) == 1.0)


def test_the_hidden_layer_policy_is_the_formula_written_out_by_hand():
    rng = np.random.default_rng(3)
    o, a, h = 4, 2, 3
    policy = random_policy(rng, o, a, h, "tanh", box=1.5)
    W1, b1, W2 = (policy.theta[: h * o].reshape(h, o), policy.theta[h * o : h * o + h],
                  policy.theta[h * o + h :].reshape(a, h))
    n = policy.normalizer
    for s in 3 * rng.standard_normal((20, o)):
        x = [(s[j] - n.mean[j]) / np.sqrt(n.m2[j] / n.n) for j in range(o)]
        z = [sum(W2[i, k] * np.tanh(sum(W1[k, j] * x[j] for j in range(o)) + b1[k])
                 for k in range(h)) for i in range(a)]
        expected = [-1.5 + 1.5 * (np.tanh(z[i]) + 1) for i in range(a)]
        np.testing.assert_allclose(policy(s), expected, rtol=0, atol=1e-12)


def test_a_linear_policy_computes_exactly_what_it_did_before_the_hidden_layer():
    rng = np.random.default_rng(4)
    for squash in ("tanh", "clip"):
        policy = random_policy(rng, 6, 2, 0, squash, box=0.4)
        states = 3 * rng.standard_normal((40, 6))
        W = np.asarray(policy.theta, dtype=np.float64).reshape(2, 6)  # θ = vec(W), row-major
        z = policy.normalizer(states) @ W.T
        u = np.tanh(z) if squash == "tanh" else np.clip(z, -1.0, 1.0)
        half = (policy.action_high - policy.action_low) / 2.0
        assert np.array_equal(policy(states), policy.action_low + half * (u + 1.0))
        Wn = W / policy.normalizer.std
        c = -Wn @ policy.normalizer.shift
        mid = policy.action_low + half
        squash_fn = np.tanh if squash == "tanh" else (lambda x: np.clip(x, -1.0, 1.0))
        actor = policy.actor()
        assert all(np.array_equal(actor(s), mid + half * squash_fn(Wn @ s + c)) for s in states)
        form = PolicyForm(2, 6, policy.normalizer, squash, torch.float64)
        obs = form.normalize(states)
        theta = torch.as_tensor(policy.theta)
        torch_squash = torch.tanh if squash == "tanh" else (lambda x: x.clamp(-1.0, 1.0))
        assert torch.equal(form.actions(theta, obs), torch_squash(obs @ theta.reshape(2, 6).T))


def toy_q(s, u, M, v):
    """A smooth Q(ŝ, u) for `b x o` states and `b x a` actions: `b`."""
    return torch.sin((s @ M * u).sum(-1)) + 0.3 * (u**2).sum(-1) + (s @ v) * u.sum(-1)


@pytest.mark.parametrize("hidden", [0, 4])
def test_the_gradient_through_the_policy_form_is_the_finite_difference_of_the_numpy_policy(hidden):
    """∇_θ Σ_j Q(s_j, π_θ(s_j)) by autograd through `actions`, `actions_each` and `actions_own`
    (ABS's deterministic policy gradient) against central differences of the NumPy policy."""
    rng = np.random.default_rng(10 + hidden)
    o, a, b = 4, 2, 25
    policy = random_policy(rng, o, a, hidden, "tanh")
    policy = LinearPolicy(0.5 * policy.theta, policy.normalizer, policy.action_low,
                          policy.action_high, "tanh", hidden)
    states = 2 * rng.standard_normal((b, o)) + 1
    M, v = torch.as_tensor(rng.standard_normal((o, a))), torch.as_tensor(rng.standard_normal(o))
    form = PolicyForm(a, o, policy.normalizer, "tanh", torch.float64, hidden)
    obs = form.normalize(states)

    def total(theta):  # Σ_j Q(ŝ_j, u_θ(s_j)) with the NumPy policy's u
        u = torch.as_tensor(squashed(LinearPolicy(theta, policy.normalizer, policy.action_low,
                                                  policy.action_high, "tanh", hidden), states))
        return float(toy_q(obs, u, M, v).sum())

    step = 1e-6
    finite = np.array([(total(policy.theta + step * e) - total(policy.theta - step * e)) / (2 * step)
                       for e in np.eye(policy.theta.size)])
    assert np.linalg.norm(finite) > 0.1
    theta = torch.as_tensor(policy.theta).requires_grad_(True)
    for u in (form.actions(theta, obs), form.actions_each(theta[None], obs)[0],
              form.actions_own(theta.expand(b, -1), obs)):
        (grad,) = torch.autograd.grad(toy_q(obs, u, M, v).sum(), theta)
        np.testing.assert_allclose(grad.numpy(), finite, rtol=1e-6, atol=1e-7)
