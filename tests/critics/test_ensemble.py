"""The batched ensemble: one computation equals training each member alone; resets are real."""

import copy
import dataclasses

import numpy as np
import pytest
import torch

from bps.config import ABSConfig
from bps.critics.ensemble import CriticEnsemble
from bps.critics.replay import ReplayBuffer
from bps.critics.targets import TDBatch, TDProblem
from bps.envs.rollout import Transitions
from bps.policies import Normalizer
from bps.policies.torch_form import PolicyForm
from tests.state_copy import through_checkpoint


def problem(W, gamma=0.9, scale=10.0, normalizer=None, dtype=torch.float32):
    act, obs = W.shape
    norm = Normalizer.identity(obs) if normalizer is None else normalizer
    return TDProblem(W.reshape(-1), PolicyForm(act, obs, norm, "tanh", dtype), gamma, scale)


def settings(batch=32, tau=0.05, every=2, **options):
    return dataclasses.replace(ABSConfig(), batch_size=batch, tau=tau, target_every=every,
                               **options)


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
    """Records the minibatch indices the ensemble drew."""

    def __init__(self, buf):
        self.buf, self.drawn = buf, []
        self.size = buf.size

    def sample(self, rng, shape):
        index = self.buf.sample(rng, shape)
        self.drawn.append(index)
        return index

    def sample_torch(self, generator, shape, *args):
        index = self.buf.sample_torch(generator, shape, *args)
        self.drawn.append(index)
        return index

    def gather(self, index, normalizer, dtype):
        return self.buf.gather(index, normalizer, dtype)


class Slice:
    """Critic k's slice of each recorded minibatch, in order."""

    def __init__(self, buf, drawn, k):
        self.buf, self.drawn, self.k, self.i, self.size = buf, drawn, k, 0, 1

    def sample(self, rng, shape):
        index = self.drawn[self.i]
        self.i += 1
        return index[self.k : self.k + 1]

    def gather(self, index, normalizer, dtype):
        return self.buf.gather(index, normalizer, dtype)


def test_batched_training_equals_each_member_trained_alone():
    buf = buffer()
    ens = CriticEnsemble(3, 3, 2, 16, dropout=0.0, lr=1e-3, seed=0, dtype=torch.float64)
    alone = [member(ens, k) for k in range(3)]
    recorder = FixedBatches(buf)
    W = np.random.default_rng(1).standard_normal((2, 3))
    args = (problem(W, dtype=torch.float64), settings())
    ens.train(6, recorder, *args, np.random.default_rng(2))
    for k, single in enumerate(alone):
        single.train(6, Slice(buf, recorder.drawn, k), *args, np.random.default_rng(99))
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
        args = (problem(W), settings(batch=64))
        first = ens.train(20, buf, *args, np.random.default_rng(0))
        ens.train(300, buf, *args, np.random.default_rng(1))
        last = ens.train(20, buf, *args, np.random.default_rng(2))
        losses.append((first, last))
    assert losses[0] == losses[1]
    assert losses[0][1] < 0.5 * losses[0][0]


def test_reinitialize_changes_only_that_critic_and_survives_a_checkpoint():
    ens = CriticEnsemble(3, 3, 2, 16, 0.01, 1e-3, seed=0)
    ens.train(5, buffer(), problem(np.zeros((2, 3))), settings(batch=16), np.random.default_rng(0))
    before = copy.deepcopy(ens.online.state_dict())
    ens.reinitialize(1)
    after = ens.online.state_dict()
    for name in before:
        assert torch.equal(before[name][[0, 1, 4, 5]], after[name][[0, 1, 4, 5]])
        if name.startswith("W"):
            assert not torch.allclose(before[name][2:4], after[name][2:4])
    for p, q in zip(ens.target.parameters(), ens.online.parameters(), strict=True):
        assert torch.equal(p[2:4], q[2:4])
    clone = CriticEnsemble(3, 3, 2, 16, 0.01, 1e-3, seed=7)  # other weights and generators
    clone.load_state_dict(through_checkpoint(ens.state_dict()))
    rng_a, rng_b = np.random.default_rng(5), np.random.default_rng(5)
    for indices in ("numpy", "torch"):
        args = (buffer(), problem(np.zeros((2, 3))), settings(16, minibatch_indices=indices))
        assert ens.train(3, *args, rng_a) == clone.train(3, *args, rng_b)
    for a, b in zip(ens.state_dict()["online"].values(), clone.state_dict()["online"].values(),
                    strict=True):
        assert torch.equal(a, b)


def test_a_checkpointed_ensemble_keeps_its_adam_state_generators_and_dropout_bit_for_bit():
    """The state mid-training (Adam's moments and step, dropout masks' and minibatches'
    generators, the target schedule's counter) continues as the original does."""
    ens = CriticEnsemble(2, 3, 2, 16, 0.2, 1e-3, seed=0)
    args = (buffer(), problem(np.zeros((2, 3))), settings(16, every=3, minibatch_indices="torch",
                                                          recent_fraction=0.25))
    ens.train(7, *args, np.random.default_rng(0))
    state = through_checkpoint(ens.state_dict())
    assert state["optimizer"]["state"][0]["exp_avg"].dtype == torch.float32
    clone = CriticEnsemble(2, 3, 2, 16, 0.2, 1e-3, seed=3)
    clone.load_state_dict(state)
    losses = [e.train(5, *args, np.random.default_rng(1)) for e in (ens, clone)]
    assert losses[0] == losses[1] and ens.steps == clone.steps == 12
    for a, b in zip(ens.optimizer.state_dict()["state"].values(),
                    clone.optimizer.state_dict()["state"].values(), strict=True):
        assert all(torch.equal(a[k], b[k]) for k in a)
    assert torch.equal(ens.generator.get_state(), clone.generator.get_state())
    assert torch.equal(ens.sampler.get_state(), clone.sampler.get_state())
    ens.reset_optimizer()  # an empty Adam state goes through too
    clone.load_state_dict(through_checkpoint(ens.state_dict()))
    assert clone.optimizer.state_dict()["state"] == {}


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
        batch = TDBatch(next_obs, next_obs[..., :2], rewards / 7.0, 0.9 * (1 - done), next_obs)
        form = PolicyForm(2, 3, Normalizer.identity(3), "tanh", torch.float64)
        got = ens.td_targets(batch, W.reshape(-1), form, twin)
        torch.testing.assert_close(got, expected)
    assert not torch.allclose(ens.td_targets(batch, W.reshape(-1), form, "min"),
                              ens.td_targets(batch, W.reshape(-1), form, "mean"))


def eager_td_step(ens, raw, index, W, gamma, scale, tau, every, step_number):
    """The TD step of ALGORITHM §6 written out on the raw buffer rows `index` (`K x b`), with
    the ensemble's own networks and Adam: the reference for the batched, tensor-resident one."""
    K, B = index.shape
    obs, act, rew, nxt, term = (torch.as_tensor(a)[index] for a in raw)
    with torch.no_grad():
        x_next = torch.cat([nxt, torch.tanh(nxt @ W.T)], -1).repeat_interleave(2, 0)
        y = rew / scale + gamma * (1 - term) * ens.target(x_next).reshape(K, 2, B).min(1).values
    q = ens.online(torch.cat([obs, act], -1).repeat_interleave(2, 0), ens.generator).reshape(K, 2, B)
    loss = ((q - y[:, None]) ** 2).mean(-1).sum()
    ens.optimizer.zero_grad()
    loss.backward()
    ens.optimizer.step()
    if step_number % every == 0:
        with torch.no_grad():
            for p_t, p in zip(ens.target.parameters(), ens.online.parameters(), strict=True):
                p_t.mul_(1 - tau).add_(tau * p)
    return float(loss.detach())


def test_torch_sampled_step_equals_the_eager_step_on_the_same_rows():
    rng = np.random.default_rng(0)
    n, o, a = 300, 3, 2
    raw = (rng.standard_normal((n, o)).astype(np.float32), rng.uniform(-0.9, 0.9, (n, a)).astype(np.float32),
           rng.random(n).astype(np.float32), rng.standard_normal((n, o)).astype(np.float32),
           (rng.random(n) < 0.05).astype(np.float32))
    buf = ReplayBuffer(o, a)
    buf.add(Transitions(*raw[:4], raw[4] > 0), -np.ones(a), np.ones(a))
    W = rng.standard_normal((a, o)).astype(np.float32)
    new = CriticEnsemble(2, o, a, 16, 0.01, 1e-3, seed=0)
    old = copy.deepcopy(new)
    recorder = FixedBatches(buf)
    new_loss = [new.train(1, recorder, problem(W), settings(16, 0.05, 2, minibatch_indices="torch"),
                          rng) * 2 * 2 for _ in range(5)]
    old.online.train()
    old_loss = [eager_td_step(old, raw, index, torch.as_tensor(W), 0.9, 10.0, 0.05, 2, i + 1)
                for i, index in enumerate(recorder.drawn)]
    np.testing.assert_allclose(new_loss, old_loss, rtol=1e-5)
    for net_new, net_old in ((new.online, old.online), (new.target, old.target)):
        for p, q in zip(net_new.parameters(), net_old.parameters(), strict=True):
            torch.testing.assert_close(p, q, rtol=1e-5, atol=1e-6)


def test_normalized_rows_are_cached_and_extended_exactly():
    rng = np.random.default_rng(0)
    buf, norm = ReplayBuffer(3, 1, capacity=700), Normalizer.identity(3).update(rng.random((9, 3)))
    for n in (400, 200, 300):  # the third episode wraps the ring
        buf.add(Transitions(rng.standard_normal((n, 3)), np.zeros((n, 1)), np.zeros(n),
                            rng.standard_normal((n, 3)), np.zeros(n, bool)), -np.ones(1), np.ones(1))
        view = buf.normalized(norm)
        expected = (buf._arrays.obs - torch.as_tensor(norm.shift, dtype=torch.float32)) / \
            torch.as_tensor(norm.std, dtype=torch.float32)
        assert torch.equal(view.obs, expected)


def test_recent_share_of_the_minibatch_comes_from_the_newest_rows():
    buf = buffer(n=500)
    index = buf.sample_torch(torch.Generator().manual_seed(0), (4, 40), 0.25, 30)
    assert ((index[:, 30:] >= 470) & (index[:, 30:] < 500)).all()
    assert (index[:, :30] < 470).any()  # the rest is uniform over the buffer


def test_tau_one_is_a_hard_sync_every_m_steps():
    ens = CriticEnsemble(2, 3, 2, 8, 0.0, 1e-2, seed=0)
    start = copy.deepcopy(ens.target.state_dict())
    args = (buffer(), problem(np.zeros((2, 3))), settings(16, tau=1.0, every=3))
    ens.train(2, *args, np.random.default_rng(0))
    assert all(torch.equal(v, ens.target.state_dict()[k]) for k, v in start.items())
    ens.train(1, *args, np.random.default_rng(1))
    for p, q in zip(ens.target.parameters(), ens.online.parameters(), strict=True):
        assert torch.equal(p, q)


def test_center_returns_alone_fit_the_monte_carlo_returns_of_a_terminated_episode():
    """With every minibatch row from the center's own rollout, Q converges to its discounted
    return-to-go (no bootstrap after termination), an independent computation here."""
    from bps.critics.targets import CenterReturns
    from bps.envs.rollout import Episode

    rng = np.random.default_rng(0)
    T = 6
    done = np.zeros(T, bool)
    done[-1] = True
    t = Transitions(rng.standard_normal((T, 3)), rng.uniform(-0.9, 0.9, (T, 2)),
                    rng.uniform(0, 0.2, T), rng.standard_normal((T, 3)), done)
    form = PolicyForm(2, 3, Normalizer.identity(3))
    returns = CenterReturns.from_episodes([Episode(0.0, 0.0, T, 0.9 ** np.arange(T), t)],
                                          -np.ones(2), np.ones(2), 0.9, 1.0, form)
    ens = CriticEnsemble(1, 3, 2, 32, 0.0, 1e-2, seed=0)
    ens.train(600, buffer(), problem(np.zeros((2, 3)), gamma=0.9, scale=1.0),
              settings(32, minibatch_indices="torch", center_return_fraction=1.0), rng, returns)
    G = [sum(0.9 ** (s - i) * t.rewards[s] for s in range(i, T)) for i in range(T)]
    x = torch.cat([torch.as_tensor(t.observations, dtype=torch.float32),
                   torch.as_tensor(t.actions, dtype=torch.float32)], -1)
    with torch.no_grad():
        q = ens.online(x.expand(2, -1, -1)).numpy()
    np.testing.assert_allclose(q, np.stack([G, G]), atol=0.02)


def test_q_mean_in_row_blocks_equals_one_pass_over_all_rows():
    """q_mean evaluates EVAL_ROWS rows at a time (cache-sized); a row's value must not depend on
    its block, bit for bit (so the change keeps every run's numbers), for shared and per-policy
    actions, for fewer rows than one block, and for remainders of a few rows (which torch would
    multiply without BLAS, rounding differently: the last block takes them)."""
    from bps.critics import ensemble as module

    block = module.EVAL_ROWS
    for obs_dim, act_dim in ((11, 3), (4, 1)):
        ens = CriticEnsemble(5, obs_dim, act_dim, 64, 0.01, 3e-4, seed=4)
        rng = np.random.default_rng(5)
        for q, b in ((None, 3 * block + 17), (7, 101), (None, 5), (None, block + 1),
                     (None, 2 * block + 6), (3, block // 3 + 1), (None, block + 64)):
            obs = torch.as_tensor(rng.standard_normal((b, obs_dim)), dtype=torch.float32)
            shape = (b, act_dim) if q is None else (q, b, act_dim)
            actions = torch.as_tensor(np.tanh(rng.standard_normal(shape)), dtype=torch.float32)
            wide = obs if q is None else obs.expand(q, b, obs_dim)
            x = torch.cat([wide, actions], -1)
            with torch.no_grad():
                one_pass = ens.target(x.reshape(1, -1, x.shape[-1]).expand(10, -1, -1))
                expected = one_pass.reshape(5, 2, *x.shape[:-1]).mean(1)
                assert torch.equal(ens.q_mean(obs, actions), expected), (obs_dim, q, b)
    assert module.block_bounds(2 * block + 6) == [(0, block), (block, 2 * block + 6)]
    assert module.block_bounds(block + 64) == [(0, block), (block, block + 64)]


def test_q_mean_with_other_heads_averages_their_twins_per_critic():
    """`networks` swaps the target networks for another head (the LSTD-Q probe's linear heads
    on the target features): the twins of critic k are networks 2k and 2k + 1."""
    ens = CriticEnsemble(3, 4, 2, 16, 0.01, 3e-4, seed=1)
    rng = np.random.default_rng(2)
    obs = torch.as_tensor(rng.standard_normal((9, 4)), dtype=torch.float32)
    actions = torch.as_tensor(np.tanh(rng.standard_normal((2, 9, 2))), dtype=torch.float32)
    w = torch.as_tensor(rng.standard_normal((6, 16)), dtype=torch.float32)

    def heads(x):
        return (ens.target.features(x) * w[:, None, :]).sum(-1)

    with torch.no_grad():
        q = ens.q_mean(obs, actions, networks=heads)
        x = torch.cat([obs.expand(2, 9, 4), actions], -1)
        phi = ens.target.features(x.reshape(1, 18, 6).expand(6, -1, -1))  # 6 x 18 x 16
        per_network = (phi * w[:, None, :]).sum(-1).reshape(6, 2, 9)
        expected = (per_network[0::2] + per_network[1::2]) / 2
    assert q.shape == (3, 2, 9)
    torch.testing.assert_close(q, expected)
    torch.testing.assert_close(ens.q_mean(obs, actions, networks=ens.target), ens.q_mean(obs, actions))


def test_train_draws_its_recent_rows_from_the_count_it_is_given():
    buf = buffer(n=500)
    s = settings(16, minibatch_indices="torch", recent_fraction=1.0, recent_transitions=400)
    drawn = []
    original = buf.sample_torch

    def spy(*args, **kwargs):
        index = original(*args, **kwargs)
        drawn.append(index)
        return index

    buf.sample_torch = spy
    ens = CriticEnsemble(2, 3, 2, 8, 0.0, 1e-2, seed=0)
    ens.train(5, buf, problem(np.zeros((2, 3))), s, np.random.default_rng(0), recent=25)
    assert all(((i >= 475) & (i < 500)).all() for i in drawn) and len(drawn) == 5
    ens.train(5, buf, problem(np.zeros((2, 3))), s, np.random.default_rng(0))  # the setting's 400
    assert not all(((i >= 475) & (i < 500)).all() for i in drawn[5:])
    assert all(((i >= 100) & (i < 500)).all() for i in drawn[5:])


def test_a_checkpointed_replay_buffer_gathers_and_grows_as_the_original():
    from bps.errors import CheckpointError

    original, rng = buffer(n=1200), np.random.default_rng(3)
    original.normalized(Normalizer.identity(3))  # a cache, which the copy recomputes
    copy = ReplayBuffer(3, 2)
    copy.load_state_dict(through_checkpoint(original.state_dict()))
    more = Transitions(rng.standard_normal((40, 3)), np.tanh(rng.standard_normal((40, 2))),
                       rng.random(40), rng.standard_normal((40, 3)), rng.random(40) < 0.05)
    norm = Normalizer(10.0, rng.standard_normal(3), rng.random(3) + 1)
    for b in (original, copy):
        b.add(more, -np.ones(2), np.ones(2))
    assert (original.size, original.next, original.added) == (copy.size, copy.next, copy.added)
    generators = [torch.Generator().manual_seed(0) for _ in range(2)]
    batches = [b.gather(b.sample_torch(g, (2, 64), 0.5, 40), norm)
               for b, g in zip((original, copy), generators, strict=True)]
    for a, b in zip(*batches, strict=True):
        assert torch.equal(a, b)
    state = original.state_dict()
    state["arrays"] = {**state["arrays"], "actions": state["arrays"]["actions"][:, :1]}
    with pytest.raises(CheckpointError, match="replay actions"):
        ReplayBuffer(3, 2).load_state_dict(state)
