"""Plain-array policy files: what the arrays compute, what a reader gets back, what it refuses."""

import json

import numpy as np
import pytest

from bps.errors import CheckpointError
from bps.policies import LinearPolicy, Normalizer
from bps.policies.plain import FORMAT, plain_actions, read_plain, read_values, write_plain
from bps.policies.shape import PolicyShape


def a_policy(squash="tanh", obs=5, act=3, seed=0, hidden=0):
    rng = np.random.default_rng(seed)
    normalizer = Normalizer.identity(obs).update(rng.normal(2.0, 3.0, size=(40, obs)))
    return LinearPolicy(rng.normal(size=PolicyShape(obs, act, hidden).dim), normalizer,
                        -rng.uniform(1, 2, act), rng.uniform(0.5, 3, act), squash, hidden)


META = {"env_id": "Toy-v0", "env_kwargs": {"xml_file": "toy.xml", "frame_skip": 4},
        "max_episode_steps": 200, "observation_low": np.array([-np.inf, -1.0, -2, -3, -4]),
        "observation_high": np.array([np.inf, 1.0, 2, 3, 4])}


@pytest.mark.parametrize("kind", ["npz", "json"])
@pytest.mark.parametrize("squash", ["tanh", "clip"])
@pytest.mark.parametrize("hidden", [0, 3])
def test_the_arrays_give_the_policys_actions_and_read_back_as_the_same_policy(tmp_path, kind,
                                                                              squash, hidden):
    policy = a_policy(squash, hidden=hidden)
    path = tmp_path / f"p.{kind}"
    write_plain(path, policy, META, kind)
    states = np.random.default_rng(1).normal(2.0, 6.0, size=(1000, 5))
    # what the file's arrays compute, written out here by hand, is the policy's own action
    v = read_values(path)
    mu, sd = (np.asarray(v[k], float) for k in ("obs_mean", "obs_std"))
    if hidden:
        W1, b1, W2 = (np.asarray(v[k], float) for k in ("W1", "b1", "W2"))
        assert W1.shape == (3, 5) and b1.shape == (3,) and W2.shape == (3, 3) and "W" not in v
        assert v["version"] == 2 and v["hidden"] == 3
        z = np.tanh((states - mu) / sd @ W1.T + b1) @ W2.T
    else:
        assert v["version"] == 1 and "hidden" not in v and "W1" not in v
        z = (states - mu) / sd @ np.asarray(v["W"], float).T
    u = np.tanh(z) if squash == "tanh" else np.clip(z, -1, 1)
    low, high = np.asarray(v["action_low"]), np.asarray(v["action_high"])
    by_hand = low + (high - low) * (u + 1) / 2
    np.testing.assert_allclose(by_hand, policy(states), rtol=0, atol=1e-12)
    np.testing.assert_allclose(plain_actions(v, states), policy(states), rtol=0, atol=1e-12)
    if squash == "clip":
        assert np.any(np.abs(z) > 1)  # the clip is exercised
    back, meta = read_plain(path)
    np.testing.assert_array_equal(back.theta, policy.theta)
    assert back.normalizer.n == policy.normalizer.n and back.squash == squash
    assert back.hidden == hidden and "hidden" not in meta
    for a, b in zip(back.normalizer[1:], policy.normalizer[1:], strict=True):
        np.testing.assert_array_equal(a, b)
    assert meta["env_id"] == "Toy-v0" and meta["env_kwargs"] == META["env_kwargs"]
    assert meta["max_episode_steps"] == 200 and meta["format"] == FORMAT
    np.testing.assert_array_equal(meta["observation_low"], META["observation_low"])


def test_json_is_strict_json_with_null_for_an_unbounded_observation(tmp_path):
    path = tmp_path / "p.json"
    write_plain(path, a_policy(), META, "json")
    text = path.read_text()
    assert "Infinity" not in text and "NaN" not in text
    values = json.loads(text)
    assert values["observation_low"][0] is None and values["observation_high"][1] == 1.0
    assert np.asarray(values["W"]).shape == (3, 5)


def test_an_npz_export_needs_no_pickle_and_keeps_its_name(tmp_path):
    path = tmp_path / "policy.bin"
    write_plain(path, a_policy(), META, "npz")
    assert path.exists() and not (tmp_path / "policy.bin.npz").exists()
    with np.load(path, allow_pickle=False) as f:  # every entry is a plain array or text
        assert json.loads(str(f["env_kwargs"])) == META["env_kwargs"]
        assert f["W"].shape == (3, 5)


def edited(tmp_path, change):
    path = tmp_path / "p.json"
    write_plain(path, a_policy(), META, "json")
    values = json.loads(path.read_text())
    change(values)
    path.write_text(json.dumps(values))
    return path


@pytest.mark.parametrize("change,message", [
    (lambda v: v.update(format="other"), "is not a policy exported by `bps export`"),
    (lambda v: v.update(version=3), "layout version 3; this BPS reads versions 1, 2"),
    (lambda v: v.update(version=2), "lacks W1, b1, W2, hidden"),
    (lambda v: v.pop("normalizer_m2"), "lacks normalizer_m2"),
    (lambda v: v.update(obs_mean=[0.0] * 4), "inconsistent shapes .*obs_mean has shape \\(4,\\)"),
    (lambda v: v.update(obs_std=[1.0] * 5), "obs_mean and obs_std disagree"),
    (lambda v: v.update(squash="relu"), "squash 'relu'"),
    (lambda v: v.update(W="abc"), "non-numeric"),
])
def test_edited_or_foreign_files_are_refused_with_the_fix(tmp_path, change, message):
    with pytest.raises(CheckpointError, match=message):
        read_plain(edited(tmp_path, change))


@pytest.mark.parametrize("change,message", [
    (lambda v: v.update(hidden=0), "hidden 0; expected a whole number ≥ 1"),
    (lambda v: v.update(hidden=4), "W1 has shape \\(3, 5\\); b1 has shape \\(3,\\); W2 has shape"),
    (lambda v: v.update(b1=[0.0] * 2), "b1 has shape \\(2,\\)"),
    (lambda v: v.pop("W2"), "lacks W2"),
])
def test_an_edited_hidden_layer_is_refused_with_the_fix(tmp_path, change, message):
    path = tmp_path / "p.json"
    write_plain(path, a_policy(hidden=3), META, "json")
    values = json.loads(path.read_text())
    change(values)
    path.write_text(json.dumps(values))
    with pytest.raises(CheckpointError, match=message):
        read_plain(path)


def test_a_file_that_is_not_an_export(tmp_path):
    path = tmp_path / "p.npz"
    path.write_text("not a zip")
    with pytest.raises(CheckpointError, match="Cannot read"):
        read_plain(path)
