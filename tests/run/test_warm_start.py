"""--init-policy: every method starts at the given policy and its normalizer; a policy that does
not fit the task is refused before anything is made."""

import dataclasses
import json
import shutil

import numpy as np
import pytest

from bps.cli import main
from bps.config import to_jsonable
from bps.configure import make_config
from bps.envs.evaluator import EvalJob, Evaluator
from bps.envs.make import inspect_env
from bps.envs.seeds import EVALUATE, LEARN, episode_seed
from bps.errors import BPSError
from bps.methods.base import visited_states
from bps.methods.registry import METHODS, get_method
from bps.policies import LinearPolicy, Normalizer
from bps.run.deploy import evaluate_run
from bps.run.export import export_run
from bps.run.records import INIT_POLICY, read_config, read_metrics
from bps.run.runner import Runner, resume
from tests.run.tiny import DEEPRL, strip_times, tiny_config

FIRST_ITERATION = 7
"""The tiny configuration's first iteration, for every method: 2 + 6 − 1 (local BO), 2 · 3 (ARS)."""


def start_for(config, seed=0):
    """A policy of the config's task with a normalizer that is not the identity."""
    spec = inspect_env(config.env)
    rng = np.random.default_rng(seed)
    normalizer = Normalizer.identity(spec.obs_dim).update(rng.normal(0.1, 0.3, (50, spec.obs_dim)))
    return LinearPolicy(rng.normal(0.0, 0.3, spec.policy_dim), normalizer, spec.action_low,
                        spec.action_high, config.policy.squash)


def saved(policy, config, path):
    policy.save(path, env=json.dumps(to_jsonable(config.env)))
    return path


def with_start(config, path, **run_fields):
    return config.replace(run=dataclasses.replace(config.run, init_policy=path, **run_fields))


def fresh_returns(config, policy, iteration, index, episodes):
    """The returns of `policy` on the runner's re-evaluation seeds, played here."""
    seeds = tuple(episode_seed(config.run.seed, EVALUATE, iteration, index, e)
                  for e in range(episodes))
    with Evaluator(config.env, workers=1) as evaluator:
        return [e.ret for e in evaluator([EvalJob(policy, seeds, record=False)])[0]]


@pytest.mark.parametrize("name", sorted(n for n, spec in METHODS.items() if not spec.reference))
def test_every_method_starts_at_the_given_policy(tmp_path, name):
    config = tiny_config(name, tmp_path / "run", episodes=8 if name == "cma-es" else FIRST_ITERATION)
    config = config.replace(run=dataclasses.replace(config.run, eval_episodes=3))
    start = start_for(config)
    Runner(with_start(config, saved(start, config, tmp_path / "start.npz"))).run()
    first = read_metrics(tmp_path / "run")[0]
    # the first center is the start: its fresh episodes, replayed here, give its return
    assert first["center_return"] == pytest.approx(
        np.mean(fresh_returns(config, start, 0, 0, 3)), rel=1e-12)
    assert first["center_return"] != pytest.approx(  # and θ₀ = 0 would not have
        np.mean(fresh_returns(config, dataclasses.replace(start, theta=0 * start.theta), 0, 0, 3)))
    copy, meta = LinearPolicy.load(tmp_path / "run" / INIT_POLICY)
    np.testing.assert_array_equal(copy.theta, start.theta)
    assert copy.normalizer.n == start.normalizer.n and meta["source"] == str(tmp_path / "start.npz")
    np.testing.assert_array_equal(copy.normalizer.m2, start.normalizer.m2)
    assert read_config(tmp_path / "run").run.init_policy == tmp_path / "start.npz"


@pytest.mark.parametrize("name", [pytest.param("sac", marks=DEEPRL),
                                  pytest.param("td3", marks=DEEPRL)])
def test_a_deep_rl_reference_refuses_a_start_policy_and_its_actor_starts_no_run(tmp_path, capsys,
                                                                               name):
    """sac and td3 train their MLP actor from their own initial weights; their actor, a policy of
    another form, cannot start a linear policy search, nor be exported as one."""
    config = tiny_config("mpd", tmp_path / "linear", episodes=FIRST_ITERATION)
    start = saved(start_for(config), config, tmp_path / "start.npz")
    deep = tiny_config(name, tmp_path / "deep", episodes=3)
    assert main(["run", name, "inverted-pendulum", "--episodes", "3", "--no-progress",
                 "--init-policy", str(start), "--out", str(tmp_path / "refused")]) == 1
    assert "cannot start it" in capsys.readouterr().err
    Runner(deep).run()
    assert main(["run", "mpd", "inverted-pendulum", "--no-progress", "--init-policy",
                 str(tmp_path / "deep"), "--out", str(tmp_path / "from-deep")]) == 1
    assert "MLP actor of a deep-RL run" in capsys.readouterr().err
    with pytest.raises(BPSError, match="writes the policies BPS searches"):
        export_run(tmp_path / "deep", tmp_path / "actor.npz")


@pytest.mark.parametrize("name", ["mpd", "ars"])
def test_the_normalizer_goes_on_from_the_given_statistics(name):
    config = make_config(name, "hopper")  # both normalize on Hopper (ARS: its v2-t)
    assert config.env.normalize_observations or config.ars.variant.startswith("v2")
    config = config.replace(bo=dataclasses.replace(config.bo, window=6, queries=2))
    start = start_for(config)
    method = get_method(name).build(config, inspect_env(config.env), 0, start)
    played = []
    with Evaluator(config.env, workers=1) as evaluator:
        while method.iteration == 0:
            request = method.ask()
            results = evaluator([EvalJob(p, (episode_seed(0, LEARN, 0, i, 0),))
                                 for i, p in enumerate(request.policies)])
            if not request.plays_center:  # the center's episodes do not update it
                played.extend(results)
            method.tell(results)
    states = visited_states(played)
    n0, mean0 = start.normalizer.n, start.normalizer.mean
    assert method.normalizer.n == n0 + len(states)
    np.testing.assert_allclose(method.normalizer.mean,
                               (n0 * mean0 + states.sum(0)) / (n0 + len(states)), rtol=1e-10)


def test_a_run_started_from_a_run_folder_first_plays_what_evaluate_measures(finished_run, tmp_path):
    """The source's best policy, evaluated by `bps evaluate`, and the first center of a run
    started from it agree within the noise of the episodes each played (and θ₀ = 0 does not)."""
    source = tmp_path / "source"
    shutil.copytree(finished_run, source)
    config = read_config(source)
    saved(start_for(config, seed=7), config, source / "best_policy.npz")  # far from θ = 0
    out = tmp_path / "warm"
    options = ["--episodes", str(FIRST_ITERATION), "--bo.window", "6", "--bo.queries", "2",
               "--bo.gp-restarts", "4", "--bo.acquisition-restarts", "4",
               "--env.max-episode-steps", str(config.env.max_episode_steps),
               "--eval-episodes", "5", "--workers", "1", "--no-progress"]
    assert main(["run", "mpd", "inverted-pendulum", *options, "--init-policy", str(source),
                 "--out", str(out)]) == 0
    center = read_metrics(out)[0]["center_return"]
    measured = evaluate_run(source, episodes=20, workers=1)["best"]
    noise = 3 * measured.std_return * np.sqrt(1 / 5 + 1 / 20)
    assert abs(center - measured.mean_return) <= noise
    zero = LinearPolicy.load(out / INIT_POLICY)[0]
    zero = dataclasses.replace(zero, theta=0 * zero.theta)
    assert abs(np.mean(fresh_returns(read_config(out), zero, 0, 0, 5)) - measured.mean_return) > noise


def test_a_warm_started_run_resumes_without_its_source(tmp_path):
    config = tiny_config("mpd", tmp_path / "a", episodes=24)
    source = saved(start_for(config), config, tmp_path / "start.npz")
    Runner(with_start(config, source)).run()
    Runner(with_start(config, source, out=tmp_path / "b", episodes=15)).run()
    source.unlink()  # the checkpoint holds the state: the source is no longer needed
    resume(tmp_path / "b", episodes=24)
    assert strip_times(read_metrics(tmp_path / "b")) == strip_times(read_metrics(tmp_path / "a"))


TINY = ["--episodes", "30", "--bo.window", "6", "--bo.queries", "2", "--env.max-episode-steps",
        "50", "--workers", "1", "--no-progress"]


def refused(capsys, tmp_path, source, task="inverted-pendulum", *extra):
    out = tmp_path / "refused"
    code = main(["run", "mpd", task, *TINY, *extra, "--init-policy", str(source), "--out", str(out)])
    assert code == 1 and not out.exists()
    return capsys.readouterr().err


def test_a_policy_that_does_not_fit_is_refused_with_what_was_expected(finished_run, tmp_path,
                                                                     capsys):
    config = make_config("mpd", "swimmer")
    swimmer = saved(start_for(config), config, tmp_path / "swimmer.npz")
    assert "was trained on Swimmer-v5, but this run's task is inverted-pendulum" in \
        refused(capsys, tmp_path, swimmer)
    bare = tmp_path / "bare.npz"
    start_for(config).save(bare)  # no environment recorded: the shapes tell
    err = refused(capsys, tmp_path, bare)
    assert "maps 8 observations to 2 actions (d = 16), but inverted-pendulum" in err
    assert "4 observations and 1 actions" in err
    export_run(finished_run, tmp_path / "p.json")
    values = json.loads((tmp_path / "p.json").read_text())
    values["action_low"] = [-1.0]
    (tmp_path / "box.json").write_text(json.dumps(values))
    assert "action box" in refused(capsys, tmp_path, tmp_path / "box.json")
    assert "--policy.squash tanh" in refused(capsys, tmp_path, tmp_path / "p.json",
                                             "inverted-pendulum", "--policy.squash", "clip")
    values["W"] = [[float("nan")] * 4]
    values["action_low"] = json.loads((tmp_path / "p.json").read_text())["action_low"]
    (tmp_path / "nan.json").write_text(json.dumps(values))
    assert "non-finite" in refused(capsys, tmp_path, tmp_path / "nan.json")


def test_what_is_not_a_policy_is_refused(finished_run, tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("θ = 0")
    assert "neither a run folder, a .npz nor a .json" in \
        refused(capsys, tmp_path, tmp_path / "notes.txt")
    (tmp_path / "bad.json").write_text("{")
    assert "Cannot read" in refused(capsys, tmp_path, tmp_path / "bad.json")
    assert "does not exist" in refused(capsys, tmp_path, tmp_path / "missing.npz")
    export_run(finished_run, tmp_path / "p.onnx")
    assert "ONNX graph, which cannot start a run" in refused(capsys, tmp_path, tmp_path / "p.onnx")
    np.savez(tmp_path / "other.npz", weights=np.zeros(4))
    assert "without a policy" in refused(capsys, tmp_path, tmp_path / "other.npz")
    unfinished = tmp_path / "unfinished"
    shutil.copytree(finished_run, unfinished)
    (unfinished / "best_policy.npz").unlink()
    assert "has not finished" in refused(capsys, tmp_path, unfinished)
    assert "not a readable BPS run folder" in refused(capsys, tmp_path, tmp_path)
