"""The batched ensemble: one computation equals training each member alone; resets are real."""

import copy

import numpy as np
import torch

from bps.critics.ensemble import CriticEnsemble
from bps.critics.replay import ReplayBuffer
from bps.envs.rollout import Transitions


def buffer(obs=3, act=2, n=500, seed=0):
    rng = np.random.default_rng(seed)
    buf = ReplayBuffer(obs, act)
    buf.add(Transitions(rng.standard_normal((n, obs)), np.tanh(rng.standard_normal((n, act))),
                        rng.random(n), rng.standard_normal((n, obs)), rng.random(n) < 0.05),
            -np.ones(act), np.ones(act))
    return buf


def member(ens: CriticEnsemble, k: int) -> CriticEnsemble:
    """Critic k alone, as a 1-critic ensemble with the same weights (online and target)."""
    single = CriticEnsemble(1, ens.obs_dim, ens.act_dim, ens.online.hidden, ens.online.dropout,
                            ens.lr, seed=123, dtype=ens.dtype)
    with torch.no_grad():
        for src, dst in ((ens.online, single.online), (ens.target, single.target)):
            for (_, p), (_, q) in zip(src.named_parameters(), dst.named_parameters(), strict=True):
                q.copy_(p[2 * k : 2 * k + 2])
    single.reset_optimizer()
    return single


class FixedBatches:
    """Replays the minibatches the ensemble drew, one critic's slice at a time."""

    def __init__(self, buf):
        self.buf, self.drawn = buf, []
        self.size = buf.size

    def sample(self, rng, shape):
        batch = self.buf.sample(rng, shape)
        self.drawn.append(batch)
        return batch


class Slice:
    """Critic k's slice of each recorded minibatch, in order."""

    def __init__(self, drawn, k):
        self.drawn, self.k, self.i, self.size = drawn, k, 0, 1

    def sample(self, rng, shape):
        b = self.drawn[self.i]
        self.i += 1
        return type(b)(*[a[self.k : self.k + 1] for a in b])


def test_batched_training_equals_each_member_trained_alone():
    buf = buffer()
    ens = CriticEnsemble(3, 3, 2, 16, dropout=0.0, lr=1e-3, seed=0, dtype=torch.float64)
    alone = [member(ens, k) for k in range(3)]
    recorder = FixedBatches(buf)
    W = np.random.default_rng(1).standard_normal((2, 3))
    args = (W, np.zeros(3), np.ones(3), 10.0, 0.9, 32, 0.05, 2)
    ens.train(6, recorder, *args, np.random.default_rng(2))
    for k, single in enumerate(alone):
        single.train(6, Slice(recorder.drawn, k), *args, np.random.default_rng(99))
        for (name, p), (_, q) in zip(ens.online.named_parameters(), single.online.named_parameters(),
                                     strict=True):
            torch.testing.assert_close(p[2 * k : 2 * k + 2], q, rtol=1e-10, atol=1e-12, msg=name)
        for p, q in zip(ens.target.parameters(), single.target.parameters(), strict=True):
            torch.testing.assert_close(p[2 * k : 2 * k + 2], q, rtol=1e-10, atol=1e-12)


def test_training_reduces_td_loss_and_is_deterministic():
    buf = buffer()
    W = np.zeros((2, 3))
    losses = []
    for _ in range(2):
        ens = CriticEnsemble(2, 3, 2, 32, 0.01, 3e-3, seed=0)
        first = ens.train(20, buf, W, np.zeros(3), np.ones(3), 10.0, 0.9, 64, 0.05, 2,
                          np.random.default_rng(0))
        ens.train(300, buf, W, np.zeros(3), np.ones(3), 10.0, 0.9, 64, 0.05, 2,
                  np.random.default_rng(1))
        last = ens.train(20, buf, W, np.zeros(3), np.ones(3), 10.0, 0.9, 64, 0.05, 2,
                         np.random.default_rng(2))
        losses.append((first, last))
    assert losses[0] == losses[1]
    assert losses[0][1] < 0.5 * losses[0][0]


def test_reinitialize_changes_only_that_critic_and_survives_pickling():
    import pickle

    ens = CriticEnsemble(3, 3, 2, 16, 0.01, 1e-3, seed=0)
    ens.train(5, buffer(), np.zeros((2, 3)), np.zeros(3), np.ones(3), 10.0, 0.9, 16, 0.05, 2,
              np.random.default_rng(0))
    before = copy.deepcopy(ens.online.state_dict())
    ens.reinitialize(1)
    after = ens.online.state_dict()
    for name in before:
        assert torch.equal(before[name][[0, 1, 4, 5]], after[name][[0, 1, 4, 5]])
        if name.startswith("W"):
            assert not torch.allclose(before[name][2:4], after[name][2:4])
    for p, q in zip(ens.target.parameters(), ens.online.parameters(), strict=True):
        assert torch.equal(p[2:4], q[2:4])
    clone = pickle.loads(pickle.dumps(ens))
    rng_a, rng_b = np.random.default_rng(5), np.random.default_rng(5)
    args = (buffer(), np.zeros((2, 3)), np.zeros(3), np.ones(3), 10.0, 0.9, 16, 0.05, 2)
    assert ens.train(3, *args, rng_a) == clone.train(3, *args, rng_b)


def test_td_targets_by_hand():
    """y = r/scale + γ(1 − done)·min (or mean) of the twin target networks at (s', π_θ(s'))."""
    ens = CriticEnsemble(2, 3, 2, 8, 0.0, 1e-3, seed=0, dtype=torch.float64)
    with torch.no_grad():
        for p in ens.target.parameters():  # make the twin heads differ
            p.add_(0.3 * torch.randn(p.shape, generator=torch.Generator().manual_seed(1),
                                     dtype=p.dtype))
    rng = np.random.default_rng(0)
    next_obs = torch.as_tensor(rng.standard_normal((2, 5, 3)))
    rewards = torch.as_tensor(rng.random((2, 5)))
    done = torch.as_tensor((rng.random((2, 5)) < 0.4).astype(float))
    W = torch.as_tensor(rng.standard_normal((2, 3)))
    heads = torch.stack([ens.target(torch.cat([next_obs[k], torch.tanh(next_obs[k] @ W.T)], -1)
                                    .expand(4, -1, -1))[2 * k : 2 * k + 2] for k in range(2)])
    for twin, combine in (("min", lambda h: h.min(1).values), ("mean", lambda h: h.mean(1))):
        expected = rewards / 7.0 + 0.9 * (1 - done) * combine(heads)
        got = ens.td_targets(next_obs, rewards, done, W, 7.0, 0.9, twin)
        torch.testing.assert_close(got, expected)
    assert not torch.allclose(ens.td_targets(next_obs, rewards, done, W, 7.0, 0.9, "min"),
                              ens.td_targets(next_obs, rewards, done, W, 7.0, 0.9, "mean"))
