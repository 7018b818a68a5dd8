"""--bo.common-random-numbers: an iteration's queries replay its center's reset seeds."""

import dataclasses

import pytest

from bps.envs.evaluator import Evaluator
from bps.run import Runner
from tests.run.tiny import tiny_config


def _played(tmp_path, monkeypatch, method, common):
    """(role, iteration, seeds of each policy) of every learning request, in order."""
    config = tiny_config(method, tmp_path / f"r{common}", episodes=40)
    config = config.replace(bo=dataclasses.replace(config.bo, common_random_numbers=common))
    runner = Runner(config)
    cls, played = type(runner.state.method), []
    ask, call = cls.ask, Evaluator.__call__

    def recording_ask(self):
        request = ask(self)
        played.append([request.role, self.iteration, None])
        return request

    def recording_call(self, jobs):
        if played and played[-1][2] is None and all(job.record for job in jobs):
            played[-1][2] = [job.seeds for job in jobs]
        return call(self, jobs)

    monkeypatch.setattr(cls, "ask", recording_ask)
    monkeypatch.setattr(Evaluator, "__call__", recording_call)
    runner.run()
    return played


@pytest.mark.parametrize("method", ["mpd", "abs"])
def test_queries_and_the_design_replay_the_centers_seeds(tmp_path, monkeypatch, method):
    played = _played(tmp_path, monkeypatch, method, True)
    centers = {it: seeds[0] for role, it, seeds in played if role == "center"}
    others = [(role, it, seeds) for role, it, seeds in played if role != "center"]
    assert {role for role, _, _ in others} == {"design", "query"}
    for role, it, seeds in others:
        for s in seeds:  # each policy plays one episode: the center's first
            assert s == centers[it][:len(s)], (role, it)
    assert len(centers) >= 3


def test_without_it_every_policy_has_seeds_of_its_own(tmp_path, monkeypatch):
    played = _played(tmp_path, monkeypatch, "mpd", False)
    seeds = [s for _, _, groups in played for group in groups for s in group]
    assert len(seeds) == len(set(seeds))
