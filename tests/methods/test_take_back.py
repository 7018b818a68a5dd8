"""--bo.take-back κ: a new center that fell more than κ standard errors below the last kept one is
given up, and the iteration goes on from the kept center (not the paper)."""

import dataclasses
import os
import signal

import numpy as np
import pytest

from bps.errors import CheckpointError
from bps.methods.abs import ABS
from bps.methods.base import CENTER, RECHECK, Request
from bps.methods.mpd import MPD
from bps.methods.take_back import Center, TakeBack
from bps.methods.window import Point
from bps.run import RunInterrupted, Runner
from bps.run.closing import Closer
from bps.run.records import read_metrics
from tests.methods.helpers import episode, spec
from tests.run.tiny import stop_after, strip_times, tiny_config
from tests.state_copy import through_checkpoint


def with_take_back(config, kappa, recheck=False):
    return config.replace(bo=dataclasses.replace(config.bo, take_back=kappa,
                                                 take_back_recheck=recheck))


def test_a_fall_beyond_kappa_standard_errors_goes_back_and_a_smaller_one_is_kept():
    take_back, error = TakeBack(2.0, recheck=False, limit=1), 0.3
    kept, fallen, next_one = np.full(2, 0.5), np.full(2, 0.7), np.full(2, 0.9)
    verdict = take_back.judge_center(Center(kept, 1.0), error)  # the first center is kept
    assert verdict.theta is None and verdict.metrics == {} and not verdict.recheck
    assert np.array_equal(take_back.kept.theta, kept) and take_back.kept.theta is not kept
    verdict = take_back.judge_center(Center(fallen, 1.0 - 2.5 * error), error)
    assert np.array_equal(verdict.theta, kept) and take_back.taken_back
    assert take_back.in_a_row == 1 and not verdict.recheck and take_back.fallen is None
    assert verdict.metrics == {"center/fall": pytest.approx(2.5), "center/taken_back": 1.0}
    verdict = take_back.judge_center(Center(next_one, 1.0 - 1.5 * error), error)  # within κ
    assert verdict.theta is None and not take_back.taken_back  # kept: the new reference
    assert verdict.metrics == {"center/fall": pytest.approx(1.5), "center/taken_back": 0.0}
    assert take_back.kept.objective == pytest.approx(1.0 - 1.5 * error)
    verdict = take_back.judge_center(Center(fallen, -1.0), error)  # many errors: given up ...
    assert take_back.taken_back and np.array_equal(verdict.theta, next_one)
    verdict = take_back.judge_center(Center(fallen, -2.0), error)
    assert verdict.theta is None  # ... but at most limit = 1 in a row: this one stays
    assert verdict.metrics["center/fall"] > 2.0
    assert take_back.in_a_row == 0 and take_back.kept.objective == -2.0
    assert np.array_equal(take_back.kept.theta, fallen)


def test_kappa_zero_keeps_every_center_and_logs_nothing():
    take_back = TakeBack(0.0, recheck=False, limit=1)
    for objective in (1.0, -5.0):
        verdict = take_back.judge_center(Center(np.full(2, objective), objective, "data"), 0.1)
        assert verdict.theta is None and verdict.metrics == {}
        assert take_back.kept.objective == objective and take_back.kept.extra == "data"


def test_a_method_judges_its_centers_with_the_fall_error_of_its_window(tmp_path):
    """The fall's standard error is σ̂·√(2/E), σ̂ the mean spread of the window's centers; the
    verdict moves the method's θ, its phase and its metrics."""
    config = with_take_back(tiny_config("mpd", tmp_path / "r"), 2.0, recheck=True)
    method = MPD(config, spec(), seed=0)
    for noise in (0.1, None, 0.3):  # σ̂ = 0.2
        method.window.add(Point(np.zeros(2), 0.0, noise))
    E = config.bo.center_rollouts
    error = 0.2 * np.sqrt(2 / E)
    assert method.fall_error() == pytest.approx(error)
    kept, fallen = np.full(2, 0.5), np.full(2, 0.7)
    method.take_back.judge_center(Center(kept, 1.0), error)
    method.theta, method.iteration = fallen.copy(), 1
    method.pending = Request([method.policy(fallen)], E, CENTER, False)
    assert E == 2  # two returns Ĵ ± 0.2: their spread keeps σ̂ at 0.2
    method.tell([[episode(1.0 - 3 * error - 0.2), episode(1.0 - 3 * error + 0.2)]])
    assert method.phase == RECHECK and np.array_equal(method.theta, kept)
    assert method.window.last.noise == pytest.approx(0.2)
    assert method.metrics["center/fall"] == pytest.approx(3.0)
    assert method.metrics["center/taken_back"] == 1.0
    assert np.array_equal(method.take_back.fallen.theta, fallen)


def test_a_recheck_judges_the_fallen_center_against_the_kept_one_measured_again():
    take_back, error = TakeBack(2.0, recheck=True, limit=1), 0.25
    kept, fallen = np.full(2, 0.5), np.full(2, 0.7)
    take_back.judge_center(Center(kept, 1.0, "kept"), error)
    verdict = take_back.judge_center(Center(fallen, 1.0 - 2.5 * error, "fallen"), error)
    assert verdict.recheck and np.array_equal(verdict.theta, kept)  # play the kept one again
    assert take_back.taken_back and verdict.metrics["center/taken_back"] == 1.0
    assert take_back.fallen.extra == "fallen"
    # the kept one measured lower now: the fall is 0.5, and the fallen center is kept after all
    verdict = take_back.judge_fallen(Center(kept, 1.0 - 2.0 * error, "again"), error)
    assert verdict.metrics == {"center/fall_rechecked": pytest.approx(0.5),
                               "center/taken_back": 0.0}
    assert np.array_equal(verdict.theta, fallen) and not take_back.taken_back
    assert take_back.kept.objective == pytest.approx(1.0 - 2.5 * error)
    assert take_back.kept.extra == "fallen" and take_back.fallen is None

    take_back.judge_center(Center(np.full(2, 0.9), take_back.kept.objective - 3 * error), error)
    verdict = take_back.judge_fallen(Center(fallen, 1.0, "again"), error)
    assert verdict.theta is None and take_back.in_a_row == 1  # still far above: given up
    assert np.array_equal(take_back.kept.theta, fallen)
    assert take_back.kept.objective == 1.0  # the bar is the kept center's new measurement
    assert take_back.kept.extra == "again"  # and what is built on it, that measurement's
    assert verdict.metrics["center/fall_rechecked"] > 2.0 and "center/taken_back" not in \
        verdict.metrics


def test_the_take_back_state_round_trips_and_a_bad_one_is_refused():
    take_back = TakeBack(2.0, recheck=True, limit=1)
    take_back.judge_center(Center(np.full(2, 0.5), 1.0), 0.1)
    take_back.judge_center(Center(np.full(2, 0.7), 0.0), 0.1)
    copy = TakeBack(2.0, recheck=True, limit=1)
    copy.load_state_dict(through_checkpoint(take_back.state_dict()), 2, lambda v, owner: v)
    assert copy.in_a_row == 1 and copy.kept.objective == 1.0 and copy.fallen.objective == 0.0
    np.testing.assert_array_equal(copy.fallen.theta, take_back.fallen.theta)
    state = take_back.state_dict()
    for bad, message in [({**state, "in_a_row": 1.0}, "in_a_row is a float"),
                         ({**state, "kept": (np.zeros(2), 1.0)}, "kept is a tuple"),
                         ({**state, "fallen": Center(np.zeros(3), 0.0)},
                          r"fallen.theta is a float64 array of shape \(3,\)"),
                         ({**state, "kept": Center(np.zeros(2), 1)}, "objective is a int")]:
        with pytest.raises(CheckpointError, match=message):
            TakeBack(2.0, True, 1).load_state_dict(bad, 2, lambda v, owner: v)
    mpd = MPD(tiny_config("mpd", None), spec(), 0)  # MPD keeps nothing with a center
    with pytest.raises(CheckpointError, match="kept.extra is a str, expected None"):
        mpd.take_back.load_state_dict({**state, "kept": Center(np.zeros(2), 1.0, "x")}, 2,
                                      mpd.restored_center_extra)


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
        assert np.array_equal(theta, self.take_back.kept.theta)
        assert self.center_data.objective == pytest.approx(self.take_back.kept.objective)
        assert float(self.mean(theta[None])[0]) == pytest.approx(self.center_data.objective + self.offset,
                                                              abs=1e-9)
        new_theta, metrics = original_step(self, gp, theta)
        cap = config.abs.step_cap * config.bo.lengthscale_bounds[1] / 2**self.take_back.in_a_row
        assert np.mean(np.abs(new_theta - theta)) <= cap * (1 + 1e-9)
        seen.append(self.take_back.in_a_row)
        return new_theta, metrics

    def eval_job(self, iteration, policy, index, first, stop):
        if index == 0:  # the center the runner re-evaluates
            scored.append((policy.theta.copy(), self.state.method.take_back.kept.theta.copy()))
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
            rechecks.append(self.take_back.kept.theta.copy())
            assert np.array_equal(request.policies[0].theta, self.take_back.kept.theta)
        return request

    def tell(self, episodes):
        role = self.phase
        metrics = original_tell(self, episodes)
        if role == RECHECK:
            assert np.array_equal(self.window.last.theta, rechecks[-1])
            assert self.take_back.kept is not None and self.take_back.fallen is None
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
            pending.append((before[0], self.take_back.kept.theta.copy()))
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
