"""The running normalizer against numpy on the concatenated data."""

import itertools

import numpy as np

from bps.policies import LinearPolicy, Normalizer


def test_batched_updates_equal_numpy_statistics_of_all_states():
    rng = np.random.default_rng(0)
    batches = [rng.normal(3.0, 2.0, size=(n, 4)) * [1, 10, 0.1, 1] for n in (1, 7, 50, 333)]
    norm = Normalizer.identity(4)
    for b in batches:
        norm = norm.update(b)
    allx = np.concatenate(batches)
    np.testing.assert_allclose(norm.mean, allx.mean(0), rtol=1e-12)
    np.testing.assert_allclose(norm.std, allx.std(0), rtol=1e-12)
    np.testing.assert_allclose(norm(allx), (allx - allx.mean(0)) / allx.std(0), rtol=1e-10)


def test_identity_at_start_and_std_floor():
    norm = Normalizer.identity(3)
    x = np.array([[1.0, -2.0, 3.0]])
    np.testing.assert_array_equal(norm(x), x)
    const = norm.update(np.ones((10, 3)))
    assert np.all(const.std == 1e-6)


def test_policy_action_box_rescaling_and_save_load(tmp_path):
    rng = np.random.default_rng(1)
    norm = Normalizer.identity(3).update(rng.normal(size=(20, 3)))
    policy = LinearPolicy(rng.normal(size=6), norm, np.array([-3.0, 0.0]), np.array([3.0, 1.0]))
    s = rng.normal(size=(5, 3))
    t = np.tanh(norm(s) @ policy.theta.reshape(2, 3).T)
    np.testing.assert_allclose(policy(s), np.stack([3 * t[:, 0], (t[:, 1] + 1) / 2], 1))
    assert LinearPolicy(np.zeros(6), norm, policy.action_low, policy.action_high)(s)[0, 0] == 0.0
    policy.save(tmp_path / "p.npz", env_id="X-v0")
    loaded, meta = LinearPolicy.load(tmp_path / "p.npz")
    np.testing.assert_array_equal(loaded(s), policy(s))
    assert meta == {"env_id": "X-v0"}


def test_clipped_policy_is_the_raw_linear_action_clipped_to_the_box(tmp_path):
    rng = np.random.default_rng(3)
    norm = Normalizer.identity(3).update(rng.normal(size=(20, 3)))
    low, high = np.array([-3.0, 0.0]), np.array([3.0, 1.0])
    policy = LinearPolicy(rng.normal(size=6), norm, low, high, squash="clip")
    s = rng.normal(size=(50, 3))
    z = norm(s) @ policy.theta.reshape(2, 3).T
    assert (np.abs(z) > 1).any() and (np.abs(z) < 1).any()  # both regimes are exercised
    expected = np.stack([np.clip(3 * z[:, 0], -3, 3), np.clip((z[:, 1] + 1) / 2, 0, 1)], 1)
    np.testing.assert_allclose(policy(s), expected)
    policy.save(tmp_path / "p.npz")
    loaded, _ = LinearPolicy.load(tmp_path / "p.npz")
    assert loaded.squash == "clip"
    np.testing.assert_array_equal(loaded(s), policy(s))


def test_fast_actor_equals_the_policy():
    rng = np.random.default_rng(2)
    norm = Normalizer.identity(3).update(rng.normal(2.0, 3.0, size=(20, 3)))
    boxes = ((np.array([-1.0, -1.0]), np.array([1.0, 1.0])),
             (np.array([-3.0, 0.0]), np.array([3.0, 1.0])))
    for (low, high), squash in itertools.product(boxes, ("tanh", "clip")):
        policy = LinearPolicy(3 * rng.normal(size=6), norm, low, high, squash)
        act = policy.actor()
        for s in rng.normal(size=(5, 3)):
            np.testing.assert_allclose(act(s), policy(s[None])[0], rtol=1e-12, atol=1e-14)
