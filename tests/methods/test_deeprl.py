"""SAC and TD3 from Stable-Baselines3 under BPS's protocol: the actor measured is SB3's own, the
budget ends on an episode, episodes have BPS's seeds, the state is plain data, and resume is
exact."""

import dataclasses
import inspect
import io
import json
import shutil

import numpy as np
import pytest

from bps.cli import main
from bps.configure import make_config
from bps.envs.make import inspect_env, make_env
from bps.envs.seeds import LEARN_ONLINE, episode_seed
from bps.policies import MLPPolicy, load_policy
from bps.run import runner as runner_module
from bps.run.checkpoint import CHECKPOINT_FILE, STATE_MEMBER
from bps.run.records import read_metrics
from bps.run.runner import Runner
from tests.run.tiny import DEEPRL, strip_times, tiny_config

pytestmark = pytest.mark.parametrize("method", [pytest.param("sac", marks=DEEPRL),
                                                pytest.param("td3", marks=DEEPRL)])


def built(method, tmp_path, **changes):
    config = tiny_config(method, tmp_path / "r", **changes)
    from bps.methods.registry import get_method

    return get_method(method).build(config, inspect_env(config.env), config.run.seed)


def test_the_actor_measured_is_sb3s_deterministic_action(tmp_path, method):
    m = built(method, tmp_path)
    m.play(12)  # past learning_starts: the actor has moved from its initial weights
    assert m.model._n_updates > 0
    obs = np.random.default_rng(0).standard_normal((64, m.spec.obs_dim)) * 2
    expected, _ = m.model.predict(obs, deterministic=True)
    np.testing.assert_allclose(m.center(obs), expected, atol=2e-6)


def test_training_stops_after_the_episode_that_reaches_the_budget(tmp_path, method):
    state = Runner(tiny_config(method, tmp_path / "r", episodes=23)).run()
    rows = read_metrics(tmp_path / "r")
    assert [r["episodes"] for r in rows] == [5, 10, 15, 20, 23]  # 5 per iteration, then the rest
    assert rows[-1]["partial"] == 1.0 and all("partial" not in r for r in rows[:-1])
    model, steps = state.method.model, rows[-1]["env_steps"]
    assert model._episode_num == 23 and model.num_timesteps == steps == state.env_steps
    buffer = model.replay_buffer
    assert buffer.pos == steps and buffer.dones[:steps].sum() == 23  # every step stored
    # one gradient step after every step past learning_starts (50), the last one included
    assert model._n_updates == steps - 50 == rows[-1]["deeprl/gradient_steps"]
    for r in rows:
        assert r["center_return"] <= r["best_return"] and r["eval_episodes"] > 0


def test_each_learning_episode_starts_from_its_own_seed(tmp_path, method):
    m = built(method, tmp_path)
    played = m.play(8)
    obs = m.model.replay_buffer.observations[:, 0]
    starts = np.concatenate([[0], np.cumsum([e.length for e in played.episodes])[:-1]])
    env = make_env(m.config.env)
    for k, start in enumerate(starts):
        first, _ = env.reset(seed=episode_seed(0, LEARN_ONLINE, k, 0, 0))
        np.testing.assert_array_equal(obs[start], first)


def test_the_same_seed_gives_the_same_numbers_whatever_the_process_drew_before(tmp_path,
                                                                               method):
    import random

    import torch

    np.random.seed(1)
    before = (np.random.get_state(legacy=False)["state"]["key"].copy(), torch.get_rng_state())
    Runner(tiny_config(method, tmp_path / "a", episodes=20)).run()
    after = (np.random.get_state(legacy=False)["state"]["key"], torch.get_rng_state())
    np.testing.assert_array_equal(before[0], after[0])  # the process's generators: untouched
    assert torch.equal(before[1], after[1])
    np.random.standard_normal(7), torch.rand(3), random.random()  # the process draws
    Runner(tiny_config(method, tmp_path / "b", episodes=20)).run()
    assert strip_times(read_metrics(tmp_path / "a")) == strip_times(read_metrics(tmp_path / "b"))


def _leaves(tree, where="state"):
    if isinstance(tree, dict):
        for k, v in tree.items():
            assert isinstance(k, str), where
            yield from _leaves(v, f"{where}[{k!r}]")
    elif isinstance(tree, list | tuple):
        for i, v in enumerate(tree):
            yield from _leaves(v, f"{where}[{i}]")
    else:
        yield where, tree


def test_the_state_is_plain_values_and_arrays_and_loads_into_a_fresh_learner(tmp_path, method):
    m = built(method, tmp_path)
    m.play(10)
    for where, leaf in _leaves(m.state_dict()):
        assert leaf is None or type(leaf) in (bool, int, float, str, np.ndarray), where
        assert not isinstance(leaf, np.ndarray) or not leaf.dtype.hasobject, where
    fresh = built(method, tmp_path)
    fresh.load_state_dict(m.state_dict())
    a, b = m.play(6), fresh.play(6)
    assert [e.ret for e in a.episodes] == [e.ret for e in b.episodes]
    for x, y in zip(m.center.weights, fresh.center.weights, strict=True):
        np.testing.assert_array_equal(x, y)


def test_a_folder_copied_at_a_checkpoint_resumes_to_the_uninterrupted_numbers(tmp_path,
                                                                            monkeypatch, method):
    """What a kill -9 leaves: a checkpoint older than metrics.jsonl's last lines."""
    Runner(tiny_config(method, tmp_path / "full", episodes=20)).run()
    saves, original = [], runner_module.save_checkpoint

    def keep(folder, *args):
        original(folder, *args)
        saves.append(1)
        if len(saves) == 2:  # after iteration 2 (checkpoint_every = 2), before its record
            shutil.copytree(folder, tmp_path / "killed", ignore=shutil.ignore_patterns(".lock"))

    monkeypatch.setattr(runner_module, "save_checkpoint", keep)
    Runner(tiny_config(method, tmp_path / "cut", episodes=20)).run()
    monkeypatch.undo()
    Runner(tiny_config(method, tmp_path / "killed", episodes=20), resume=True).run()
    full = strip_times(read_metrics(tmp_path / "full"))
    assert strip_times(read_metrics(tmp_path / "killed")) == full
    assert strip_times(read_metrics(tmp_path / "cut")) == full


def test_show_evaluate_and_report_read_the_folder_and_crafted_files_run_nothing(tmp_path,
                                                                              capsys, method):
    from tests.run.test_checkpoint import WritesMarker, edited, members, rename_first, zipped

    folder = tmp_path / "r"
    Runner(tiny_config(method, folder, episodes=15)).run()
    assert main(["show", str(folder)]) == 0
    assert "training" in capsys.readouterr().out
    assert main(["evaluate", str(folder), "--episodes", "2", "--workers", "1"]) == 0
    assert "best" in capsys.readouterr().out
    assert main(["report", str(folder), "--out", str(tmp_path / "report")]) == 0
    assert method in (tmp_path / "report" / "table.md").read_text()
    capsys.readouterr()
    actor, meta = load_policy(folder / "best_policy.npz")
    narrower = MLPPolicy((actor.weights[0][:8], actor.weights[-1][:, :8]),
                         (actor.biases[0][:8], actor.biases[-1]), actor.action_low,
                         actor.action_high)
    narrower.save(tmp_path / "other.npz", **meta)
    shutil.copy(folder / "best_policy.npz", tmp_path / "own.npz")
    shutil.copy(tmp_path / "other.npz", folder / "best_policy.npz")
    assert main(["evaluate", str(folder), "--episodes", "1", "--workers", "1"]) == 1
    assert "does not belong to this run folder" in capsys.readouterr().err
    shutil.copy(tmp_path / "own.npz", folder / "best_policy.npz")
    marker = tmp_path / "pwned"
    hostile = np.empty(1, dtype=object)
    hostile[0] = WritesMarker(marker)
    data = (folder / CHECKPOINT_FILE).read_bytes()
    files = members(data)
    head = json.loads(files[STATE_MEMBER])
    buffer = io.BytesIO()
    np.save(buffer, hostile, allow_pickle=True)
    files[head["state"]["method"]["model"]["replay"]["observations"]["$array"]] = buffer.getvalue()
    for crafted, expected in ((edited(data, rename_first("MLPPolicy")), "not among the value types"),
                              (zipped(files), "not a plain .npy array")):
        (folder / CHECKPOINT_FILE).write_bytes(crafted)
        assert main(["resume", str(folder), "--episodes", "20", "--no-progress"]) == 1
        assert expected in capsys.readouterr().err
    (folder / CHECKPOINT_FILE).write_bytes(data)
    arrays = dict(np.load(folder / "best_policy.npz"))
    np.savez(folder / "best_policy.npz", **{**arrays, "weight_0": hostile})
    assert main(["evaluate", str(folder), "--episodes", "1", "--workers", "1"]) == 1
    assert "Cannot read an MLP policy" in capsys.readouterr().err
    assert not marker.exists()


def test_the_hyperparameters_are_sb3s_defaults_with_rl_zoos_changes(method):
    import stable_baselines3

    from bps.methods.zoo import SB3_DEFAULTS

    cls = getattr(stable_baselines3, method.upper())
    signature = inspect.signature(cls.__init__).parameters
    defaults = SB3_DEFAULTS[method]
    for name, value in defaults.items():
        if name in signature and name not in ("action_noise", "ent_coef"):
            assert signature[name].default == value, name
    if method == "sac":
        assert signature["ent_coef"].default == defaults["ent_coef"]
    model = cls("MlpPolicy", make_env(make_config(method, "inverted-pendulum").env), device="cpu")
    assert tuple(model.policy.net_arch) == defaults["net_arch"]
    hopper, swimmer = make_config(method, "hopper"), make_config(method, "swimmer-v5")
    assert hopper.deeprl.learning_starts == swimmer.deeprl.learning_starts == 10_000
    assert swimmer.deeprl.gamma == {"sac": 0.999, "td3": 0.9999}[method]
    assert hopper.deeprl.gamma == 0.99 and not hopper.env.normalize_observations
    assert make_config(method, "inverted-pendulum").deeprl.learning_starts == 100  # not tuned


def test_a_budget_below_an_iteration_plays_exactly_the_budget(tmp_path, method):
    config = tiny_config(method, tmp_path / "r", episodes=3)
    config = config.replace(run=dataclasses.replace(config.run, eval_episodes=1))
    state = Runner(config).run()
    assert [r["episodes"] for r in read_metrics(tmp_path / "r")] == [3]
    assert state.method.model._episode_num == 3
