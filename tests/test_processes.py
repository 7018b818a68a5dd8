"""Worker processes: a script that would start again in each of them stops at once with the
fix; they end with the process that started them, however it ends; a second Ctrl-C or SIGTERM
ends a run or a sweep at once, workers included."""

import multiprocessing as mp
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bps.processes import require_main_guard
from bps.run.runner import is_resumable
from tests.fixtures.hanging_env import HANG_AFTER, HANG_MARK
from tests.run.test_sweep import default_sigint, processes_in_session, wait_for

ROOT = Path(__file__).resolve().parents[1]
ENV = {"PYTHONPATH": f"{ROOT / 'src'}:{ROOT}"}
GUARD = 'if __name__ == "__main__":'


def python(script: Path, timeout=300):
    return subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=timeout, cwd=script.parent, env={**os.environ, **ENV})


RUN = """import bps
config = bps.make_config("ars", "inverted-pendulum", seed=0, episodes=20, workers={workers},
                         out={out!r})
folder = bps.run(config)
"""
SWEEP = """from pathlib import Path; from bps.run.sweep import plan, sweep
sweep(plan(["ars"], ["inverted-pendulum"], 1, Path({out!r})), ["--episodes", "20"], parallel=2)
"""


def guarded(source: str) -> str:
    head, *body = source.splitlines()
    return "\n".join([head, GUARD, *("    " + line for line in body)]) + "\n"


@pytest.mark.parametrize("source", [RUN, SWEEP], ids=["run", "sweep"])
def test_a_script_without_the_main_guard_stops_at_once_with_one_line(tmp_path, source):
    out = tmp_path / "runs"
    script = tmp_path / "script.py"
    script.write_text(source.format(out=str(out), workers=2))
    result = python(script)
    assert result.returncode == 1
    [line] = result.stderr.splitlines()
    assert f"{script} starts BPS's worker processes at its top level (line " in line
    assert GUARD in line
    assert not out.exists()  # nothing was made, so nothing blocks the fixed script


def test_the_guarded_script_runs_after_the_unguarded_one_failed(tmp_path):
    out = tmp_path / "runs"
    script = tmp_path / "script.py"
    script.write_text(RUN.format(out=str(out), workers=2))
    assert python(script).returncode == 1
    script.write_text(guarded(RUN.format(out=str(out), workers=2)))
    result = python(script)
    assert result.returncode == 0, result.stderr
    assert (out / "final_policy.npz").exists()


def test_a_script_that_plays_every_episode_itself_needs_no_guard(tmp_path):
    script = tmp_path / "script.py"
    script.write_text(RUN.format(out=str(tmp_path / "runs"), workers=1))
    result = python(script)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "runs" / "final_policy.npz").exists()


FORMS = {
    "top level": ("require_main_guard('x')\n", 1),
    "in a function called at top level": ("def main():\n    require_main_guard('x')\n\n\nmain()\n", 5),
    "in a loop": ("for _ in range(1):\n    require_main_guard('x')\n", 2),
    "guarded": (f"{GUARD}\n    require_main_guard('x')\n", None),
    "guarded call of a function": (
        f"def main():\n    require_main_guard('x')\n\n\n{GUARD}\n    main()\n", None),
    "guarded, reversed test": (
        "if '__main__' == __name__ and True:\n    require_main_guard('x')\n", None),
    "an early exit before it": (
        "import sys\nif __name__ != '__main__':\n    sys.exit()\nrequire_main_guard('x')\n", None),
}


@pytest.mark.parametrize("form", FORMS)
def test_the_guard_is_recognized_in_the_forms_scripts_write_it(tmp_path, form):
    body, line = FORMS[form]  # line: of the body, which follows one line of import
    script = tmp_path / "script.py"
    script.write_text("from bps.processes import require_main_guard\n" + body)
    result = python(script, timeout=60)
    if line is None:
        assert result.returncode == 0 and result.stderr == ""
    else:
        assert result.returncode == 1 and f"(line {line + 1})" in result.stderr


def test_a_worker_that_imports_the_script_again_stops_before_starting_a_run(monkeypatch, capsys):
    # what a worker sees while it imports the main module: multiprocessing's own flag
    monkeypatch.setattr(mp.current_process(), "_inheriting", True, raising=False)
    with pytest.raises(SystemExit) as stop:
        require_main_guard("x")
    assert stop.value.code == 1
    assert GUARD in capsys.readouterr().err


def test_workers_that_die_while_starting_fail_at_once_and_leave_no_folder(tmp_path):
    # top-level code that fails where a worker imports the script (as `__mp_main__`)
    source = ("if __name__ == '__mp_main__':\n"
              "    raise RuntimeError('this script runs only once')\n" + guarded(RUN))
    script = tmp_path / "script.py"
    script.write_text(source.format(out=str(tmp_path / "runs"), workers=2))
    result = python(script)
    assert result.returncode == 1
    assert "ended while starting, before they ran any of BPS" in result.stderr
    assert "a rollout worker died; replaying" not in result.stderr  # no pointless replays
    assert not (tmp_path / "runs").exists()


def start_hanging(tmp_path, command, workers="2"):
    """`bps run` (or `bps sweep`) of an environment that hangs with no episode limit, started
    with start_new_session (its own process group), once a worker hangs."""
    mark = tmp_path / "hangs"
    task = "tests.fixtures.hanging_env:HangsInStep"
    options = ["--episode-timeout", "0", "--checkpoint-every", "1", "--episodes", "2000"]
    if command == "run":
        args = ["run", "ars", task, "--workers", workers, "--out", tmp_path / "run",
                "--no-progress", *options]
    else:
        args = ["sweep", "--methods", "ars", "--tasks", task, "--seeds", "2", "--parallel", "2",
                "--out", tmp_path / "sweep", "--no-progress", "--", *options]
    proc = subprocess.Popen([sys.executable, "-m", "bps", *map(str, args)],
                            cwd=ROOT, env={**os.environ, **ENV, HANG_AFTER: "300",
                                           HANG_MARK: str(mark)},
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=default_sigint)
    wait_for(lambda: mark.exists() or proc.poll() is not None, 120, "a worker to hang")
    assert proc.poll() is None, proc.communicate()[1]
    time.sleep(0.5)
    assert len(processes_in_session(proc.pid)) >= 4  # it, its forkserver, 2 workers
    return proc


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_killing_the_main_process_leaves_no_process_behind(tmp_path, command):
    proc = start_hanging(tmp_path, command)
    proc.kill()  # what the out-of-memory killer sends, to the main process only
    proc.wait()
    wait_for(lambda: not processes_in_session(proc.pid), 5, "its workers, forkserver and "
             "resource tracker to end")


@pytest.mark.parametrize("command,stop", [("run", signal.SIGINT), ("sweep", signal.SIGTERM)],
                         ids=["run-ctrl-c", "sweep-sigterm"])
def test_a_second_signal_ends_everything_at_once(tmp_path, command, stop):
    proc = start_hanging(tmp_path, command)
    send = (lambda: os.killpg(proc.pid, stop)) if stop == signal.SIGINT else \
        (lambda: proc.send_signal(stop))  # Ctrl-C reaches the whole group, as in a terminal
    send()
    time.sleep(1.0)
    assert proc.poll() is None  # the first waits for a safe point, which a hang never reaches
    send()
    _, stderr = proc.communicate(timeout=15)
    assert proc.returncode == 130
    wait_for(lambda: not processes_in_session(proc.pid), 5, "every process to end")
    if command == "run":
        assert "Interrupted." in stderr and is_resumable(tmp_path / "run")
    else:
        assert "Rerun the same command" in stderr
