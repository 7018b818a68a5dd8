"""`bps export`: the written controller gives BPS's actions, says how to rebuild the task, and
bad requests get one clear line."""

import json
import shutil
import sys

import gymnasium as gym
import numpy as np
import onnxruntime
import pytest

import bps
from bps.cli import main
from bps.envs.rollout import play_episode
from bps.errors import BPSError, ConfigError
from bps.policies.onnx_graph import onnx_metadata
from bps.policies.plain import read_plain
from bps.run import export as export_module
from bps.run.export import export_format, export_run
from bps.run.records import read_config


def states_of(run, episodes=12):
    """States the run's policy visits, played here (not by the export's own recorder)."""
    env = run.make_env()
    return np.concatenate([play_episode(env, run.policy, 1000 + s, 0.99, 1.0).transitions.observations
                           for s in range(episodes)])


@pytest.mark.parametrize("policy", ["best", "final"])
def test_the_onnx_graph_gives_bps_actions_under_onnxruntime(finished_run, tmp_path, capsys, policy):
    out = tmp_path / "policy.onnx"
    assert main(["export", str(finished_run), "--out", str(out), "--policy", policy]) == 0
    printed = capsys.readouterr().out
    assert "onnxruntime's actions equal BPS's on 1000 recorded states" in printed
    run = bps.load_run(finished_run, policy)
    states = states_of(run)
    runtime = onnxruntime.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    actions = runtime.run(["action"], {"observation": states})[0]
    assert np.max(np.abs(actions - run.policy(states))) <= 1e-6
    config = read_config(finished_run)
    meta = onnx_metadata(out.read_bytes())
    assert meta["env_id"] == config.env.env_id and meta["policy"] == policy
    assert json.loads(meta["max_episode_steps"]) == config.env.max_episode_steps


@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_plain_arrays_rebuild_the_task_and_the_policy(finished_run, tmp_path, suffix):
    out = tmp_path / f"policy{suffix}"
    result = export_run(finished_run, out)
    assert result.format == suffix[1:] and result.states == 1000 and result.max_difference <= 1e-6
    policy, meta = read_plain(out)
    run = bps.load_run(finished_run)
    np.testing.assert_array_equal(policy.theta, run.policy.theta)
    env = gym.make(meta["env_id"], max_episode_steps=meta["max_episode_steps"], **meta["env_kwargs"])
    assert env.spec.max_episode_steps == read_config(finished_run).env.max_episode_steps
    np.testing.assert_array_equal(meta["observation_low"], env.observation_space.low)
    np.testing.assert_array_equal(meta["observation_high"], env.observation_space.high)
    np.testing.assert_array_equal(policy.action_low, env.action_space.low)
    assert meta["source"] == str(finished_run) and meta["policy"] == "best"


def test_the_check_compares_with_what_the_file_gives_and_removes_a_wrong_file(finished_run,
                                                                            tmp_path, monkeypatch):
    import bps.policies.onnx_graph as graph

    real = graph.onnx_actions
    monkeypatch.setattr(graph, "onnx_actions", lambda model, states: real(model, states) + 2e-6)
    out = tmp_path / "policy.onnx"
    with pytest.raises(BPSError, match="differ from BPS's by up to 2e-06"):
        export_run(finished_run, out)
    assert not out.exists()


def test_without_the_onnx_packages_the_message_says_how_to_install(finished_run, tmp_path,
                                                                  monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "onnxruntime", None)  # makes `import onnxruntime` fail
    assert main(["export", str(finished_run), "--out", str(tmp_path / "p.onnx")]) == 1
    err = capsys.readouterr().err
    assert "pip install -e '.[export]'" in err and "--format npz" in err
    assert not (tmp_path / "p.onnx").exists()
    assert main(["export", str(finished_run), "--out", str(tmp_path / "p.npz")]) == 0  # NumPy only


def test_the_format_comes_from_the_suffix_unless_given():
    from pathlib import Path

    assert export_format(Path("a.ONNX"), None) == "onnx"
    assert export_format(Path("a.bin"), "npz") == "npz"
    assert export_format(Path("a.json"), "json") == "json"
    with pytest.raises(ConfigError, match="Cannot tell the export format"):
        export_format(Path("a.bin"), None)
    with pytest.raises(ConfigError, match="contradicts the suffix"):
        export_format(Path("a.onnx"), "npz")


def test_bad_folders_get_one_line(finished_run, tmp_path, capsys):
    assert main(["export", str(tmp_path / "none"), "--out", str(tmp_path / "p.npz")]) == 1
    assert "does not exist" in capsys.readouterr().err
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "config.json").write_text("[1, 2]")
    assert main(["export", str(foreign), "--out", str(tmp_path / "p.npz")]) == 1
    assert "not a readable BPS run folder" in capsys.readouterr().err
    unfinished = tmp_path / "unfinished"
    shutil.copytree(finished_run, unfinished)
    (unfinished / "best_policy.npz").unlink()
    assert main(["export", str(unfinished), "--out", str(tmp_path / "p.npz")]) == 1
    assert "has not finished" in capsys.readouterr().err
    assert not (tmp_path / "p.npz").exists()


def test_recorded_states_are_states_the_policy_visits(finished_run):
    run = bps.load_run(finished_run)
    states = export_module.recorded_states(run.env, run.policy, 1000)
    assert states.shape == (1000, run.policy.obs_dim)
    assert len(np.unique(states, axis=0)) > 900  # many episodes, not one state repeated
