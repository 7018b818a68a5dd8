"""`bps resume RUN_DIR`: an interrupted run continues from its folder alone and ends with the
numbers of an uninterrupted run; a run is resumable or gone, and says which."""

import dataclasses
import os
import shlex
import signal
import subprocess
import sys
import time

import pytest

from bps.cli import main
from bps.errors import RolloutError
from bps.run import RunInterrupted, Runner
from bps.run.folder import is_resumable
from bps.run.records import read_config, read_metrics
from tests.fixtures.failing_env import FAIL_WHILE
from tests.run.tiny import stop_after, strip_times, tiny_config

OPTIONS = ["--episodes", "40", "--bo.window", "6", "--bo.queries", "2", "--bo.gp-restarts", "4",
           "--bo.acquisition-restarts", "4", "--env.max-episode-steps", "60",
           "--eval-episodes", "2", "--checkpoint-every", "2", "--workers", "1", "--no-progress"]


def bps(*args):
    return [sys.executable, "-m", "bps.cli", *map(str, args)]


def wait_for(condition, proc, timeout=240.0):
    deadline = time.monotonic() + timeout
    while not condition():
        assert proc.poll() is None, "the run ended before the condition held"
        assert time.monotonic() < deadline, "timed out waiting for the run"
        time.sleep(0.02)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_cli_run_resumes_from_its_folder_to_the_uninterrupted_numbers(tmp_path, sig):
    full, cut = tmp_path / "full", tmp_path / "cut"
    assert main(["run", "mpd", "inverted-pendulum", *OPTIONS, "--out", str(full)]) == 0
    proc = subprocess.Popen(bps("run", "mpd", "inverted-pendulum", *OPTIONS, "--out", cut),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for(lambda: len(read_metrics(cut)) >= 2, proc)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    line = err.strip().splitlines()[-1]
    assert "Resume with: bps resume " in line
    command = shlex.split(line.split("Resume with: ")[1])
    assert command == ["bps", "resume", str(cut)]  # exactly the command, nothing to retype
    rows_cut = read_metrics(cut)
    assert 2 <= len(rows_cut) < len(read_metrics(full))
    resumed = subprocess.run(bps(*command[1:], "--no-progress"), capture_output=True, text=True,
                             timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert strip_times(read_metrics(cut)) == strip_times(read_metrics(full))
    assert read_config(cut).run.episodes == 40  # the stored budget, not the preset's 1,000


@pytest.mark.slow
def test_a_cma_es_run_killed_with_sigkill_resumes_to_the_uninterrupted_numbers(tmp_path):
    """kill -9 runs no handler: the folder keeps its last checkpoint (every iteration here),
    and CMA-ES's told history replays pycma to the state it had there."""
    options = ["--episodes", "480", "--env.max-episode-steps", "60", "--eval-episodes", "2",
               "--checkpoint-every", "1", "--workers", "1", "--no-progress"]
    full, cut = tmp_path / "full", tmp_path / "cut"
    assert main(["run", "cma-es", "inverted-pendulum", *options, "--out", str(full)]) == 0
    proc = subprocess.Popen(bps("run", "cma-es", "inverted-pendulum", *options, "--out", cut),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for(lambda: len(read_metrics(cut)) >= 4, proc)
    proc.kill()
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert len(read_metrics(cut)) < len(read_metrics(full))
    resumed = subprocess.run(bps("resume", cut, "--no-progress"), capture_output=True, text=True,
                             timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert strip_times(read_metrics(cut)) == strip_times(read_metrics(full))


@pytest.mark.parametrize("method", ["mpd", "abs"])
def test_a_stop_in_the_first_iteration_leaves_a_folder_that_bps_resume_restarts(
        tmp_path, monkeypatch, capsys, method):
    Runner(tiny_config(method, tmp_path / "full")).run()
    runner = Runner(tiny_config(method, tmp_path / "cut"))
    stop_after(monkeypatch, type(runner.state.method), 1,
                lambda: os.kill(os.getpid(), signal.SIGINT))
    with pytest.raises(RunInterrupted) as stopped:
        runner.run()
    monkeypatch.undo()
    message = str(stopped.value)
    assert "during the first iteration (nothing logged yet)" in message
    assert message.endswith(f"Resume with: bps resume {tmp_path / 'cut'}")
    assert is_resumable(tmp_path / "cut") and read_metrics(tmp_path / "cut") == []
    (tmp_path / "cut").rename(tmp_path / "moved")  # the folder alone is enough, wherever it is
    assert main(["resume", str(tmp_path / "moved"), "--no-progress"]) == 0
    assert strip_times(read_metrics(tmp_path / "moved")) == \
        strip_times(read_metrics(tmp_path / "full"))
    assert read_config(tmp_path / "moved").run.out == tmp_path / "moved"


def test_an_interrupt_before_the_first_checkpoint_removes_the_folder_and_says_so(
        tmp_path, monkeypatch):
    from bps.run import runner as runner_module

    def interrupted(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(runner_module, "write_config", interrupted)
    with pytest.raises(RunInterrupted, match="it was removed, so there is nothing to resume"):
        Runner(tiny_config("ars", tmp_path / "r")).run()
    assert not (tmp_path / "r").exists()
    (tmp_path / "empty").mkdir()  # a folder the user made stays, emptied
    with pytest.raises(RunInterrupted):
        Runner(tiny_config("ars", tmp_path / "empty")).run()
    assert list((tmp_path / "empty").iterdir()) == []


def test_bps_run_resume_still_works_and_resume_can_change_the_budget_only(tmp_path, monkeypatch,
                                                                          capsys):
    Runner(tiny_config("ars", tmp_path / "full", episodes=36)).run()
    runner = Runner(tiny_config("ars", tmp_path / "cut", episodes=24))
    stop_after(monkeypatch, type(runner.state.method), 2,
                lambda: os.kill(os.getpid(), signal.SIGTERM))
    with pytest.raises(RunInterrupted):
        runner.run()
    monkeypatch.undo()
    assert main(["resume", str(tmp_path / "cut"), "--episodes", "36", "--no-progress"]) == 0
    assert strip_times(read_metrics(tmp_path / "cut")) == \
        strip_times(read_metrics(tmp_path / "full"))
    assert read_config(tmp_path / "cut").run.episodes == 36
    # `bps run ... --resume` keeps working: the same options, the same folder
    args = ["run", "mpd", "inverted-pendulum", *OPTIONS, "--out", str(tmp_path / "again")]
    assert main(args) == 0
    before = read_metrics(tmp_path / "again")
    assert main([*args, "--resume"]) == 0, capsys.readouterr().err
    assert read_metrics(tmp_path / "again") == before


def test_an_environment_that_fails_mid_run_leaves_a_folder_that_resumes_once_fixed(
        tmp_path, monkeypatch):
    """An env that raises in step: the error names the env and its message, the folder keeps
    its last checkpoint, and after the fix `bps resume` ends with the uninterrupted numbers."""
    marker = tmp_path / "broken"
    monkeypatch.setenv(FAIL_WHILE, str(marker))
    task = "tests.fixtures.failing_env:FlakyEnv"

    def config(out):
        c = tiny_config("mpd", out)
        return c.replace(task=task, env=dataclasses.replace(c.env, env_id=task))

    Runner(config(tmp_path / "full")).run()
    runner = Runner(config(tmp_path / "cut"))
    stop_after(monkeypatch, type(runner.state.method), 4, lambda: marker.write_text(""))
    with pytest.raises(RolloutError) as failed:
        runner.run()
    message = str(failed.value)
    assert "'FlakyEnv' raised OSError in step()" in message
    assert "the shared-memory simulator went away" in message
    assert f"bps resume {tmp_path / 'cut'}" in message and "keeps its checkpoint" in message
    assert is_resumable(tmp_path / "cut")
    marker.unlink()
    monkeypatch.undo()
    monkeypatch.setenv(FAIL_WHILE, str(marker))
    assert main(["resume", str(tmp_path / "cut"), "--no-progress"]) == 1  # entry point: refused
    assert main(["resume", str(tmp_path / "cut"), "--no-progress",
                 "--trust-env-entry-point"]) == 0
    assert strip_times(read_metrics(tmp_path / "cut")) == \
        strip_times(read_metrics(tmp_path / "full"))


def test_bps_resume_gives_a_finished_run_more_episodes_and_an_interrupted_extension_resumes(
        tmp_path, monkeypatch, capsys):
    """The extension itself can be stopped and resumed: the folder is unfinished meanwhile (no
    final policy), and it ends with the numbers of one uninterrupted run."""
    from bps.methods.mpd import MPD
    from bps.run.records import is_finished

    Runner(tiny_config("mpd", tmp_path / "full", episodes=50)).run()
    Runner(tiny_config("mpd", tmp_path / "r", episodes=30)).run()
    stop_after(monkeypatch, MPD, 3, lambda: os.kill(os.getpid(), signal.SIGINT))
    assert main(["resume", str(tmp_path / "r"), "--episodes", "50", "--no-progress"]) != 0
    monkeypatch.undo()
    assert not is_finished(tmp_path / "r") and read_config(tmp_path / "r").run.episodes == 50
    assert main(["resume", str(tmp_path / "r"), "--no-progress"]) == 0
    assert is_finished(tmp_path / "r")
    capsys.readouterr()
    assert main(["resume", str(tmp_path / "r"), "--no-progress"]) == 0  # at its budget: nothing
    assert "already finished at its budget of 50 episodes" in capsys.readouterr().out
    assert strip_times(read_metrics(tmp_path / "r")) == \
        strip_times(read_metrics(tmp_path / "full"))


def test_a_resume_may_change_only_the_run_fields_its_message_names():
    from bps.configure import make_config
    from bps.errors import ConfigError
    from bps.run.folder import check_resume_config

    stored = make_config("mpd", "inverted-pendulum", seed=2)
    given = stored.replace(run=dataclasses.replace(
        stored.run, episodes=7, workers=3, checkpoint_every=9, tensorboard=True,
        episode_timeout=5.0))
    resumed = check_resume_config(stored, given)
    assert resumed.run == given.run and resumed.bo == stored.bo
    with pytest.raises(ConfigError) as error:
        check_resume_config(stored, given.replace(bo=dataclasses.replace(stored.bo, queries=3)))
    message = str(error.value)
    assert f"bo.queries: {stored.bo.queries} vs 3" in message and "run.episodes:" not in message
    assert all(f"run.{name}" in message for name in ("episodes", "workers", "checkpoint_every",
                                                      "episode_timeout", "tensorboard"))
