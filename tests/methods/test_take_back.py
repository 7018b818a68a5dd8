"""--bo.take-back κ: a new center that fell more than κ standard errors below the last kept one is
given up, and the iteration goes on from the kept center (not the paper)."""

import dataclasses
import os
import signal

import numpy as np
import pytest

from bps.methods.abs import ABS
from bps.methods.base import CENTER, RECHECK
from bps.methods.mpd import MPD
from bps.run import RunInterrupted, Runner
from bps.run.closing import Closer
from bps.run.records import read_metrics
from tests.methods.helpers import spec
from tests.run.tiny import stop_after, strip_times, tiny_config


def with_take_back(config, kappa, recheck=False):
    return config.replace(bo=dataclasses.replace(config.bo, take_back=kappa,
                                                 take_back_recheck=recheck))


def test_a_fall_beyond_kappa_standard_errors_goes_back_and_a_smaller_one_is_kept(tmp_path):
    config = with_take_back(tiny_config("mpd", tmp_path / "r"), 2.0)
    method = MPD(config, spec(), seed=0)
    E = config.bo.center_rollouts
    method.center_noise = [0.1, None, 0.3]  # σ̂ = 0.2: the fall's standard error is 0.2·√(2/E)
    error = 0.2 * np.sqrt(2 / E)
    kept, fallen, next_one = np.full(2, 0.5), np.full(2, 0.7), np.full(2, 0.9)
    method.theta = kept.copy()
    method.judge_center(1.0)  # the first center is always kept
    assert method.kept_center is not None and method.taken_back == 0
    method.theta = fallen.copy()
    method.judge_center(1.0 - 2.5 * error)
    assert np.array_equal(method.theta, kept) and method.taken_back == 1
    assert method.center_was_taken_back
    assert method.metrics["center/fall"] == pytest.approx(2.5)
    method.metrics = {}
    method.theta = next_one.copy()
    method.judge_center(1.0 - 1.5 * error)  # within κ: kept, and it is the new reference
    assert np.array_equal(method.theta, next_one) and method.taken_back == 0
    assert not method.center_was_taken_back
    assert method.kept_center[1] == pytest.approx(1.0 - 1.5 * error)
    method.metrics = {}
    method.judge_center(0.0)  # a fall of many errors: given up ...
    assert method.center_was_taken_back and method.taken_back == 1
    method.metrics = {}
    method.theta = fallen.copy()
    method.judge_center(-1.0)  # ... but at most take_back_limit = 1 in a row: this one stays
    assert not method.center_was_taken_back and np.array_equal(method.theta, fallen)
    assert method.taken_back == 0 and method.kept_center[1] == -1.0


def test_kappa_zero_keeps_every_center_and_logs_nothing(tmp_path):
    method = MPD(tiny_config("mpd", tmp_path / "r"), spec(), seed=0)
    method.center_noise = [0.1]
    method.judge_center(1.0)
    method.theta = np.full(2, 0.7)
    method.judge_center(-5.0)
    assert np.array_equal(method.theta, np.full(2, 0.7)) and "center/fall" not in method.metrics


@pytest.mark.parametrize("recheck", [False, True])
def test_abs_goes_on_from_the_kept_center_with_its_prior_mean_and_a_halved_cap(tmp_path,
                                                                               monkeypatch,
                                                                               recheck):
    """At every step after a take-back the center is the kept one, m_θ(θ) = Ĵ(θ) is its
    measured objective (the paper's property, at the kept center; with a recheck, its newest
    measurement), the step is capped at b/2ᵏ after k take-backs in a row, and the runner
    re-evaluates the kept center."""
    config = with_take_back(tiny_config("abs", tmp_path / "r", episodes=60), 1e-6, recheck)
    original_step, original_job = ABS.step, Closer._eval_job
    seen, scored = [], []

    def step(self, gp, theta):
        assert np.array_equal(theta, self.kept_center[0])
        assert self.center_return == pytest.approx(self.kept_center[1])
        assert float(self.mean(theta[None])[0]) == pytest.approx(self.center_return + self.offset,
                                                              abs=1e-9)
        new_theta, metrics = original_step(self, gp, theta)
        cap = config.abs.step_cap * config.bo.lengthscale_bounds[1] / 2**self.taken_back
        assert np.mean(np.abs(new_theta - theta)) <= cap * (1 + 1e-9)
        seen.append(self.taken_back)
        return new_theta, metrics

    def eval_job(self, iteration, policy, index, first, stop):
        if index == 0:  # the center the runner re-evaluates
            scored.append((policy.theta.copy(), self.state.method.kept_center[0].copy()))
        return original_job(self, iteration, policy, index, first, stop)

    monkeypatch.setattr(ABS, "step", step)
    monkeypatch.setattr(Closer, "_eval_job", eval_job)
    Runner(config).run()
    rows = [r for r in read_metrics(tmp_path / "r") if "partial" not in r]
    assert any(k > 0 for k in seen), "this tiny run should give up a center at least once"
    assert sum(r.get("center/taken_back", 0) for r in rows) == sum(k > 0 for k in seen)
    for center, kept in scored[1:]:  # from iteration 1 on, the center played is the kept one
        assert np.array_equal(center, kept)
    if recheck:  # both verdicts of a recheck were reached, so both of ABS's branches ran
        verdicts = [r["center/taken_back"] for r in rows if "center/fall_rechecked" in r]
        assert 0.0 in verdicts and 1.0 in verdicts, verdicts


def test_a_take_back_run_resumes_to_the_uninterrupted_numbers(tmp_path, monkeypatch):
    full = with_take_back(tiny_config("abs", tmp_path / "full", episodes=50), 1e-6)
    Runner(full).run()
    cut = with_take_back(tiny_config("abs", tmp_path / "cut", episodes=50), 1e-6)
    runner = Runner(cut)
    stop_after(monkeypatch, ABS, 12, lambda: os.kill(os.getpid(), signal.SIGINT))
    with pytest.raises(RunInterrupted):
        runner.run()
    monkeypatch.undo()
    Runner(cut, resume=True).run()
    rows = strip_times(read_metrics(tmp_path / "full"))
    assert any(r.get("center/taken_back") for r in rows)
    assert strip_times(read_metrics(tmp_path / "cut")) == rows


def test_a_recheck_judges_the_fallen_center_against_the_kept_one_measured_again(tmp_path):
    config = with_take_back(tiny_config("mpd", tmp_path / "r"), 2.0, recheck=True)
    method = MPD(config, spec(), seed=0)
    method.center_noise = [0.2]
    error = 0.2 * np.sqrt(2 / config.bo.center_rollouts)
    kept, fallen = np.full(2, 0.5), np.full(2, 0.7)
    method.theta = kept.copy()
    method.judge_center(1.0)
    method.theta = fallen.copy()
    method.judge_center(1.0 - 2.5 * error)  # fell against the old bar: play the kept one again
    assert method.phase == RECHECK and np.array_equal(method.theta, kept)
    assert method.center_was_taken_back and "center/taken_back" in method.metrics
    request = method.ask()
    assert request.role == RECHECK and request.plays_center
    assert np.array_equal(request.policies[0].theta, kept)
    assert request.episodes == config.bo.center_rollouts
    method.judge_fallen(1.0 - 2.0 * error)  # the kept one measured lower now: the fall is 0.5
    assert method.metrics["center/fall_rechecked"] == pytest.approx(0.5)
    assert np.array_equal(method.theta, fallen) and not method.center_was_taken_back
    assert method.kept_center[1] == pytest.approx(1.0 - 2.5 * error)
    assert method.metrics["center/taken_back"] == 0.0

    method.metrics = {}
    method.theta = np.full(2, 0.9)
    method.judge_center(method.kept_center[1] - 3 * error)
    method.judge_fallen(1.0)  # measured again, the kept one is still far above: given up
    assert np.array_equal(method.theta, fallen) and method.taken_back == 1
    assert np.array_equal(method.kept_center[0], fallen)
    assert method.kept_center[1] == 1.0  # the bar is the kept center's new measurement
    assert method.metrics["center/fall_rechecked"] > 2.0
    assert method.metrics["center/taken_back"] == 1.0


def test_a_recheck_plays_the_kept_center_as_a_learning_datum(tmp_path, monkeypatch):
    """Each recheck plays the kept center's θ E times, counted in the budget, and the datum joins
    the window; the iteration then goes on from the center judge_fallen chose."""
    config = with_take_back(tiny_config("abs", tmp_path / "r", episodes=60), 1e-6, recheck=True)
    original_ask, original_tell = ABS.ask, ABS.tell
    rechecks, roles = [], []

    def ask(self):
        request = original_ask(self)
        roles.append(request.role)
        if request.role == RECHECK:
            rechecks.append(self.kept_center[0].copy())
            assert np.array_equal(request.policies[0].theta, self.kept_center[0])
        return request

    def tell(self, episodes):
        role = self.phase
        metrics = original_tell(self, episodes)
        if role == RECHECK:
            assert np.array_equal(self.X[-1], rechecks[-1])
            assert self.kept_center is not None and self.fallen is None
            assert self.phase == "query"
        return metrics

    monkeypatch.setattr(ABS, "ask", ask)
    monkeypatch.setattr(ABS, "tell", tell)
    Runner(config).run()
    assert rechecks, "this tiny run should recheck a fallen center at least once"
    for before, after in zip(roles[:-1], roles[1:], strict=True):
        assert after != RECHECK or before == CENTER  # a recheck follows a center at once
    rows = [r for r in read_metrics(tmp_path / "r") if "partial" not in r]
    assert sum("center/fall_rechecked" in r for r in rows) == len(rechecks)
    b = config.bo
    for previous, row in zip(rows[1:-1], rows[2:], strict=True):  # after iteration 0's design
        played = b.center_rollouts * (1 + ("center/fall_rechecked" in row)) + b.queries
        assert row["episodes"] - previous["episodes"] == played


def test_a_budget_that_ends_before_the_recheck_ends_at_the_kept_center(tmp_path, monkeypatch):
    """The last center fell, and the budget cannot pay for the kept one's recheck: the run's
    partial last iteration and its final policy are the kept center (the provisional
    take-back)."""
    probe = with_take_back(tiny_config("abs", tmp_path / "probe", episodes=60), 1e-6, True)
    original_tell, original_step = ABS.tell, Runner._step
    pending, before = [], [0]

    def tell(self, episodes):
        out = original_tell(self, episodes)
        if self.phase == RECHECK and not pending:
            pending.append((before[0], self.kept_center[0].copy()))
        return out

    def step(self, evaluator, writer):  # the runner's episodes before each request
        before[0] = self.state.episodes
        original_step(self, evaluator, writer)

    monkeypatch.setattr(ABS, "tell", tell)
    monkeypatch.setattr(Runner, "_step", step)
    Runner(probe).run()
    monkeypatch.undo()
    assert pending, "this tiny run should recheck a fallen center"
    before_center, kept = pending[0]  # episodes before the fallen center was played
    budget = before_center + probe.bo.center_rollouts  # the fallen center, not its recheck
    config = with_take_back(tiny_config("abs", tmp_path / "r", episodes=budget), 1e-6, True)
    state = Runner(config).run()
    assert state.episodes == budget
    assert read_metrics(tmp_path / "r")[-1].get("partial") == 1.0
    assert np.array_equal(state.method.center.theta, kept)
    from bps.policies.linear import LinearPolicy

    assert np.array_equal(LinearPolicy.load(tmp_path / "r" / "final_policy.npz")[0].theta, kept)


def test_a_recheck_run_resumes_to_the_uninterrupted_numbers_from_mid_recheck(tmp_path,
                                                                            monkeypatch):
    """Stopped between a fallen center and its recheck (the checkpoint then holds the pending
    fall; in this tiny run the first recheck reverses the fall), the resumed run ends where the
    uninterrupted one does."""
    def config(name):
        return with_take_back(tiny_config("abs", tmp_path / name, episodes=50), 1e-6,
                              recheck=True)

    Runner(config("full")).run()
    runner = Runner(config("cut"))
    original = ABS.tell

    def tell(self, episodes):
        out = original(self, episodes)
        if self.phase == RECHECK:
            os.kill(os.getpid(), signal.SIGINT)
        return out

    monkeypatch.setattr(ABS, "tell", tell)
    with pytest.raises(RunInterrupted):
        runner.run()
    monkeypatch.undo()
    Runner(config("cut"), resume=True).run()
    rows = strip_times(read_metrics(tmp_path / "full"))
    assert any("center/fall_rechecked" in r for r in rows)
    assert strip_times(read_metrics(tmp_path / "cut")) == rows


def test_a_recheck_without_a_take_back_is_refused_with_the_flag_to_add(capsys):
    from bps.cli import main

    assert main(["run", "mpd", "inverted-pendulum", "--bo.take-back-recheck", "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and "--bo.take-back κ > 0" in err, err
