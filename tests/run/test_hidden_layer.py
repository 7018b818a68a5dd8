"""Runs of every method that searches θ with a hidden layer (--policy.hidden): they start at the
hidden layer's θ₀, draw their own numbers as with the linear policy, move both layers, and what
they write reads back as the policy they searched."""

import numpy as np
import pytest

import bps
from bps.configure import make_config
from bps.envs.make import inspect_env
from bps.envs.rollout import play_episode
from bps.methods.registry import METHODS, get_method
from bps.policies.onnx_graph import onnx_actions
from bps.policies.plain import plain_actions, read_values
from bps.policies.saved import load_policy
from bps.policies.shape import PolicyShape
from bps.run.checkpoint import load_checkpoint
from bps.run.export import export_run
from bps.run.records import BEST_POLICY, FINAL_POLICY, read_metrics
from bps.run.runner import Runner
from tests.run.tiny import tiny_config, with_hidden

SEARCHING = sorted(name for name, spec in METHODS.items() if not spec.reference)


@pytest.mark.parametrize("name", SEARCHING)
def test_a_method_starts_at_the_hidden_layers_theta_0_with_the_linear_policys_streams(name):
    config = make_config(name, "inverted-pendulum")
    spec = inspect_env(config.env)
    linear = get_method(name).build(config, spec, 3)
    hidden = get_method(name).build(with_hidden(config, 6), spec, 3)
    shape = PolicyShape(spec.obs_dim, spec.act_dim, 6)
    np.testing.assert_array_equal(linear.theta, np.zeros(spec.obs_dim * spec.act_dim))
    np.testing.assert_array_equal(hidden.theta, shape.initial(3))
    assert hidden.center.hidden == 6 and hidden.center.theta.shape == (shape.dim,)
    np.testing.assert_array_equal(hidden.center(np.ones(spec.obs_dim)),
                                  linear.center(np.ones(spec.obs_dim)))  # the first action: 0
    assert hidden.rng.bit_generator.state == linear.rng.bit_generator.state


@pytest.mark.parametrize("name", SEARCHING)
def test_a_short_run_searches_both_layers_and_writes_the_policy_it_searched(tmp_path, name):
    folder = tmp_path / name
    config = with_hidden(tiny_config(name, folder, episodes=40), 4)
    Runner(config).run()
    assert read_metrics(folder)[-1]["episodes"] <= 40
    spec = inspect_env(config.env)
    shape = PolicyShape(spec.obs_dim, spec.act_dim, 4)
    center = load_checkpoint(folder).method.center
    final, _ = load_policy(folder / FINAL_POLICY)
    best, _ = load_policy(folder / BEST_POLICY)
    assert final.hidden == best.hidden == 4 and final.theta.shape == (shape.dim,)
    np.testing.assert_array_equal(final.theta, center.theta)
    W1, b1, W2 = shape.layers(final.theta)
    W1_0 = shape.layers(shape.initial(config.run.seed)).W1
    assert np.any(W1 != W1_0) and np.any(W2 != 0)  # the search moved both layers
    states = np.random.default_rng(0).normal(0.0, 1.0, (50, spec.obs_dim))
    np.testing.assert_array_equal(bps.load_run(folder, "final").policy(states), center(states))


def test_a_run_with_a_hidden_layer_exports_the_actions_bps_plays(finished_mlp_run, tmp_path):
    run = bps.load_run(finished_mlp_run)
    assert run.policy.hidden == 4
    env = run.make_env()
    states = np.concatenate([play_episode(env, run.policy, 500 + s, 0.99, 1.0).transitions.observations
                             for s in range(80)])[:1000]
    assert len(states) == 1000
    ours = run.policy(states)
    export_run(finished_mlp_run, tmp_path / "policy.onnx")
    onnx = onnx_actions((tmp_path / "policy.onnx").read_bytes(), states)
    assert np.max(np.abs(onnx - ours)) <= 1e-6
    for suffix in (".npz", ".json"):
        export_run(finished_mlp_run, tmp_path / f"policy{suffix}")
        arrays = plain_actions(read_values(tmp_path / f"policy{suffix}"), states)
        assert np.max(np.abs(arrays - ours)) <= 1e-6
