"""CMA-ES against pycma driven directly (same x0, σ₀, seed and default population), its
normalizer, its improvement on a quadratic, and its state: told (x, f) pairs replayed into a
fresh strategy give the numbers of an uninterrupted run."""

import dataclasses
import math

import cma
import numpy as np
import pytest

from bps.configure import make_config
from bps.errors import CheckpointError
from bps.methods.cma_es import CMAES, sampler_seed
from bps.methods.registry import get_method
from bps.presets import TASKS
from tests.methods.helpers import episode, spec

SWIMMER = spec(obs_dim=8, act_dim=2)  # d = 16, Swimmer's shape
TARGET = np.linspace(-0.05, 0.05, 16)
SCALES = np.geomspace(1.0, 30.0, 16)  # an ill-conditioned quadratic, which C should learn


def cost(x):
    """A deterministic quadratic that pycma minimizes; the method maximizes J = −cost."""
    return float(np.sum((SCALES * (x - TARGET)) ** 2))


def cmaes(task="swimmer", seed=3, obs_spec=SWIMMER, **env):
    config = make_config("cma-es", task)
    if env:
        config = config.replace(env=dataclasses.replace(config.env, **env))
    return CMAES(config, obs_spec, seed)


def generation(method, states=None):
    """Ask, play every candidate once on `cost`, tell; the candidates, `λ x d`."""
    request = method.ask()
    X = np.array([p.theta for p in request.policies])
    groups = [[episode(-cost(x), None if states is None else states[k], act_dim=2)]
              for k, x in enumerate(X)]
    method.tell(groups)
    return X


@pytest.fixture
def global_numpy_seed_restored():
    state = np.random.get_state()
    yield
    np.random.set_state(state)


def test_the_method_is_pycma_driven_directly(tmp_path, monkeypatch, global_numpy_seed_restored):
    monkeypatch.chdir(tmp_path)  # pycma's own defaults may write its log files
    method = cmaes(seed=3)
    sigma0 = TASKS["swimmer"].ars.noise
    assert method.config.cma.sigma0 == sigma0 == 0.01
    # pycma's defaults, its own seed option (NumPy's global generator) and no popsize given
    es = cma.CMAEvolutionStrategy(np.zeros(16), sigma0, {"seed": sampler_seed(3), "verbose": -9})
    assert es.popsize == method.upcoming_episodes() == 4 + math.floor(3 * math.log(16)) == 12
    for _ in range(25):
        X_direct = np.array(es.ask())
        request = method.ask()
        X = np.array([p.theta for p in request.policies])
        np.testing.assert_array_equal(X, X_direct)
        es.tell(list(X_direct), [cost(x) for x in X_direct])
        metrics = method.tell([[episode(-cost(x))] for x in X])
        np.testing.assert_array_equal(method.theta, es.mean)
        np.testing.assert_array_equal(method.center.theta, es.mean)
        assert metrics["cma/sigma"] == es.sigma
    assert method.iteration == 25 and metrics["step/norm"] > 0
    assert metrics["cma/best_objective"] == -min(cost(x) for x in X)


def test_another_seed_draws_other_candidates():
    a, b = cmaes(seed=3), cmaes(seed=4)
    assert not np.array_equal(generation(a), generation(b))


def test_it_closes_in_on_the_optimum_of_a_quadratic():
    method = cmaes(seed=0)
    start = cost(method.theta)
    for _ in range(150):
        generation(method)
    assert cost(method.theta) < 1e-3 * start
    # C learns the scales (900 between the last and the first axis once learned; 1 at C₀ = I)
    variances = np.diag(method._strategy().C)
    assert variances[-1] < variances[0] / 20


def test_the_normalizer_follows_every_candidates_states_where_the_task_uses_one():
    hopper_like = cmaes("hopper", obs_spec=spec(obs_dim=2, act_dim=1))
    assert hopper_like.config.env.normalize_observations  # Hopper's preset normalizes
    lam = hopper_like.popsize
    states = [np.array([[float(k), 2.0 * k], [1.0, -1.0]]) for k in range(lam)]
    request = hopper_like.ask()
    hopper_like.tell([[episode(0.1 * k, states[k])] for k in range(lam)])
    expected = np.concatenate(states)
    assert hopper_like.normalizer.n == 2 * lam
    np.testing.assert_allclose(hopper_like.normalizer.shift, expected.mean(0))
    np.testing.assert_allclose(hopper_like.normalizer.std, expected.std(0))
    assert all(p.normalizer.n == 0 for p in request.policies)  # played under the old one
    assert hopper_like.center.normalizer.n == 2 * lam
    swimmer = cmaes("swimmer", obs_spec=spec(obs_dim=2, act_dim=1))
    swimmer.ask()
    swimmer.tell([[episode(0.1 * k, states[k])] for k in range(lam)])
    assert swimmer.normalizer.n == 0  # Swimmer's does not


def test_a_loaded_state_replays_to_the_numbers_of_an_uninterrupted_run():
    full, cut = cmaes(), cmaes()
    for _ in range(7):
        generation(full)
        generation(cut)
    state = cut.state_dict()
    assert state["told_x"].shape == (7, 12, 16) and state["told_f"].shape == (7, 12)
    resumed = cmaes()
    resumed.load_state_dict(state)
    assert resumed._es is None  # rebuilt from the history when first needed
    for _ in range(5):
        np.testing.assert_array_equal(generation(resumed), generation(full))
        np.testing.assert_array_equal(resumed.theta, full.theta)
    assert resumed._es.sigma == full._es.sigma
    np.testing.assert_array_equal(resumed._es.C, full._es.C)


def test_a_state_through_the_checkpoint_encoding_holds_only_data_and_replays():
    import json

    from bps.run.encoding import decode, encode

    full, cut = cmaes(), cmaes()
    for _ in range(4):
        generation(full)
        generation(cut)
    cut.ask()  # saved between ask and tell: the resumed run asks the same generation again
    tree, arrays = encode(cut.state_dict())
    text = json.dumps(tree)
    assert "cma" not in text.replace("cma/", "") and "RandomState" not in text
    resumed = cmaes()
    resumed.load_state_dict(decode(json.loads(text), arrays.__getitem__))
    for _ in range(3):
        np.testing.assert_array_equal(generation(resumed), generation(full))


def test_a_history_that_does_not_replay_is_refused():
    method = cmaes()
    for _ in range(3):
        generation(method)
    state = method.state_dict()
    tampered = {**state, "told_x": state["told_x"].copy()}
    tampered["told_x"][1, 0, 0] += 1e-9
    other = cmaes()
    other.load_state_dict(tampered)
    with pytest.raises(CheckpointError, match="generation 1 of the saved CMA-ES history"):
        other.ask()
    wrong_mean = cmaes()
    wrong_mean.load_state_dict({**state, "theta": state["theta"] + 1.0})
    with pytest.raises(CheckpointError, match="does not replay to the saved mean"):
        wrong_mean.ask()


@pytest.mark.parametrize("change,message", [
    (lambda s: s.pop("told_f"), "told_f"),
    (lambda s: s.update(told_f=np.zeros((2, 12))), r"told_f is a float64 array of shape \(2, 12\)"),
    (lambda s: s.update(told_x=[1.0]), "told_x is a list"),
    (lambda s: s.update(iteration=-1), "iteration is -1"),
    (lambda s: s.update(normalizer=None), "normalizer is a NoneType"),
])
def test_a_malformed_state_names_the_part_that_does_not_fit(change, message):
    method = cmaes()
    for _ in range(3):
        generation(method)
    state = dict(method.state_dict())
    change(state)
    with pytest.raises(CheckpointError, match=message):
        cmaes().load_state_dict(state)


def test_it_learns_to_balance_the_pendulum(tmp_path):
    """Through the runner, on InvertedPendulum cut to 60-step episodes: 20 generations take
    the center from falling (return 26 on seed 0) to the 60 steps' maximum."""
    from bps.run import Runner
    from bps.run.records import read_metrics
    from tests.run.tiny import tiny_config

    Runner(tiny_config("cma-es", tmp_path / "r", seed=0, episodes=160)).run()
    rows = read_metrics(tmp_path / "r")
    assert rows[0]["center_return"] < 40
    assert rows[-1]["center_return"] == rows[-1]["best_return"] == 60.0


def test_a_population_of_one_is_refused_with_its_flag(tmp_path, capsys):
    from bps.cli import main

    args = ["run", "cma-es", "swimmer", "--episodes", "10", "--out", str(tmp_path / "r")]
    assert main([*args, "--cma.popsize", "1"]) == 1
    err = capsys.readouterr().err
    assert "cma.popsize (--cma.popsize) must be 0" in err and "Traceback" not in err
    assert not (tmp_path / "r").exists()
    config = make_config("cma-es", "swimmer")
    two = config.replace(cma=dataclasses.replace(config.cma, popsize=2))
    assert CMAES(get_method("cma-es").validate(two), SWIMMER, 0).upcoming_episodes() == 2
