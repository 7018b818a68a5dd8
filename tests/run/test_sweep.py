"""Sweeps: Ray equals the local pool, an interrupted sweep completes to the same table, and the
report copes with missing and partial runs."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bps.report import make_report
from bps.run.checkpoint import load_checkpoint
from bps.run.folder import run_lock
from bps.run.records import read_metrics
from bps.run.sweep import _PoolBackend, plan, sweep
from tests.run.tiny import strip_times

OPTIONS = ["--episodes", "30", "--bo.window", "6", "--bo.queries", "2", "--bo.gp-restarts", "4",
           "--bo.acquisition-restarts", "4", "--env.max-episode-steps", "50", "--eval-episodes", "1",
           "--checkpoint-every", "1", "--abs.hidden", "16", "--abs.td-steps-first", "20",
           "--abs.td-steps-center", "20", "--abs.td-steps-query", "5", "--abs.max-states", "32"]
GRID = (["mpd", "ars"], ["inverted-pendulum"], 2)


def wait_for(condition, timeout, what):
    """Poll `condition` until it holds (returning its value); fail after `timeout` seconds."""
    deadline = time.monotonic() + timeout
    while not (value := condition()):
        assert time.monotonic() < deadline, f"timed out after {timeout} s waiting for {what}"
        time.sleep(0.1)
    return value


def processes_in_session(sid):
    """Pids of the live processes whose POSIX sid is the given one (from /proc)."""
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # exited while we looked
            continue
        if int(fields[3]) == sid and fields[0] != "Z":
            pids.append(int(stat.parent.name))
    return pids


def default_sigint():
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def some_run_logged(folder, iterations):
    return any(len(read_metrics(p)) >= iterations for p in folder.glob("*-s*"))


def metrics_of(runs):
    return {r.folder.name: strip_times(read_metrics(r.folder)) for r in runs}


@pytest.mark.slow
def test_ray_sweep_equals_local_pool(tmp_path):
    ray = pytest.importorskip("ray")
    local = plan(*GRID, tmp_path / "local")
    assert all(o.status == "finished" for o in sweep(local, OPTIONS, parallel=2))
    remote = plan(*GRID, tmp_path / "ray")
    try:
        outcomes = sweep(remote, OPTIONS, ray_init={"num_cpus": 2, "include_dashboard": False})
    finally:
        ray.shutdown()
    assert all(o.status == "finished" for o in outcomes)
    assert metrics_of(local) == metrics_of(remote)
    assert all(rows for rows in metrics_of(local).values())


def test_a_sweep_with_a_larger_budget_extends_its_finished_runs_to_the_uninterrupted_numbers(
        tmp_path):
    from bps.run.sweep import execute

    runs = plan(["mpd"], ["inverted-pendulum"], 1, tmp_path / "s")
    assert [o.status for o in sweep(runs, OPTIONS, parallel=1)] == ["finished"]
    more = [*OPTIONS, "--episodes", "50"]
    assert [o.status for o in sweep(runs, more, parallel=1)] == ["finished"]
    assert [o.status for o in sweep(runs, more, parallel=1)] == ["skipped"]
    assert [o.status for o in sweep(runs, OPTIONS, parallel=1)] == ["skipped"]  # it has more
    full = plan(["mpd"], ["inverted-pendulum"], 1, tmp_path / "full")
    execute(full[0], more)
    assert metrics_of(runs) == {runs[0].folder.name: metrics_of(full)[full[0].folder.name]}


def test_finished_runs_are_skipped_and_a_failing_run_is_reported(tmp_path):
    runs = plan(["ars"], ["inverted-pendulum", "CartPole-v1"], 1, tmp_path)
    outcomes = sweep(runs, OPTIONS, parallel=2, retries=1)
    assert [o.status for o in outcomes] == ["finished", "failed"]
    assert "Box action space" in outcomes[1].error and outcomes[1].attempts == 2
    again = sweep(runs[:1], OPTIONS, parallel=1)
    assert again[0].status == "skipped"


def test_a_campaign_split_by_first_seed_merges_into_the_whole_one(tmp_path):
    whole = plan(["ars"], ["inverted-pendulum"], 3, tmp_path / "whole")
    parts = [*plan(["ars"], ["inverted-pendulum"], 1, tmp_path / "split"),  # "machine" 1: s0
             *plan(["ars"], ["inverted-pendulum"], 2, tmp_path / "split", first_seed=1)]  # 2: s1, s2
    assert [r.folder.name for r in parts] == [r.folder.name for r in whole] == \
        [f"ars-inverted-pendulum-s{s}" for s in range(3)]
    sweep(whole, OPTIONS, parallel=2)
    sweep(parts[:1], OPTIONS, parallel=1)
    sweep(parts[1:], OPTIONS, parallel=2)
    assert metrics_of(parts) == metrics_of(whole) and all(metrics_of(whole).values())


def bps_sweep(out):
    return [sys.executable, "-m", "bps.cli", "sweep", "--methods", "mpd", "abs", "--tasks",
            "inverted-pendulum", "--seeds", "2", "--out", str(out), "--parallel", "2",
            "--no-progress", "--", *OPTIONS]


@pytest.mark.slow
def test_a_sweep_killed_part_way_and_rerun_gives_the_same_table(tmp_path):
    subprocess.run(bps_sweep(tmp_path / "whole"), check=True, capture_output=True, timeout=600)
    proc = subprocess.Popen(bps_sweep(tmp_path / "cut"), start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    # kill it, workers included, once some run has logged a few iterations
    wait_for(lambda: some_run_logged(tmp_path / "cut", 2), 300, "a run to log 2 iterations")
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not all((p / "final_policy.npz").exists() for p in (tmp_path / "cut").glob("*-s*"))
    subprocess.run(bps_sweep(tmp_path / "cut"), check=True, capture_output=True, timeout=600)
    make_report([tmp_path / "whole"], tmp_path / "report-whole")
    make_report([tmp_path / "cut"], tmp_path / "report-cut")
    assert (tmp_path / "report-whole/table.md").read_text() == \
        (tmp_path / "report-cut/table.md").read_text()
    for name in ("mpd-inverted-pendulum-s0", "abs-inverted-pendulum-s1"):
        assert strip_times(read_metrics(tmp_path / "whole" / name)) == \
            strip_times(read_metrics(tmp_path / "cut" / name))


def test_report_says_what_is_missing(tmp_path):
    runs = plan(["ars"], ["inverted-pendulum"], 3, tmp_path / "sweep")
    sweep(runs, OPTIONS, parallel=2)
    (runs[1].folder / "metrics.jsonl").write_text("")  # a run that logged nothing
    lines = (runs[2].folder / "metrics.jsonl").read_text().splitlines()
    (runs[2].folder / "metrics.jsonl").write_text("\n".join(lines[:2]) + "\n")  # stopped early
    (runs[2].folder / "final_policy.npz").unlink()
    report = make_report([tmp_path / "sweep"], tmp_path / "out")
    assert any("ars-inverted-pendulum-s1: no iteration logged" in m for m in report.missing)
    assert any("ars-inverted-pendulum-s2: stopped at" in m for m in report.missing)
    table = (tmp_path / "out/table.md").read_text()
    assert "| ars | inverted-pendulum | centers | 30 | 2 (1 partial) |" in table
    assert (tmp_path / "out/curves.png").exists() and (tmp_path / "out/table.csv").exists()
    for run in runs[1:]:  # both finish after all
        (run.folder / "metrics.jsonl").write_text("\n".join(lines) + "\n")
        (run.folder / "final_policy.npz").write_bytes(b"")
    (tmp_path / "out/landscape.png").write_bytes(b"")  # does not depend on the runs: kept
    assert make_report([tmp_path / "sweep"], tmp_path / "out").missing == []
    assert not (tmp_path / "out/missing.txt").exists()  # the old list would describe other runs
    assert (tmp_path / "out/landscape.png").exists()


@pytest.mark.slow
@pytest.mark.parametrize("stop", ["sigterm-to-the-sweep", "ctrl-c-to-the-process-group"])
def test_a_stopped_sweep_stops_its_workers_with_checkpoints(tmp_path, stop):
    command = bps_sweep(tmp_path)
    command[command.index("30")] = "3000"  # runs that would take minutes
    command[command.index("--checkpoint-every") + 1] = "1000"  # only the stop writes one
    # ABS iterations of seconds: a worker must checkpoint even if its stop outlasts a step
    command[command.index("mpd"):command.index("--tasks")] = ["abs"]
    command[command.index("--seeds") + 1] = "3"  # one run queued behind the two in flight
    command[command.index("--abs.td-steps-query") + 1] = "1000"
    # start_new_session: every worker the sweep starts can be found by its sid (setsid); and
    # Ctrl-C's default action, as in a terminal's foreground (a background job of a script, as
    # CI may run the tests, inherits it ignored)
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=default_sigint)
    wait_for(lambda: some_run_logged(tmp_path, 2), 300, "a run to log 2 iterations")
    assert len(processes_in_session(proc.pid)) >= 4  # the sweep, its forkserver, 2 workers
    if stop == "sigterm-to-the-sweep":
        proc.send_signal(signal.SIGTERM)  # the sweep process only, not its process group
    else:  # what a terminal does: every process of the foreground group gets SIGINT
        os.killpg(proc.pid, signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "Rerun the same command" in stderr
    # the sweep has exited; its workers (and their forkserver) must follow, none orphaned
    wait_for(lambda: not processes_in_session(proc.pid), 60, "the sweep's workers to exit")
    for folder in tmp_path.glob("*-s*"):
        with run_lock(folder):  # no worker holds a run
            if read_metrics(folder):  # the checkpoint holds every logged iteration
                assert load_checkpoint(folder).records == len(read_metrics(folder))


def test_a_killed_worker_fails_its_run_and_a_fresh_pool_runs_the_next(tmp_path):
    long_run, short_run = plan(["ars"], ["inverted-pendulum"], 2, tmp_path)
    long_options = list(OPTIONS)
    long_options[long_options.index("30")] = "3000"
    backend = _PoolBackend(1)
    try:
        doomed = backend.submit(long_run, long_options)
        [pid] = wait_for(backend.worker_pids, 120, "the worker to announce its pid")
        wait_for(lambda: read_metrics(long_run.folder), 300, "the long run to log an iteration")
        os.kill(pid, signal.SIGKILL)
        [(handle, error)] = wait_for(lambda: backend.collect([doomed], 1.0), 60, "the failure")
        assert handle is doomed and "BrokenProcessPool" in error
        assert backend.worker_pids() == []  # a fresh pool, not yet started
        fine = backend.submit(short_run, OPTIONS)
        assert wait_for(lambda: backend.collect([fine], 1.0), 300, "the short run") == [(fine, None)]
        assert backend.worker_pids() not in ([], [pid])
    finally:
        backend.close(False, [])
    assert len(read_metrics(short_run.folder)) >= 2
