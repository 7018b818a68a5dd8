"""benchmarks/exact_critic.py: the window R² of Q^{π_θ} itself, by rollouts from restored states."""

import numpy as np
import pytest

from tests.benchmarks import script

exact_critic = script("exact_critic")


@pytest.mark.parametrize("task", ["swimmer", "hopper"])
def test_a_restored_state_gives_back_its_observation_and_its_future(task):
    from bps.configure import make_config
    from bps.envs.make import make_env

    config = make_config("abs", task).env
    sim = exact_critic.Simulator(config)
    env = make_env(config)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (30, env.action_space.shape[0]))
    rewards = [env.step(a)[1] for a in actions]
    env.reset(seed=4)  # elsewhere, and x (and y) moved by the reset noise
    assert np.allclose(sim.set(obs), obs, atol=1e-12)
    # the positions the observation leaves out change neither the dynamics nor the rewards
    assert np.allclose([sim.u.step(a)[1] for a in actions], rewards, atol=1e-9)


def test_a_task_whose_state_is_not_in_its_observation_is_refused_by_name():
    import dataclasses

    from bps.configure import make_config

    config = dataclasses.replace(make_config("abs", "swimmer").env, env_id="Pendulum-v1")
    with pytest.raises(SystemExit, match="Pendulum-v1.*cannot be restored"):
        exact_critic.Simulator(config)


def test_the_exact_critic_replays_the_window_and_gives_the_center_no_advantage(checkpoint):
    m = exact_critic.load(checkpoint)
    sim = exact_critic.Simulator(m.config.env)
    p = exact_critic.exact_predictions(m, sim, horizon=400)
    # every window policy replayed from its restored start scores what the run measured
    assert p["replay_error"] < 1e-4
    # the center's own episodes: V(s_0) is the episode's score plus its discounted tail, so the
    # exact critic predicts Ĵ(θ) for the center, its advantage over itself being 0
    center, _ = exact_critic.validated(m)
    X = np.stack(m.X[-m.config.bo.window:])
    mine = np.flatnonzero(np.abs(X - center).max(1) < 1e-6)  # the center, stored in float32
    assert len(mine) >= 1
    assert p["predicted"][mine] == pytest.approx(p["J"], abs=1e-4)
    # and R² as scored: anchored is 1 − Σ(y − ŷ)²/Σ(y − ȳ)²
    s = exact_critic.scores(p["y"], p["predicted"], p["J"])
    y, P = p["y"], p["predicted"]
    assert s["anchored"] == pytest.approx(1 - ((y - P) ** 2).sum() / ((y - y.mean()) ** 2).sum())
    assert s["stacked, fitted offset"] >= s["stacked"] - 1e-12
