"""bps.load_run: the policy with its exact environment (id, kwargs, v4 settings, time limit)."""

import json

import gymnasium as gym
import numpy as np
import pytest

import bps
from bps.config import to_jsonable
from bps.configure import make_config
from bps.envs.evaluator import EvalJob, Evaluator
from bps.envs.make import inspect_env
from bps.envs.rollout import play_episode
from bps.errors import CheckpointError, UntrustedEntryPointError
from bps.policies import LinearPolicy, Normalizer
from bps.run.records import read_config, write_config


def test_the_loaded_policy_plays_as_in_the_run(finished_run):
    run = bps.load_run(finished_run)
    saved, _ = LinearPolicy.load(finished_run / "best_policy.npz")
    np.testing.assert_array_equal(run.policy.theta, saved.theta)
    config = read_config(finished_run)
    env = run.make_env()
    assert env.spec.max_episode_steps == config.env.max_episode_steps == 60
    mine = [play_episode(env, run.policy, seed, config.env.gamma, config.env.reward_scale)
            for seed in (3, 4)]
    with Evaluator(config.env, workers=1) as evaluator:  # how the run itself plays episodes
        theirs = evaluator([EvalJob(saved, (3, 4))])[0]
    assert [(e.ret, e.objective, e.length) for e in mine] == \
        [(e.ret, e.objective, e.length) for e in theirs]
    final = bps.load_run(finished_run, policy="final")
    np.testing.assert_array_equal(final.policy.theta,
                                  LinearPolicy.load(finished_run / "final_policy.npz")[0].theta)


def ant_folder(tmp_path):
    """An `ant` run folder with a (zero) policy of the size the preset's environment gives."""
    config = make_config("ars", "ant")
    spec = inspect_env(config.env)
    policy = LinearPolicy(np.zeros(spec.policy_dim), Normalizer.identity(spec.obs_dim),
                          spec.action_low, spec.action_high)
    folder = tmp_path / "ant"
    folder.mkdir()
    write_config(folder, config)
    policy.save(folder / "best_policy.npz", env=json.dumps(to_jsonable(config.env)))
    return folder


def test_an_ant_policy_gets_the_27_number_observation_it_reads(tmp_path):
    folder = ant_folder(tmp_path)
    assert gym.make("Ant-v5").observation_space.shape == (105,)  # what a plain make gives
    for source in (folder, folder / "best_policy.npz"):  # the folder, or the policy file alone
        run = bps.load_run(source)
        env = run.make_env()
        assert run.policy.obs_dim == 27 == env.observation_space.shape[0]
        obs, _ = env.reset(seed=0)
        assert run.policy(obs).shape == env.action_space.shape
        assert env.unwrapped._contact_cost_weight == 0.0


def test_an_entry_point_from_a_folder_is_refused_unless_trusted(tmp_path):
    config = make_config("ars", "tests.fixtures.nan_env:NanEnv")
    folder = tmp_path / "r"
    folder.mkdir()
    write_config(folder, config)
    spec = inspect_env(config.env)
    LinearPolicy(np.zeros(spec.policy_dim), Normalizer.identity(spec.obs_dim), spec.action_low,
                 spec.action_high).save(folder / "best_policy.npz")
    with pytest.raises(UntrustedEntryPointError, match="--trust-env-entry-point"):
        bps.load_run(folder)
    env = bps.load_run(folder, trust_env_entry_point=True).make_env()
    assert env.observation_space.shape == (3,)


def test_an_unfinished_run_and_an_old_policy_file_say_what_to_do(tmp_path, finished_run):
    folder = tmp_path / "cut"
    folder.mkdir()
    write_config(folder, read_config(finished_run))
    with pytest.raises(CheckpointError, match=f"has not finished.*bps resume {folder}"):
        bps.load_run(folder)
    policy, _ = LinearPolicy.load(finished_run / "best_policy.npz")
    policy.save(tmp_path / "old.npz")  # without the environment, as before it was stored
    with pytest.raises(CheckpointError, match="Load it from its run folder"):
        bps.load_run(tmp_path / "old.npz")
