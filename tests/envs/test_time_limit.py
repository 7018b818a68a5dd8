"""An episode's wall-clock limit turns an environment that hangs into the error of one that
raises, serially and on worker processes, and a run it stops resumes to the same numbers."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bps.config import EnvConfig
from bps.envs import Evaluator
from bps.envs.time_limit import EpisodeTimeout, episode_time_limit
from bps.errors import RolloutError
from bps.processes import is_alive
from bps.run.checkpoint import load_checkpoint
from bps.run.records import read_metrics
from tests.envs.test_evaluator import jobs
from tests.fixtures.hanging_env import HANG_AFTER
from tests.run.tiny import strip_times

ROOT = Path(__file__).resolve().parents[2]


def hanging(where="Step", after=25):
    return EnvConfig(f"tests.fixtures.hanging_env:HangsIn{where}", max_episode_steps=10,
                     env_kwargs={"after": after})


def test_the_limit_interrupts_a_sleep_and_leaves_nothing_armed():
    start = time.monotonic()
    with pytest.raises(EpisodeTimeout), episode_time_limit(0.2):
        time.sleep(30)
    assert time.monotonic() - start < 5
    previous = signal.getsignal(signal.SIGALRM)
    with episode_time_limit(0.2):
        pass  # done before the limit: no alarm may fire later
    time.sleep(0.4)
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)
    assert signal.getsignal(signal.SIGALRM) is previous


def test_an_environment_that_catches_every_exception_cannot_swallow_the_limit():
    def stubborn():
        while True:
            try:
                time.sleep(30)
            except Exception:  # noqa: S112 (what a careless environment does)
                continue

    with pytest.raises(EpisodeTimeout), episode_time_limit(0.2):
        stubborn()


@pytest.mark.parametrize("where", ["Step", "Reset"])
@pytest.mark.parametrize("workers", [1, 2])
def test_a_hang_is_the_error_of_an_environment_that_raises(where, workers):
    config = hanging(where)
    start = time.monotonic()
    with pytest.raises(RolloutError) as error, Evaluator(config, workers, episode_timeout=0.5) \
            as evaluator:
        pids = evaluator._pool.pids if evaluator._pool is not None else None
        evaluator(jobs(config, n_policies=3, episodes=2))
    message = str(error.value)
    assert f"HangsIn{where}" in message and f"did not return from {where.lower()}()" in message
    assert "0.5 s" in message and "--episode-timeout" in message
    assert time.monotonic() - start < 60  # process start-up included; the limit is 0.5 s
    if pids is not None:  # the other workers, still hanging, were ended with the evaluator
        assert not any(is_alive(pid) for pid in pids.current())


def test_no_limit_lets_a_slow_episode_finish():
    config = hanging(after=10**9)
    with Evaluator(config, 1, episode_timeout=0) as evaluator:
        [[episode]] = evaluator(jobs(config, n_policies=1, episodes=1))
    assert episode.length == 10


def bps(*args, env=None):
    return subprocess.run([sys.executable, "-m", "bps", *map(str, args)], capture_output=True,
                          text=True, timeout=300, cwd=ROOT,
                          env={**os.environ, "PYTHONPATH": f"{ROOT / 'src'}:{ROOT}", **(env or {})})


RUN = ["run", "ars", "tests.fixtures.hanging_env:HangsInStep", "--episodes", "80",
       "--checkpoint-every", "1", "--eval-episodes", "1", "--no-progress"]


def test_a_run_stopped_by_a_hang_keeps_its_checkpoint_and_resumes_to_the_same_numbers(tmp_path):
    # serially, an iteration plays 16 learning and 17 fresh episodes of 10 steps: a hang at
    # step 900 falls in the third, after two checkpoints
    hung = bps(*RUN, "--workers", "1", "--episode-timeout", "1", "--out", tmp_path / "hung",
               env={HANG_AFTER: "900"})
    assert hung.returncode == 1
    assert "'HangsInStep' did not return from step()" in hung.stderr
    assert f"bps resume {tmp_path / 'hung'}" in hung.stderr
    records = load_checkpoint(tmp_path / "hung", trust_env_entry_point=True).records
    assert records >= 1
    assert bps("resume", tmp_path / "hung", "--trust-env-entry-point", "--no-progress",
               "--episode-timeout", "60").returncode == 0
    assert bps(*RUN, "--workers", "1", "--out", tmp_path / "whole").returncode == 0
    assert strip_times(read_metrics(tmp_path / "hung")) == \
        strip_times(read_metrics(tmp_path / "whole"))
