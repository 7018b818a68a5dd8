"""The runner: budgets, determinism, and resume equals uninterrupted."""

import dataclasses
import os
import signal

import numpy as np
import pytest

from bps.methods.base import SELF_PLAYED
from bps.methods.registry import METHODS
from bps.run import RunInterrupted, Runner
from bps.run.records import BEST_POLICY, FINAL_POLICY, METRICS_FILE, read_metrics
from tests.run.tiny import DEEPRL, runnable, strip_times, tiny_config


@pytest.mark.parametrize("method", ["mpd", "ars", "abs", "cma-es"])
def test_same_seed_gives_identical_metrics_serial_or_parallel(tmp_path, method):
    a = Runner(tiny_config(method, tmp_path / "a", workers=1)).run()
    b = Runner(tiny_config(method, tmp_path / "b", workers=2)).run()
    rows_a, rows_b = read_metrics(tmp_path / "a"), read_metrics(tmp_path / "b")
    assert len(rows_a) >= 3
    assert strip_times(rows_a) == strip_times(rows_b)
    np.testing.assert_array_equal(a.method.theta, b.method.theta)
    c = Runner(tiny_config(method, tmp_path / "c", seed=1)).run()
    assert not np.array_equal(a.method.theta, c.method.theta)


@pytest.mark.parametrize("method", runnable(sorted(METHODS)))
def test_budget_counts_every_learning_episode(tmp_path, monkeypatch, method):
    """... and each method tells the cost of its next request before drawing it (what lets a
    finished run be given more episodes); a self-played request plays up to the budget, so the
    least it costs is one episode."""
    runner = Runner(tiny_config(method, tmp_path / "r", episodes=30))
    cls, checked = type(runner.state.method), []
    original = cls.ask

    def ask(self):
        expected = self.upcoming_episodes()
        request = original(self)
        self_played = request.role == SELF_PLAYED
        assert expected == (1 if self_played else len(request.policies) * request.episodes)
        checked.append(request.role)
        return request

    monkeypatch.setattr(cls, "ask", ask)
    state = runner.run()
    assert len(checked) >= 3
    rows = read_metrics(tmp_path / "r")
    assert state.episodes <= 30 and rows[-1]["episodes"] == state.episodes
    assert all(b["episodes"] > a["episodes"] for a, b in zip(rows, rows[1:], strict=False))
    if METHODS[method].has_initial_design:  # iteration 0: E center rollouts + n_max − 1 design points
        assert rows[0]["episodes"] == 2 + 6 - 1
    assert rows[-1]["eval_episodes"] > 0
    for key in ("best_return", "best_objective", "center_return", "time/simulation", "time/total"):
        assert key in rows[-1]
    assert all(b["best_return"] >= a["best_return"] for a, b in zip(rows, rows[1:], strict=False))
    assert (tmp_path / "r" / "final_policy.npz").exists()


def _interrupt_after(monkeypatch, runner, tells):
    """Send SIGTERM to ourselves after `tells` calls of the method's tell (mid-iteration)."""
    cls = type(runner.state.method)
    original, count = cls.tell, [0]

    def tell(self, episodes):
        out = original(self, episodes)
        count[0] += 1
        if count[0] == tells:
            os.kill(os.getpid(), signal.SIGTERM)
        return out

    monkeypatch.setattr(cls, "tell", tell)


@pytest.mark.parametrize("method,tells,workers", [
    ("mpd", 5, 1), ("mpd", 9, 2), ("ars", 4, 1), ("abs", 6, 1), ("gibo", 5, 1), ("cma-es", 3, 1),
    ("cma-es", 2, 2), pytest.param("sac", 3, 1, marks=DEEPRL),
    pytest.param("td3", 4, 2, marks=DEEPRL)])
def test_resume_equals_uninterrupted(tmp_path, monkeypatch, method, tells, workers):
    full = Runner(tiny_config(method, tmp_path / "full")).run()
    runner = Runner(tiny_config(method, tmp_path / "cut", workers=workers))
    _interrupt_after(monkeypatch, runner, tells)
    with pytest.raises(RunInterrupted, match="Resume with: bps resume"):
        runner.run()
    monkeypatch.undo()
    resumed = Runner(tiny_config(method, tmp_path / "cut", workers=workers), resume=True).run()
    assert strip_times(read_metrics(tmp_path / "cut")) == strip_times(read_metrics(tmp_path / "full"))
    np.testing.assert_array_equal(resumed.method.theta, full.method.theta)
    for a, b in zip(_layers(resumed.method.center), _layers(full.method.center), strict=True):
        np.testing.assert_array_equal(a, b)  # a deep actor's weights, or θ
    assert resumed.episodes == full.episodes


def _layers(policy):
    """A deep actor's weight matrices, or a linear policy's θ."""
    return policy.weights if hasattr(policy, "weights") else (policy.theta,)


def test_a_signal_while_the_last_iteration_closes_lets_the_run_finish(tmp_path, monkeypatch):
    """The budget is spent: the run writes its policies rather than a checkpoint of a finished
    state, so it ends as the uninterrupted run does and can still be given more episodes."""
    full = Runner(tiny_config("mpd", tmp_path / "full")).run()
    runner = Runner(tiny_config("mpd", tmp_path / "cut"))
    end = runner._end

    def signalled_end(*args, **kwargs):
        runner._request_stop(signal.SIGINT, None)
        return end(*args, **kwargs)

    monkeypatch.setattr(runner, "_end", signalled_end)
    state = runner.run()
    assert state.finished and runner._stop == "SIGINT"
    for name in (FINAL_POLICY, BEST_POLICY):
        np.testing.assert_array_equal(np.load(tmp_path / "cut" / name)["theta"],
                                      np.load(tmp_path / "full" / name)["theta"])
    assert strip_times(read_metrics(tmp_path / "cut")) == strip_times(read_metrics(tmp_path / "full"))
    np.testing.assert_array_equal(state.method.theta, full.method.theta)
    longer = Runner(tiny_config("mpd", tmp_path / "cut", episodes=60), resume=True).run()
    whole = Runner(tiny_config("mpd", tmp_path / "whole", episodes=60)).run()
    assert strip_times(read_metrics(tmp_path / "cut")) == strip_times(read_metrics(tmp_path / "whole"))
    np.testing.assert_array_equal(longer.method.theta, whole.method.theta)


def test_a_finished_state_without_policies_writes_them_on_resume(tmp_path):
    """A process killed between a checkpoint of its finished state and its policy files (as an
    older BPS stopped by a signal while the last iteration closed): resuming at the same budget
    writes the policies of that state, playing nothing."""
    import hashlib

    from bps.run.checkpoint import read_checkpoint, save_checkpoint
    from bps.run.records import MetricsPrefix

    folder = tmp_path / "r"
    state = Runner(tiny_config("ars", folder, episodes=12)).run()
    policies = {name: np.load(folder / name) for name in (FINAL_POLICY, BEST_POLICY)}
    data = (folder / METRICS_FILE).read_bytes()
    prefix = MetricsPrefix(state.records, len(data), hashlib.sha256(data).hexdigest())
    save_checkpoint(folder, read_checkpoint(folder).config, prefix, state.state_dict())
    for name in policies:
        (folder / name).unlink()
    resumed = Runner(tiny_config("ars", folder, episodes=12), resume=True)
    assert resumed.state.finished and not resumed.was_finished
    resumed.run()
    for name, saved in policies.items():
        for key in ("theta", "mean", "m2"):
            np.testing.assert_array_equal(np.load(folder / name)[key], saved[key])
    assert (folder / METRICS_FILE).read_bytes() == data


def test_a_run_folder_in_use_is_refused(tmp_path):
    from bps.errors import CheckpointError
    from bps.run.folder import run_lock

    runner = Runner(tiny_config("ars", tmp_path / "r", episodes=12))
    runner.run()
    again = Runner(tiny_config("ars", tmp_path / "r", episodes=12), resume=True)
    with run_lock(tmp_path / "r"), pytest.raises(CheckpointError, match="in use by another"):
        again.run()
    assert again.run().finished  # once the other process is gone, it can go on


@pytest.mark.parametrize("method", ["mpd", "ars", "abs", "cma-es", pytest.param("sac", marks=DEEPRL)])
def test_a_finished_run_given_more_episodes_goes_on_as_if_it_had_them_from_the_start(tmp_path,
                                                                                   method):
    """`bps resume RUN --episodes N` on a finished run: the numbers, the final and the best
    policy of one uninterrupted run to N (the short run's partial last record is replaced)."""
    from bps.policies.saved import load_policy
    from bps.run.records import is_finished

    Runner(tiny_config(method, tmp_path / "full", episodes=60)).run()
    Runner(tiny_config(method, tmp_path / "r", episodes=33)).run()
    short = read_metrics(tmp_path / "r")
    assert is_finished(tmp_path / "r")
    # ARS and CMA-ES play an iteration in one request: never part way
    assert short[-1].get("partial") == (None if method in ("ars", "cma-es") else 1.0)
    # (sac: the budget cuts its iteration of 5 episodes after 3)
    state = Runner(tiny_config(method, tmp_path / "r", episodes=60), resume=True).run()
    assert state.finished and is_finished(tmp_path / "r")
    rows = read_metrics(tmp_path / "r")
    assert strip_times(rows) == strip_times(read_metrics(tmp_path / "full"))
    assert len(rows) > len(short)
    for name in ("final_policy.npz", "best_policy.npz"):
        extended, _ = load_policy(tmp_path / "r" / name)
        uninterrupted, _ = load_policy(tmp_path / "full" / name)
        for a, b in zip(_layers(extended), _layers(uninterrupted), strict=True):
            np.testing.assert_array_equal(a, b)


def test_a_finished_run_resumed_at_its_budget_stays_as_it_is_and_a_budget_below_it_is_refused(
        tmp_path):
    from bps.errors import ConfigError

    Runner(tiny_config("ars", tmp_path / "r", episodes=12)).run()
    before = read_metrics(tmp_path / "r")
    assert Runner(tiny_config("ars", tmp_path / "r", episodes=12), resume=True).run().finished
    assert read_metrics(tmp_path / "r") == before
    played = before[-1]["episodes"]
    with pytest.raises(ConfigError, match=f"--episodes 4 is below the {played} learning episodes"):
        Runner(tiny_config("ars", tmp_path / "r", episodes=4), resume=True)


def test_a_run_that_drew_its_unplayable_request_cannot_be_given_another_budget(tmp_path,
                                                                              monkeypatch):
    """A method that cannot tell a request's cost before drawing it (and runs finished by an
    older BPS) end after drawing it: such a run keeps its budget, and the error says what to do."""
    from bps.errors import ConfigError
    from bps.methods.ars import ARS

    monkeypatch.setattr(ARS, "upcoming_episodes", lambda self: None)
    Runner(tiny_config("ars", tmp_path / "r", episodes=12)).run()
    before = read_metrics(tmp_path / "r")
    with pytest.raises(ConfigError, match="already finished at its budget of 12 episodes"):
        Runner(tiny_config("ars", tmp_path / "r", episodes=24), resume=True)
    assert Runner(tiny_config("ars", tmp_path / "r", episodes=12), resume=True).run().finished
    assert read_metrics(tmp_path / "r") == before


def test_a_second_signal_stops_at_once(tmp_path):
    runner = Runner(tiny_config("mpd", tmp_path / "r"))
    runner._request_stop(signal.SIGTERM, None)  # the first asks for a checkpoint at the next step
    with pytest.raises(KeyboardInterrupt):
        runner._request_stop(signal.SIGINT, None)


@pytest.mark.parametrize("method", ["mpd", "abs"])
def test_a_checkpoint_holds_the_iteration_being_re_evaluated_and_a_resume_replays_it(
        tmp_path, monkeypatch, method):
    """Checkpoints do not wait for the background re-evaluation: a crash right after one loses
    nothing, because the resumed run plays the held iteration's episodes again (same seeds)."""
    from bps.run.checkpoint import load_checkpoint

    full = Runner(tiny_config(method, tmp_path / "full", workers=2)).run()
    config = tiny_config(method, tmp_path / "cut", workers=2)
    runner = Runner(config.replace(run=dataclasses.replace(config.run, checkpoint_every=1)))
    saved, original = [], Runner._save

    def save(self):
        original(self)
        if self.state.closing is not None:
            saved.append(self.state.closing.head["iteration"])
            raise RuntimeError("the machine went down")

    monkeypatch.setattr(Runner, "_save", save)
    with pytest.raises(RuntimeError, match="went down"):
        runner.run()
    monkeypatch.undo()
    held = load_checkpoint(tmp_path / "cut")
    assert held.closing is not None and held.closing.head["iteration"] == saved[0]
    assert held.records == saved[0]  # its record is not written yet
    resumed = Runner(tiny_config(method, tmp_path / "cut", workers=2), resume=True).run()
    assert strip_times(read_metrics(tmp_path / "cut")) == strip_times(read_metrics(tmp_path / "full"))
    assert resumed.best_return == full.best_return and resumed.closing is None


@pytest.mark.parametrize("method", ["mpd", "abs"])
def test_a_target_return_stops_at_the_first_iteration_whose_best_so_far_reaches_it(tmp_path,
                                                                                   method):
    """The stopped run's records are the uninterrupted run's up to the iteration that was
    being measured when the best so far reached the target; it is finished, and a resume plays
    nothing."""
    from bps.run.records import is_finished

    Runner(tiny_config(method, tmp_path / "full", episodes=80)).run()
    full = strip_times(read_metrics(tmp_path / "full"))
    # a target the run reaches part way: the best so far after its second record
    target = full[1]["best_return"]
    assert target < full[-1]["best_return"] or full[-1]["episodes"] > full[2]["episodes"]
    config = tiny_config(method, tmp_path / "r", episodes=80)
    config = config.replace(run=dataclasses.replace(config.run, target_return=target))
    runner = Runner(config)
    state = runner.run()
    rows = strip_times(read_metrics(tmp_path / "r"))
    reached = next(i for i, r in enumerate(full) if r["best_return"] >= target)
    # the check comes before an iteration starts, when the record before the one being
    # re-evaluated is written: the stopped run holds that one more record
    assert rows == full[:reached + 2]
    assert runner.reached_target and state.finished and is_finished(tmp_path / "r")
    assert state.episodes < 80
    again = Runner(config, resume=True)
    assert again.run().finished and again.was_finished
    assert strip_times(read_metrics(tmp_path / "r")) == rows
