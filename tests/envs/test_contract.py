"""An environment that breaks Gymnasium's API or its own declared spaces is stopped on the step
where it does, with one line naming it, the call, the step, and what arrived against what was
expected; huge observations are blamed on the component of BPS that cannot hold them."""

import numpy as np
import pytest

from bps.cli import main
from bps.config import EnvConfig
from bps.critics.replay import ReplayBuffer
from bps.envs.make import make_env
from bps.envs.rollout import Transitions, play_episode
from bps.errors import EnvironmentContractError, ObservationScaleError
from bps.policies import LinearPolicy, Normalizer
from bps.run.folder import is_resumable
from bps.run.sweep import plan, sweep
from tests.fixtures.contract_env import GROWS_AT

TASK = "tests.fixtures.contract_env:"
FAST = ["--episodes", "40", "--env.max-episode-steps", "30", "--eval-episodes", "1",
        "--workers", "1", "--no-progress"]

BROKEN = {  # class: what the message must say (what arrived, what was expected, where)
    "GrowingObservation": ["an array of shape (4,)", "promises a NumPy array of shape (3,)",
                           f"from step() at step {GROWS_AT - 1}"],
    "LongerThanItsSpace": ["an array of shape (5,)", "Box(-inf, inf, (3,), float64)",
                           "from reset() at step 0"],
    "ListObservation": ["a list of length 3", "promises a NumPy array of shape (3,)",
                        "from step() at step 0", "np.asarray"],
    "NoneReward": ["the reward None", "expects a real number", "from step() at step 0"],
    "ArrayTerminated": ["terminated=array([False, False])", "expects two booleans",
                        "from step() at step 0"],
}


def one_line_error(capsys, *args):
    assert main([str(a) for a in args]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.startswith("error: ") and err.count("\n") == 1, err
    return err


def policy(obs_dim=3):
    return LinearPolicy(np.full(obs_dim, 0.1), Normalizer.identity(obs_dim), np.array([-1.0]),
                        np.array([1.0]))


@pytest.mark.parametrize("name", sorted(BROKEN))
def test_a_broken_environment_is_named_with_what_it_returned(name):
    env = make_env(EnvConfig(TASK + name, max_episode_steps=30))
    with pytest.raises(EnvironmentContractError) as error:
        play_episode(env, policy(), seed=3, gamma=0.99, reward_scale=1.0)
    message = str(error.value)
    assert f"The environment {name!r} returned" in message and "episode seed 3" in message
    for part in BROKEN[name]:
        assert part in message, message


@pytest.mark.parametrize("name", ["GrowingObservation", "NoneReward"])
def test_the_cli_says_it_in_one_line_and_keeps_the_folder(tmp_path, capsys, name):
    out = tmp_path / "x"
    err = one_line_error(capsys, "run", "ars", TASK + name, *FAST, "--out", out)
    assert all(part in err for part in BROKEN[name]) and is_resumable(out)
    assert f"bps resume {out} --trust-env-entry-point" in err


def test_a_sweep_reports_a_broken_environment_once_without_a_traceback(tmp_path):
    runs = plan(["ars"], [TASK + "GrowingObservation"], 1, tmp_path)
    (outcome,) = sweep(runs, FAST[:6], parallel=1, retries=2, poll_seconds=0.2)
    assert outcome.status == "failed" and outcome.attempts == 1  # a retry replays the same step
    assert outcome.error.startswith("EnvironmentContractError: ")
    assert "Traceback" not in outcome.error
    assert "an array of shape (4,)" in outcome.error


def test_an_overflowing_normalizer_is_blamed_not_the_environment_s_reward(tmp_path, capsys):
    states = np.full((4, 3), 1e200)
    with pytest.raises(ObservationScaleError, match="magnitude 1e\\+200") as error:
        Normalizer.identity(3).update(states)
    assert "--env.no-normalize-observations" in str(error.value)
    moderate = np.random.default_rng(0).normal(0, 1e100, (6, 3))  # squares within float64
    assert np.isfinite(Normalizer.identity(3).update(moderate).std).all()

    err = one_line_error(capsys, "run", "mpd", TASK + "HugeObservation", "--episodes", "30",
                         "--bo.window", "6", "--bo.queries", "2", "--env.normalize-observations",
                         *FAST[2:], "--out", tmp_path / "x")
    assert "observation normalizer overflowed" in err and "reward function" not in err
    assert "scale the environment's observations" in err


def test_observations_beyond_float32_are_refused_by_the_critics_replay_buffer():
    n = 5
    obs = np.full((n, 3), 1e200)
    t = Transitions(obs, np.zeros((n, 1)), np.ones(n), obs, np.zeros(n, bool))
    with pytest.raises(ObservationScaleError, match="observations reached magnitude 1e\\+200"):
        ReplayBuffer(3, 1).add(t, np.array([-1.0]), np.array([1.0]))
    within = Transitions(np.full((n, 3), 1e30), np.zeros((n, 1)), np.ones(n),
                         np.full((n, 3), 1e30), np.zeros(n, bool))
    buffer = ReplayBuffer(3, 1)
    buffer.add(within, np.array([-1.0]), np.array([1.0]))
    assert buffer.size == n
