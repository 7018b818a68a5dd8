"""Noisy worlds: the noise on actions and observations, and Gymnasium's reset noise."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

from bps.config import EnvConfig
from bps.envs.make import make_env
from bps.envs.noise import NoisyWorld
from bps.envs.rollout import play_episode
from bps.errors import ConfigError, EnvironmentSpecError
from bps.policies.linear import LinearPolicy
from bps.policies.normalizer import Normalizer


class Recorder(gym.Env):
    """Observes a fixed state and records the actions it is given; its box is [-2, 2]² + 1."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (3,), np.float64)
    action_space = gym.spaces.Box(np.array([-1.0, -1.0]), np.array([3.0, 3.0]), dtype=np.float64)
    state = np.array([0.5, -1.0, 2.0])

    def __init__(self):
        self.applied = []

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.state.copy(), {}

    def step(self, action):
        self.applied.append(np.asarray(action, float).copy())
        return self.state.copy(), 0.0, False, False, {}


def _steps(env, action, n, seed=0):
    observations = [env.reset(seed=seed)[0]]
    observations += [env.step(action)[0] for _ in range(n)]
    return np.array(observations)


def test_action_noise_is_gaussian_in_half_widths_and_clipped_to_the_box():
    inner = Recorder()
    env = NoisyWorld(inner, action_noise=0.1)
    _steps(env, np.array([1.0, 1.0]), 20000)  # the box's middle: clipping never binds at 10σ
    noise = np.array(inner.applied) - 1.0
    np.testing.assert_allclose(noise.mean(0), 0.0, atol=4 * 0.2 / np.sqrt(20000))
    np.testing.assert_allclose(noise.std(0), 0.1 * 2.0, rtol=0.03)  # half-width 2
    assert abs(np.corrcoef(noise.T)[0, 1]) < 0.03  # independent per dimension
    inner.applied.clear()
    _steps(env, np.array([3.0, -1.0]), 2000)  # on the box's corner: half of it falls outside
    applied = np.array(inner.applied)
    assert applied[:, 0].max() == 3.0 and applied[:, 1].min() == -1.0
    assert np.mean(applied[:, 0] == 3.0) == pytest.approx(0.5, abs=0.05)


def test_observation_noise_is_added_to_what_the_policy_sees():
    env = NoisyWorld(Recorder(), observation_noise=0.05)
    seen = _steps(env, np.array([1.0, 1.0]), 20000)
    noise = seen - Recorder.state
    np.testing.assert_allclose(noise.std(0), 0.05, rtol=0.03)
    np.testing.assert_allclose(noise.mean(0), 0.0, atol=4 * 0.05 / np.sqrt(20000))


def test_the_noise_is_a_function_of_the_episode_seed():
    env = NoisyWorld(Recorder(), action_noise=0.2, observation_noise=0.1)
    a = _steps(env, np.zeros(2), 50, seed=7)
    b = _steps(env, np.zeros(2), 50, seed=7)
    c = _steps(env, np.zeros(2), 50, seed=8)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def _hopper(**fields):
    return dataclasses.replace(EnvConfig(env_id="Hopper-v5", max_episode_steps=50), **fields)


def test_without_noise_the_environment_is_not_wrapped_and_plays_as_before():
    env = make_env(_hopper())
    assert not isinstance(env, NoisyWorld)
    policy = LinearPolicy(np.zeros(33), Normalizer.identity(11), np.full(3, -1.0), np.ones(3))
    quiet = play_episode(env, policy, 3, 0.99, 1.0)
    noisy = play_episode(make_env(_hopper(action_noise=0.1)), policy, 3, 0.99, 1.0)
    again = play_episode(make_env(_hopper(action_noise=0.1)), policy, 3, 0.99, 1.0)
    assert quiet.ret != noisy.ret and noisy.ret == again.ret


def test_reset_noise_scale_reaches_the_mujoco_task():
    starts = [make_env(_hopper(reset_noise_scale=0.0)).reset(seed=s)[0] for s in (1, 2)]
    np.testing.assert_array_equal(starts[0], starts[1])  # no spread: one initial state
    default = [make_env(_hopper()).reset(seed=s)[0] for s in (1, 2)]
    assert not np.array_equal(default[0], default[1])
    wide = make_env(_hopper(reset_noise_scale=0.1)).reset(seed=1)[0]
    assert np.abs(wide - starts[0]).max() > 5 * np.abs(default[0] - starts[0]).max() / 2


def test_reset_noise_scale_on_a_task_without_it_is_a_clear_error():
    with pytest.raises(EnvironmentSpecError, match="only Gymnasium's MuJoCo tasks"):
        make_env(EnvConfig(env_id="Pendulum-v1", reset_noise_scale=0.1))


@pytest.mark.parametrize("field", ["action_noise", "observation_noise", "reset_noise_scale"])
def test_a_negative_noise_is_refused(field):
    from bps.configure import make_config
    from bps.methods.registry import get_method

    config = make_config("mpd", "hopper")
    config = config.replace(env=dataclasses.replace(config.env, **{field: -0.1}))
    with pytest.raises(ConfigError, match=field):
        get_method("mpd").validate(config)
