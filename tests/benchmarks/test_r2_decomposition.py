"""benchmarks/r2_decomposition.py: the window R² taken apart along each policy's own episodes; and
benchmarks/td_probe.py's λ-return targets, which train on those episodes."""

import pytest

from tests.benchmarks import script

r2_decomposition = script("r2_decomposition")


def test_the_telescoped_parts_add_up_to_each_critics_prediction(checkpoint):
    m = r2_decomposition.load(checkpoint)
    row = r2_decomposition.decompose(m)
    # the episodes found in the buffer are the window's: the played actions are the policies'
    # own, and their discounted scaled rewards are the measured scores
    assert row["action_gap"] < 1e-5
    assert row["G_minus_y"] < 1e-6
    # ŷ − Ĵ(θ) = G − V(s_0) + tail + Σ γ^t ε_t, critic by critic, to float32 rounding
    assert row["identity_error"] < 1e-4
    # "as run" is the R² the run logged for its critics and their aggregate
    from bps.run.records import read_metrics

    logged = read_metrics(checkpoint.parent)[-1]
    assert row["r2_median"]["as run"] == pytest.approx(logged["critics/r2_median"], abs=1e-9)
    as_run = "as run, fitted offset" if m.config.abs.mean_offset == "fitted" else "as run"
    assert row["r2_aggregate"][as_run] == pytest.approx(logged["critics/r2_aggregate"], abs=1e-9)


def test_a_critic_without_bellman_residuals_is_scored_by_its_anchor_alone(checkpoint):
    row = r2_decomposition.decompose(r2_decomposition.load(checkpoint))
    # with Σ γ^t ε_t removed and its own offset fitted, what is left of y − ŷ is the spread of
    # V(s_0) (and of the tail) over the window, so R² = 1 − that spread
    assert row["r2_median"]["residuals off, own offset"] > 0.5
    assert all(s >= 0 for s in row["spread"]["residual"])


def test_td_probes_lambda_targets_are_one_step_td_at_0_and_recurse_along_episodes(checkpoint):
    import torch

    td_probe = script("td_probe")
    m = td_probe.load(checkpoint)
    center, policy = td_probe.validated(m)
    theta, ens, env = torch.as_tensor(center, dtype=torch.float32), m.ensemble, m.config.env
    n, a = m.buffer.size, m.buffer._arrays
    view = m.buffer.normalized(policy.normalizer)
    with torch.no_grad():
        q = ens.q_mean(view.obs[:n], a.actions[:n]).double()
        heads = ens.target(torch.cat([view.next_obs[:n], policy.actions(theta, view.next_obs[:n])],
                                     -1).expand(2 * ens.critics, -1, -1))
        v = heads.reshape(ens.critics, 2, n).min(1).values.double()
    one_step = a.rewards[:n].double() / env.reward_scale + env.gamma * (1 - a.terminated[:n].double()) * v
    episodes = td_probe.episode_bounds(m.buffer)
    y0 = td_probe.lambda_targets(ens, m, policy, theta, 0.0, "min", episodes).double()
    assert torch.allclose(y0, one_step, atol=1e-5)
    lam = 0.9
    y = td_probe.lambda_targets(ens, m, policy, theta, lam, "min", episodes).double()
    for start, stop in episodes:
        c, d = (y - q)[:, start:stop], (one_step - q)[:, start:stop]
        # y_t − Q̄_t = δ_t + γλ (y_{t+1} − Q̄_{t+1}), and δ alone on an episode's last row
        assert torch.allclose(c[:, :-1], d[:, :-1] + env.gamma * lam * c[:, 1:], atol=1e-5)
        assert torch.allclose(c[:, -1], d[:, -1], atol=1e-5)


@pytest.mark.parametrize("lam", [0.0, 0.9])
def test_td_probe_trains_a_copy_and_leaves_the_checkpoints_critics_alone(checkpoint, lam):
    import torch

    td_probe = script("td_probe")
    m = td_probe.load(checkpoint)
    before = m.ensemble.online.W1.detach().clone()
    trained, _ = td_probe.train(m, td_probe.Schedule(3, 8, lam=lam, refresh=2), seed=0)
    assert torch.equal(m.ensemble.online.W1, before)
    assert not torch.equal(trained.online.W1, before) and trained.steps == m.ensemble.steps + 3


def test_td_probes_window_rows_are_the_newest_rows_of_the_windows_episodes(checkpoint):
    import numpy as np

    td_probe = script("td_probe")
    m = td_probe.load(checkpoint)
    rows = td_probe.window_rows(m).numpy()
    # the window is the newest data, so its episodes are the newest rows of the buffer
    size = m.buffer.size
    assert np.array_equal(rows, np.arange(size - len(rows), size))
    _, bounds = td_probe.episodes_of(m)
    starts = {a for a, _ in bounds}
    assert rows[0] in starts and len(rows) < size


def test_a_residual_gradient_step_lowers_the_squared_bellman_residual_of_its_batch(checkpoint):
    import copy

    import torch

    td_probe = script("td_probe")
    m = td_probe.load(checkpoint)
    center, policy = td_probe.validated(m)
    theta, env = torch.as_tensor(center, dtype=torch.float32), m.config.env
    ens = copy.deepcopy(m.ensemble)
    ens.online.eval()  # no dropout: the same loss before and after
    ens.lr = 1e-4
    ens.reset_optimizer()
    b = m.buffer.gather(m.buffer.sample_torch(ens.sampler, (ens.critics, 64)), policy.normalizer)

    def loss():
        x = torch.cat([b.obs, b.actions], -1).repeat_interleave(2, 0)
        xn = torch.cat([b.next_obs, policy.actions(theta, b.next_obs)], -1).repeat_interleave(2, 0)
        with torch.no_grad():
            q, qn = (ens.online(v).reshape(ens.critics, 2, -1) for v in (x, xn))
        r = (b.rewards / env.reward_scale).unsqueeze(1)
        return float(((q - r - env.gamma * (1 - b.terminated).unsqueeze(1) * qn) ** 2).mean(-1).sum())

    before = loss()
    assert td_probe.residual_step(ens, b, theta, policy, env) == pytest.approx(before, rel=1e-5)
    assert loss() < before
    # the validated (target) networks are the online ones after the step
    pairs = zip(ens.target.parameters(), ens.online.parameters(), strict=True)
    assert all(torch.equal(p, q) for p, q in pairs)


@pytest.mark.parametrize("schedule", [dict(fresh=16), dict(rows="window", loss="residual", tau=1.0,
                                                           every=1)])
def test_td_probe_trains_fresh_or_residual_critics_on_a_copy(checkpoint, schedule):
    import torch

    td_probe = script("td_probe")
    m = td_probe.load(checkpoint)
    before = m.ensemble.online.W1.detach().clone()
    trained, _ = td_probe.train(m, td_probe.Schedule(3, 8, **schedule), seed=0)
    assert torch.equal(m.ensemble.online.W1, before)
    assert trained.online.W1.shape[-1] == schedule.get("fresh", before.shape[-1])
    assert trained.steps == (3 if "fresh" in schedule else m.ensemble.steps + 3)
