"""Every kind of bad input ends in one paragraph naming the problem and the fix, a non-zero
exit, no traceback and no half-written folder: option values, paths, users' environments, and
run folders that name code."""

import dataclasses
import json
import math
import os
import subprocess
import sys
import typing

import pytest

import bps
from bps.cli import main
from bps.config import Config
from bps.configure import make_config
from bps.errors import ConfigError
from bps.methods.registry import get_method
from bps.option_ranges import RANGES, flag
from bps.report.curves import find_runs
from bps.run import Runner
from bps.run.folder import is_resumable
from bps.run.records import find_run_folders
from tests.fixtures.marker_env import MARKER
from tests.run.tiny import tiny_config

FAST = ["--episodes", "40", "--env.max-episode-steps", "30", "--eval-episodes", "1",
        "--workers", "1", "--no-progress"]


def cli_error(capsys, *args, code=1):
    assert main([str(a) for a in args]) == code
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.startswith("error: ") and err.count("\n") == 1, err
    return err


def numeric_fields():
    """(section, field, type) of every int and float option of every section."""
    for section in dataclasses.fields(Config):
        cls = typing.get_type_hints(Config)[section.name]
        cls = typing.get_args(cls)[0] if typing.get_origin(cls) is typing.Annotated else cls
        if not dataclasses.is_dataclass(cls):
            continue
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            hint = hints[f.name]
            if typing.get_origin(hint) is tuple:
                hint = typing.get_args(hint)[0]
            if set(typing.get_args(hint)) in ({int, type(None)}, {float, type(None)}):
                hint = next(a for a in typing.get_args(hint) if a is not type(None))  # None: unset
            if hint in (int, float):
                yield section.name, f.name, hint


def test_every_numeric_option_declares_its_range():
    missing = [f"{s}.{n}" for s, n, _ in numeric_fields() if f"{s}.{n}" not in RANGES]
    assert not missing, f"add these to bps.option_ranges.RANGES: {missing}"
    assert set(RANGES) <= {f"{s}.{n}" for s, n, _ in numeric_fields()}  # no stale entries


def bad_values(key, kind):
    """Values just outside the range of `key` (and non-finite ones for floats)."""
    r = RANGES[key]
    out = []
    if r.low is not None:
        step = 1 if kind is int else max(abs(r.low) * 0.5, 0.25)
        out.append(r.low if r.low_open else r.low - step)
    if r.high is not None:
        out.append(r.high if r.high_open else r.high + (1 if kind is int else 0.5))
    if kind is float:
        out += [math.nan, math.inf]
    return [int(v) if kind is int else v for v in out]


CASES = [(s, n, k, v) for s, n, k in numeric_fields() for v in bad_values(f"{s}.{n}", k)]


@pytest.mark.parametrize("section,name,kind,value", CASES,
                         ids=[f"{s}.{n}={v}" for s, n, _, v in CASES])
def test_every_out_of_range_value_is_refused_naming_its_flag(tmp_path, capsys, section, name,
                                                             kind, value):
    config = make_config("mpd", "inverted-pendulum")
    if name == "lengthscale_bounds":
        value = (value, 0.05)
    broken = config.replace(**{section: dataclasses.replace(getattr(config, section),
                                                            **{name: value})})
    with pytest.raises(ConfigError, match=f"{section}.{name}"):
        get_method("mpd").validate(broken)
    if name == "lengthscale_bounds":
        return  # two values on the command line; the Python check covers it
    err = cli_error(capsys, "run", "mpd", "inverted-pendulum", flag(section, name),
                    str(value).lower(), "--out", tmp_path / "x")
    assert flag(section, name) in err and not (tmp_path / "x").exists()


def test_the_issue_example_and_wrong_types_through_the_python_api(tmp_path, capsys):
    err = cli_error(capsys, "run", "mpd", "hopper", "--bo.mpd-max-steps", "-5")
    assert "--bo.mpd-max-steps" in err and "≥ 1" in err and "-5" in err
    c = make_config("mpd", "inverted-pendulum")
    for section, changes in [("bo", {"queries": True}), ("bo", {"sigma": "0.1"}),
                             ("run", {"eval_candidates": "some"}), ("abs", {"reset_worst": 1}),
                             ("bo", {"lengthscale_bounds": (0.1,)}), ("run", {"out": 3})]:
        with pytest.raises(ConfigError, match="must be"):
            get_method("mpd").validate(
                c.replace(**{section: dataclasses.replace(getattr(c, section), **changes)}))


def test_make_config_accepts_a_str_out(tmp_path):
    config = tiny_config("ars", None, episodes=12)
    config = config.replace(run=dataclasses.replace(config.run, out=str(tmp_path / "a" / "str")))
    folder = bps.run(config)
    assert folder == tmp_path / "a" / "str" and (folder / "final_policy.npz").exists()


@pytest.mark.parametrize("where", ["file", "under-file", "sysfs", "non-empty"])
def test_output_folders_that_cannot_be_used(tmp_path, capsys, where):
    (tmp_path / "f").write_text("")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "notes.txt").write_text("mine")
    out = {"file": tmp_path / "f", "under-file": tmp_path / "f" / "run",
           "sysfs": "/sys/bps-test-run", "non-empty": tmp_path / "full"}[where]
    err = cli_error(capsys, "run", "ars", "inverted-pendulum", *FAST, "--out", out)
    assert str(out) in err and "--out" in err
    assert (tmp_path / "full" / "notes.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f", "full"]


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("finished") / "run"
    Runner(tiny_config("ars", folder, episodes=12)).run()
    return folder


@pytest.mark.parametrize("command", ["evaluate", "resume"])
@pytest.mark.parametrize("what", ["missing", "file", "foreign", "broken-json", "no-checkpoint"])
def test_run_folders_that_are_not(tmp_path, capsys, command, what):
    target = tmp_path / "x"
    if what == "file":
        target.write_text("")
    elif what != "missing":
        target.mkdir()
        text = {"foreign": json.dumps({"model": "bert", "layers": 12}), "broken-json": "{",
                "no-checkpoint": None}[what]
        if text is None:
            Runner(tiny_config("ars", tmp_path / "src", episodes=12)).run()
            target.rmdir()
            (tmp_path / "src").rename(target)
            (target / "checkpoint.zip").unlink()
            (target / "final_policy.npz").unlink()
        else:
            (target / "config.json").write_text(text)
    err = cli_error(capsys, command, target)
    assert str(target) in err


@pytest.mark.parametrize("args,expected", [
    (["--episodes", "0"], "--episodes must be a whole number ≥ 1"),
    (["--episodes", "-3"], "--episodes must be a whole number ≥ 1"),
    (["--workers", "-1"], "--workers must be a whole number ≥ 0"),
    (["--seed", "-1"], "--seed must be a whole number ≥ 0"),
])
def test_evaluate_refuses_impossible_counts(finished_run, capsys, args, expected):
    assert expected in cli_error(capsys, "evaluate", finished_run, *args)


@pytest.mark.parametrize("args,expected", [
    (["--seeds", "0"], "--seeds must be ≥ 1"), (["--seeds", "-2"], "--seeds must be ≥ 1"),
    (["--parallel", "-1"], "--parallel must be ≥ 0"), (["--retries", "-1"], "--retries must be ≥ 0"),
    (["--first-seed", "-1"], "--first-seed must be ≥ 0"),
])
def test_sweep_refuses_impossible_counts(tmp_path, capsys, args, expected):
    err = cli_error(capsys, "sweep", "--methods", "ars", "--tasks", "swimmer", "--out",
                    tmp_path / "s", "--no-progress", *args)
    assert expected in err and not (tmp_path / "s").exists()


def test_sweep_into_a_file_or_an_unwritable_folder(tmp_path, capsys):
    (tmp_path / "s").write_text("")
    assert "is a file" in cli_error(capsys, "sweep", "--methods", "ars", "--tasks", "swimmer",
                                    "--out", tmp_path / "s", "--seeds", "1")
    assert "Cannot write to the sweep folder" in cli_error(
        capsys, "sweep", "--methods", "ars", "--tasks", "swimmer", "--out", tmp_path / "s" / "x",
        "--seeds", "1", "--no-progress")


def test_paths_the_plot_cannot_write_get_one_paragraph(finished_run, capsys):
    for out in ("/sys/bps-test.png", finished_run / "config.json" / "c.png"):
        err = cli_error(capsys, "plot", finished_run, "--out", out)
        assert "cannot use" in err and "choose another path" in err


@pytest.mark.parametrize("env,phase,message,leaves_folder", [
    ("RaisesInReset", "raised RuntimeError in reset()", "lost its licence server", True),
    ("RaisesInStep", "raised ValueError in step()", "joint 3 exploded", True),
    ("WrongStepShape", "raised ValueError in step()", "not enough values to unpack", True),
    ("RaisesInInit", "raised RuntimeError while being made", "serial port", False),
])
@pytest.mark.parametrize("workers", ["1", "2"])
def test_an_environment_that_raises_is_named_with_its_message(tmp_path, capsys, env, phase,
                                                              message, leaves_folder, workers):
    if workers == "2" and env != "RaisesInStep":
        pytest.skip("one case shows the error crossing from a worker process")
    out = tmp_path / "x"
    err = cli_error(capsys, "run", "ars", f"tests.fixtures.failing_env:{env}", *FAST,
                    "--workers", workers, "--out", out)
    assert env in err and phase in err and message in err
    if leaves_folder:
        assert is_resumable(out) and f"bps resume {out}" in err
    else:
        assert not out.exists()


def test_a_budget_below_the_first_request_is_refused(tmp_path, capsys):
    err = cli_error(capsys, "run", "ars", "Pendulum-v1", "--episodes", "12", "--out",
                    tmp_path / "x")  # ARS v2-t with 8 directions asks for 16 episodes first
    assert "--episodes" in err and "plays 16 episodes" in err and not (tmp_path / "x").exists()


def test_keyword_argument_errors_name_what_the_cli_accepts(tmp_path, capsys):
    err = cli_error(capsys, "run", "mpd", "ant", "--env.env-id", "Hopper-v5", "--out",
                    tmp_path / "x")
    assert "include_cfrc_ext_in_observation" in err
    assert "env.env_kwargs" not in err and "-v5" in err and "--env.env-id" in err
    assert not (tmp_path / "x").exists()


def test_a_foreign_config_json_below_a_folder_does_not_abort_the_search(tmp_path, finished_run):
    import shutil

    shutil.copytree(finished_run, tmp_path / "runs" / "ars-0")
    for where, text in [("model", '{"hidden_size": 768}'), ("cfg", "[1, 2]"), ("bad", "{")]:
        (tmp_path / "runs" / where).mkdir()
        (tmp_path / "runs" / where / "config.json").write_text(text)
    assert find_run_folders(tmp_path / "runs") == [tmp_path / "runs" / "ars-0"]
    assert [r.folder for r in find_runs([tmp_path / "runs"])] == [tmp_path / "runs" / "ars-0"]


def run_cli(*args, marker):
    env = {**os.environ, MARKER: str(marker)}
    return subprocess.run([sys.executable, "-m", "bps.cli", *map(str, args)], env=env,
                          capture_output=True, text=True, timeout=300)


def test_an_entry_point_named_by_a_folder_is_not_imported_without_trust(tmp_path, finished_run):
    """A crafted config.json (an ordinary run folder whose env_id was edited to name a module
    that writes a file when imported): evaluate and resume refuse it, and nothing runs."""
    import shutil

    folder = tmp_path / "received"
    shutil.copytree(finished_run, folder)
    (folder / "checkpoint.zip").unlink()
    (folder / "final_policy.npz").unlink()  # unfinished: resume would continue it
    payload = json.loads((folder / "config.json").read_text())
    payload["config"]["env"]["env_id"] = "tests.fixtures.marker_env:MarkerEnv"
    (folder / "config.json").write_text(json.dumps(payload))
    marker = tmp_path / "imported"
    for command in (["evaluate", folder], ["resume", folder, "--no-progress"]):
        result = run_cli(*command, marker=marker)
        assert result.returncode == 1 and "Traceback" not in result.stderr
        assert "--trust-env-entry-point" in result.stderr
        assert "tests.fixtures.marker_env:MarkerEnv" in result.stderr
        assert not marker.exists()


def test_trusting_the_entry_point_or_naming_it_on_the_command_line_allows_it(tmp_path):
    folder, marker = tmp_path / "mine", tmp_path / "imported"
    task = "tests.fixtures.marker_env:MarkerEnv"
    result = run_cli("run", "ars", task, *FAST, "--out", folder, marker=marker)
    assert result.returncode == 0, result.stderr
    marker.unlink()
    assert run_cli("evaluate", folder, "--episodes", "1", marker=marker).returncode == 1
    assert not marker.exists()
    result = run_cli("evaluate", folder, "--episodes", "1", "--trust-env-entry-point",
                     marker=marker)
    assert result.returncode == 0, result.stderr
    assert marker.exists()
    marker.unlink()  # `bps run TASK --resume`: the user typed the entry point
    result = run_cli("run", "ars", task, *FAST, "--out", folder, "--resume", marker=marker)
    assert result.returncode == 0, result.stderr


def test_a_folder_without_a_checkpoint_gives_a_way_out_not_a_loop(tmp_path, capsys):
    """`bps resume` and `bps run` on a folder that holds a run's files but no checkpoint:
    neither sends the user to the other."""
    from bps.cli import main

    folder = tmp_path / "r"
    args = ["--episodes", "30", "--bo.window", "6", "--bo.queries", "2",
            "--env.max-episode-steps", "50", "--workers", "1", "--no-progress"]
    assert main(["run", "mpd", "inverted-pendulum", *args, "--out", str(folder)]) == 0
    for name in ("checkpoint.zip", "final_policy.npz", "best_policy.npz"):
        (folder / name).unlink()
    capsys.readouterr()
    assert main(["resume", str(folder)]) == 1
    resume = capsys.readouterr().err
    assert main(["run", "mpd", "inverted-pendulum", "--out", str(folder)]) == 1
    run = capsys.readouterr().err
    for text in (resume, run):
        assert "no checkpoint" in text and f"rm -r {folder}" in text and "--out" in text
    assert "bps resume" not in run and "without --resume" not in resume


def test_the_resume_hint_carries_the_trust_flag_where_the_environment_needs_it(tmp_path):
    import json

    from bps.run.records import resume_command

    for env_id, kwargs, flagged in (("Hopper-v5", {}, False), ("pkg.mod:Env", {}, True),
                                    ("Hopper-v5", {"xml_file": "/tmp/h.xml"}, True)):
        folder = tmp_path / f"r{len(list(tmp_path.iterdir()))}"
        folder.mkdir()
        (folder / "config.json").write_text(json.dumps(
            {"config": {"env": {"env_id": env_id, "env_kwargs": kwargs}}}))
        assert resume_command(folder).endswith("--trust-env-entry-point") == flagged
    assert resume_command(tmp_path / "absent") == f"bps resume {tmp_path / 'absent'}"
