"""Rollouts: serial and parallel give identical numbers; records are consistent."""

import numpy as np
import pytest

from bps.config import EnvConfig
from bps.envs import EvalJob, Evaluator, inspect_env
from bps.envs.seeds import LEARN, episode_seed
from bps.errors import EnvironmentSpecError
from bps.policies import LinearPolicy, Normalizer

HOPPER = EnvConfig("Hopper-v5", gamma=0.99, reward_scale=270.0, max_episode_steps=200)


def jobs(config, n_policies=3, episodes=2, seed=0):
    spec = inspect_env(config)
    rng = np.random.default_rng(seed)
    policies = [LinearPolicy(0.3 * rng.standard_normal(spec.policy_dim),
                             Normalizer.identity(spec.obs_dim), spec.action_low, spec.action_high)
                for _ in range(n_policies)]
    return [EvalJob(p, tuple(episode_seed(seed, LEARN, 0, i, e) for e in range(episodes)))
            for i, p in enumerate(policies)]


def test_serial_and_parallel_are_identical():
    js = jobs(HOPPER)
    with Evaluator(HOPPER, workers=1) as serial:
        a = serial(js)
    with Evaluator(HOPPER, workers=2) as parallel:
        b = parallel(js)
    for ga, gb in zip(a, b, strict=True):
        for ea, eb in zip(ga, gb, strict=True):
            assert ea.objective == eb.objective and ea.ret == eb.ret and ea.length == eb.length
            np.testing.assert_array_equal(ea.transitions.observations, eb.transitions.observations)


def test_episode_record_is_consistent():
    (group,) = Evaluator(HOPPER, workers=1)(jobs(HOPPER, n_policies=1, episodes=1))
    (ep,) = group
    tr = ep.transitions
    T = ep.length
    assert tr.observations.shape == (T, 11) and tr.actions.shape == (T, 3)
    np.testing.assert_allclose(ep.weights, 0.99 ** np.arange(T))
    assert ep.ret == pytest.approx(tr.rewards.sum())
    assert ep.objective == pytest.approx((ep.weights * tr.rewards).sum() / 270.0)
    np.testing.assert_array_equal(tr.observations[1:], tr.next_observations[:-1])
    assert tr.terminated[:-1].sum() == 0
    assert np.all(np.abs(tr.actions) <= 1.0)


def test_walker2d_v4_compatible_model_has_the_old_foot_friction():
    from bps.envs.make import make_env

    v4 = make_env(EnvConfig("Walker2d-v5", v4_compatible=True)).unwrapped.model
    v5 = make_env(EnvConfig("Walker2d-v5", v4_compatible=False)).unwrapped.model
    right = v4.geom("foot_geom").id  # v4: 0.9 on one foot, 1.9 on the other
    assert v4.geom_friction[right][0] == pytest.approx(0.9)
    assert v5.geom_friction[right][0] == pytest.approx(1.9)


def test_discrete_action_space_is_rejected_with_a_fix():
    with pytest.raises(EnvironmentSpecError, match="Box action space"):
        inspect_env(EnvConfig("CartPole-v1"))


def dying(tmp_path, always=False):
    return EnvConfig("tests.fixtures.dying_env:DyingEnv", max_episode_steps=20,
                     env_kwargs={"marker": str(tmp_path / "died"), "always": always})


def test_a_dead_worker_is_replaced_and_its_episodes_replayed_with_the_same_numbers(tmp_path):
    config = dying(tmp_path)
    js = jobs(config, n_policies=4, episodes=3)
    with Evaluator(config, workers=2) as parallel:  # one worker dies on its first reset
        a = parallel(js)
        background = parallel.submit(js).result()
    assert (tmp_path / "died").exists()
    with Evaluator(config, workers=1) as serial:  # the marker exists: nobody dies
        b = serial(js)
    for got in (a, background):
        assert [[e.ret for e in g] for g in got] == [[e.ret for e in g] for g in b]


def test_a_worker_that_keeps_dying_ends_with_a_clear_error(tmp_path):
    from bps.envs.evaluator import WorkerLostError

    config = dying(tmp_path, always=True)
    with Evaluator(config, workers=2) as parallel, \
            pytest.raises(WorkerLostError, match="worker died 3 times"):
        parallel(jobs(config, n_policies=2, episodes=1))


def test_background_episodes_equal_those_played_at_once():
    js = jobs(HOPPER)
    with Evaluator(HOPPER, workers=2) as evaluator:
        pending = evaluator.submit(js)
        now = evaluator(js)
        later = pending.result()
    assert [[e.ret for e in g] for g in later] == [[e.ret for e in g] for g in now]


def test_making_a_mujoco_task_prints_no_warning_of_gymnasiums_model_files(capfd, caplog):
    import logging

    from bps.envs.make import make_env, mujoco_warning
    from bps.presets import TASKS

    env = make_env(TASKS["half-cheetah"].config("mpd", "half-cheetah", True).env)
    env.close()
    out, err = capfd.readouterr()
    assert "settotalmass" not in out + err
    with caplog.at_level(logging.WARNING):  # any other MuJoCo warning is kept, as a log record
        mujoco_warning("Nan, Inf or huge value in QACC at DOF 0.\n")
    assert "MuJoCo: Nan, Inf or huge value in QACC at DOF 0." in caplog.text
