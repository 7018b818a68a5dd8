"""The command line end to end: every registered method, and each kind of bad input."""

import json
import subprocess
import sys

import numpy as np
import pytest

from bps.cli import main
from bps.methods.registry import METHODS
from bps.policies import MLPPolicy, load_policy
from tests.run.tiny import runnable

TINY = ["--episodes", "30", "--bo.window", "6", "--bo.queries", "2", "--bo.gp-restarts", "4",
        "--bo.acquisition-restarts", "4", "--env.max-episode-steps", "50", "--eval-episodes", "1",
        "--workers", "1", "--no-progress", "--abs.hidden", "16", "--abs.td-steps-first", "20",
        "--abs.td-steps-center", "20", "--abs.td-steps-query", "5", "--abs.max-states", "32",
        "--deeprl.net-arch", "16", "16", "--deeprl.batch-size", "32", "--deeprl.learning-starts",
        "50", "--deeprl.buffer-size", "5000", "--deeprl.iteration-episodes", "5"]


@pytest.mark.parametrize("method", runnable(sorted(METHODS)))
def test_every_method_runs_through_the_cli(tmp_path, method, capsys):
    # in-process: the console entry point itself is run as a process by the resume, sweep,
    # report and bad-input tests; here each method's own path through `main` is what is checked
    out = tmp_path / method
    assert main(["run", method, "inverted-pendulum", *TINY, "--out", str(out)]) == 0
    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert rows and rows[-1]["episodes"] <= 30
    saved = json.loads((out / "config.json").read_text())
    assert saved["config"]["method"] == method and "torch" in saved["versions"]
    squash = "clip" if method == "ars-original" else "tanh"  # the original ARS paper's policy
    assert saved["config"]["policy"]["squash"] == squash
    final, _ = load_policy(out / "final_policy.npz")
    if METHODS[method].reference:  # a deep actor: tanh on its last layer, none of θ's squash
        assert isinstance(final, MLPPolicy) and final.hidden == (16, 16)
    else:
        assert final.squash == squash
    capsys.readouterr()
    assert main(["evaluate", str(out), "--episodes", "2", "--workers", "1"]) == 0
    shown = capsys.readouterr().out
    assert "final" in shown and "best" in shown


def test_plot_draws_the_mean_of_the_seeds(tmp_path, monkeypatch):
    from bps.run.records import read_metrics
    from tests.report.test_figures import saved_axes

    for seed in (0, 1):
        assert main(["run", "ars", "inverted-pendulum", *TINY, "--seed", str(seed),
                     "--out", str(tmp_path / f"runs/ars-{seed}")]) == 0
    axes = saved_axes(monkeypatch)
    assert main(["plot", str(tmp_path / "runs"), "--out", str(tmp_path / "c.png")]) == 0
    assert (tmp_path / "c.png").read_bytes()[:4] == b"\x89PNG"
    finals = [read_metrics(tmp_path / f"runs/ars-{seed}")[-1] for seed in (0, 1)]
    for ax, key in zip(axes, ("best_objective", "best_return"), strict=True):
        (line,) = ax.get_lines()  # one method, its mean over the 2 seeds
        assert line.get_ydata()[-1] == pytest.approx(np.mean([f[key] for f in finals]))


def test_list_names_methods_and_tasks(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "100")
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in list(METHODS) + ["inverted-pendulum", "ant", "hopper-v5"]:
        assert name in out
    lines = out.splitlines()
    assert all(len(line) <= 100 for line in lines)  # one line per method, cut to the terminal
    marked = {line.split()[0] for line in lines if "[reference] " in line}
    assert marked == {name for name, spec in METHODS.items() if spec.reference} == {"sac", "td3"}
    assert any(line.endswith("…") for line in lines) and "--long" in out
    assert main(["list", "--long"]) == 0
    long = capsys.readouterr().out
    assert all(len(line) <= 100 for line in long.splitlines())
    for spec in METHODS.values():  # whole, only wrapped
        assert spec.summary.split()[-1] in long
    assert " ".join(long.split()).count(" ".join(METHODS["abs"].summary.split())) == 1
    assert main(["list", "abs", "mpd"]) == 0
    named = capsys.readouterr().out
    assert "tasks" not in named and "ars-original" not in named
    assert " ".join(METHODS["abs"].summary.split()) in " ".join(named.split())
    assert main(["list", "mdp"]) == 1
    assert "Unknown method 'mdp'" in capsys.readouterr().err


def test_one_line_cuts_at_a_word_and_marks_the_cut():
    from bps.commands.inspecting import one_line

    assert one_line("short", 10) == "short"
    assert one_line("a fairly long summary (with words)", 20) == "a fairly long…"
    assert all(len(one_line("word " * 40, w)) <= w for w in (10, 37, 80))


def run_error(capsys, *args):
    assert main(["run", *map(str, args)]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.startswith("error: ")
    return err


def test_unknown_task_and_method(capsys, tmp_path):
    assert "Unknown task 'hoper'" in run_error(capsys, "mpd", "hoper", "--out", tmp_path / "x")
    assert "Unknown method 'mdp'" in run_error(capsys, "mdp", "hopper", "--out", tmp_path / "x")
    assert not (tmp_path / "x").exists()


def test_discrete_action_space(capsys, tmp_path):
    err = run_error(capsys, "ars", "CartPole-v1", "--out", tmp_path / "x")
    assert "Box action space" in err and not (tmp_path / "x").exists()


def test_nan_observations_leave_a_resumable_folder(capsys, tmp_path):
    err = run_error(capsys, "ars", "tests.fixtures.nan_env:NanEnv", "--out", tmp_path / "x",
                    "--workers", "1")
    assert "non-finite observation" in err and f"bps resume {tmp_path / 'x'}" in err
    assert {p.name for p in (tmp_path / "x").iterdir()} >= {"config.json", "checkpoint.zip"}


def test_inconsistent_options_name_the_fields(capsys, tmp_path):
    err = run_error(capsys, "mpd", "hopper", "--bo.window", "5", "--out", tmp_path / "x")
    assert "bo.window" in err and "bo.queries" in err and not (tmp_path / "x").exists()


def test_abs_refuses_a_clipped_policy(capsys, tmp_path):
    err = run_error(capsys, "abs", "swimmer", "--policy.squash", "clip", "--out", tmp_path / "x")
    assert "policy.squash=tanh" in err and not (tmp_path / "x").exists()


def test_unwritable_output_folder(capsys, tmp_path):
    (tmp_path / "file").write_text("")
    err = run_error(capsys, "ars", "inverted-pendulum", "--out", tmp_path / "file" / "run")
    assert "Cannot write to the run folder" in err


def test_existing_folder_without_resume_and_corrupt_checkpoint(capsys, tmp_path):
    out = tmp_path / "r"
    assert main(["run", "ars", "inverted-pendulum", *TINY, "--out", str(out)]) == 0
    assert "bps resume" in run_error(capsys, "ars", "inverted-pendulum", *TINY, "--out", out)
    (out / "checkpoint.zip").write_bytes(b"not a zip file")
    err = run_error(capsys, "ars", "inverted-pendulum", *TINY, "--out", out, "--resume")
    assert "damaged" in err


def test_resume_with_changed_options_is_refused(capsys, tmp_path):
    out = tmp_path / "r"
    assert main(["run", "ars", "inverted-pendulum", *TINY, "--out", str(out)]) == 0
    err = run_error(capsys, "ars", "inverted-pendulum", *TINY, "--out", out, "--resume",
                    "--ars.step-size", "0.5")
    assert "ars.step_size" in err


def test_run_help_without_method_and_task_explains_the_usage(capsys):
    assert main(["run", "--help"]) == 0
    assert "bps run METHOD TASK" in capsys.readouterr().out


def test_version_and_python_dash_m(capsys):
    from importlib import metadata

    assert main(["--version"]) == 0
    assert capsys.readouterr().out == f"bps {metadata.version('bps')}\n"
    result = subprocess.run([sys.executable, "-m", "bps", "--version"], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0 and result.stdout == f"bps {metadata.version('bps')}\n"


@pytest.mark.parametrize("typo,meant", [("trian", "run"), ("evalute", "evaluate"), ("shwo", "show"),
                                        ("reprot", "report"), ("eval", "evaluate")])
def test_an_unknown_command_says_which_one_was_meant(capsys, typo, meant):
    assert main([typo]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: Unknown command '{typo}'. Did you mean '{meant}'?")


def test_an_unknown_command_far_from_any(capsys):
    assert main(["xyzzy"]) == 2
    err = capsys.readouterr().err
    assert "Unknown command 'xyzzy'." in err and "Did you mean" not in err


def test_help_names_every_command(capsys):
    from bps.cli import COMMANDS

    assert main(["help"]) == 0
    out = capsys.readouterr().out
    assert all(f"  {name}" in out for name in COMMANDS)



def test_rerun_repeats_a_run_from_its_folder_and_checks_the_numbers(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", "mpd", "inverted-pendulum", *TINY, "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["rerun", str(out), "--no-progress"]) == 0
    assert "identical metrics" in capsys.readouterr().out
    repeat = tmp_path / "r-rerun"
    original = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    again = [json.loads(line) for line in (repeat / "metrics.jsonl").read_text().splitlines()]
    untimed = [[{k: v for k, v in m.items() if not k.startswith("time/")} for m in rows]
               for rows in (original, again)]
    assert untimed[0] == untimed[1]
    # a repeat that computes something else is reported, and the status says so
    lines = (repeat / "metrics.jsonl").read_text().splitlines()
    first = json.loads(lines[0])
    first["best_return"] += 1.0
    (repeat / "metrics.jsonl").write_text("\n".join([json.dumps(first), *lines[1:]]) + "\n")
    from bps.run.rerun import check

    result = check(out, repeat)
    assert not result.identical and result.first_difference == 0 and result.key == "best_return"
    # the repeat never goes over a folder that exists
    assert main(["rerun", str(out), "--no-progress"]) == 1
    assert "exists" in capsys.readouterr().err


def test_variant_flag_and_a_variant_file_in_place_of_the_method(tmp_path, capsys):
    variant = tmp_path / "v.toml"
    variant.write_text('method = "mpd"\nsummary = "mpd with a smaller window"\n[bo]\nwindow = 5\n')
    for argv in (["--variant", str(variant)], [f"--variant={variant}"], [str(variant)]):
        out = tmp_path / f"r{len(list(tmp_path.iterdir()))}"
        assert main(["run", *argv, "inverted-pendulum", *TINY[:2], *TINY[4:], "--out", str(out)]) == 0
        saved = json.loads((out / "config.json").read_text())["config"]
        assert saved["method"] == "mpd" and saved["bo"]["window"] == 5
    assert main(["run", "--variant", "mpd", "inverted-pendulum"]) == 1
    assert "variant file" in capsys.readouterr().err


def test_plot_names_the_file_it_writes_and_reads_this_folder_by_default(tmp_path, capsys,
                                                                      monkeypatch):
    out = tmp_path / "r"
    assert main(["run", "ars", "inverted-pendulum", *TINY, "--out", str(out)]) == 0
    capsys.readouterr()
    folder = tmp_path / "figures"
    folder.mkdir()
    assert main(["plot", str(out), "--out", str(folder)]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {folder / 'curves.png'}"
    assert (folder / "curves.png").is_file()
    assert main(["plot", str(out), "--out", str(tmp_path / "bare")]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {tmp_path / 'bare.png'}"
    assert (tmp_path / "bare.png").is_file() and not (tmp_path / "bare").exists()
    monkeypatch.chdir(tmp_path)
    assert main(["plot"]) == 0  # the runs below this folder
    assert (tmp_path / "curves.png").is_file()
