"""docs/deploy.md: its controllers, run as written, give BPS's own actions."""

import re
from pathlib import Path

import numpy as np
import pytest

import bps
from bps.envs.rollout import play_episode
from bps.run.export import export_run

ROOT = Path(__file__).resolve().parents[2]


def code_blocks(heading):
    """The ```python blocks of docs/deploy.md's section `heading`."""
    text = (ROOT / "docs" / "deploy.md").read_text()
    section = text.split(f"\n## {heading}\n", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", section, re.S)


@pytest.mark.parametrize("suffix", [".npz", ".json"])
@pytest.mark.parametrize("folder", ["finished_run", "finished_mlp_run"])
def test_the_numpy_controller_gives_bps_actions(request, folder, tmp_path, monkeypatch, suffix):
    finished_run = request.getfixturevalue(folder)  # a linear policy, or a hidden layer's
    controller_code, episode_code = code_blocks("A NumPy controller")
    assert len(controller_code.strip().splitlines()) <= 15
    export_run(finished_run, tmp_path / f"policy{suffix}")
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(controller_code, namespace)
    controller = namespace["load_controller"](f"policy{suffix}")
    run = bps.load_run(finished_run)
    env = run.make_env()
    episodes = [play_episode(env, run.policy, s, 0.99, 1.0) for s in range(40)]
    states = np.concatenate([e.transitions.observations for e in episodes])
    assert len(states) >= 500
    mine = np.stack([controller(s) for s in states])
    assert np.max(np.abs(mine - run.policy(states))) <= 1e-6
    if suffix == ".json":  # the episode block reads policy.json
        exec(episode_code, namespace)
        bps_episode = play_episode(env, run.policy, 0, 0.99, 1.0)
        assert namespace["episode_return"] == pytest.approx(bps_episode.ret, rel=1e-9)


@pytest.mark.parametrize("folder", ["finished_run", "finished_mlp_run"])
def test_the_onnx_controller_runs_as_written(request, folder, tmp_path, monkeypatch):
    finished_run = request.getfixturevalue(folder)
    (code,) = code_blocks("An ONNX controller")
    export_run(finished_run, tmp_path / "policy.onnx")
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(code, namespace)
    policy = bps.load_run(finished_run).policy
    zeros = np.zeros((1, policy.obs_dim))
    np.testing.assert_allclose(namespace["actions"], policy(zeros), rtol=0, atol=1e-12)
    states = np.random.default_rng(0).normal(0.0, 1.0, size=(1000, policy.obs_dim))
    assert np.any(np.abs(policy(states) - policy(zeros)) > 0.01)  # states that move the action
    actions = namespace["ort"].run(["action"], {"observation": states})[0]
    assert np.max(np.abs(actions - policy(states))) <= 1e-6
