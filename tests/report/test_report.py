"""bps report: reads run folders only, writes only into its own folders, names what it skipped."""

import json
import logging
import shutil
import subprocess
import sys

import pytest

from bps.cli import main
from bps.errors import BPSError
from bps.report import OUTPUTS, make_report
from bps.report.output import MARKER
from bps.run.records import read_metrics


@pytest.fixture
def runs(tmp_path, finished_run):
    """Two copies of a finished run, as seeds 0 and 1 of a sweep folder."""
    for seed in (0, 1):
        folder = tmp_path / "sweep" / f"ars-s{seed}"
        shutil.copytree(finished_run, folder)
        config = json.loads((folder / "config.json").read_text())
        config["config"]["run"]["seed"] = seed
        (folder / "config.json").write_text(json.dumps(config))
    return tmp_path / "sweep"


def test_a_report_writes_only_into_its_own_folders(runs, tmp_path):
    out = tmp_path / "report"
    report = make_report([runs], out)
    assert (out / MARKER).is_file() and (out / "table.md") in report.files
    make_report([runs], out)  # its own folder: written again
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "table.md").write_text("my notes")
    with pytest.raises(BPSError, match="--force"):
        make_report([runs], foreign)
    assert (foreign / "table.md").read_text() == "my notes" and not (foreign / MARKER).exists()
    (foreign / "README.md").write_text("kept")
    make_report([runs], foreign, force=True)
    assert (foreign / "table.md").read_text().startswith("| method")
    assert (foreign / "README.md").read_text() == "kept"  # not one of the report's names
    make_report([runs], tmp_path / "empty")  # an empty or new folder is fine


def test_a_corrupt_metrics_line_is_named_and_the_rest_is_kept(runs, tmp_path, caplog):
    path = runs / "ars-s1" / "metrics.jsonl"
    lines = path.read_text().splitlines()
    assert len(lines) >= 3
    lines[1] = lines[1][: len(lines[1]) // 2]  # a damaged line in the middle
    path.write_text("\n".join(lines) + "\n")
    with caplog.at_level(logging.WARNING):
        report = make_report([runs], tmp_path / "report")
    problem = f"{path} line 2 is not a JSON object"
    assert any(problem in m for m in report.missing)
    assert problem in (tmp_path / "report" / OUTPUTS["missing"]).read_text()
    assert any(problem in r.getMessage() for r in caplog.records)
    assert len(read_metrics(runs / "ars-s1")) == len(lines) - 1  # not cut at the bad line
    assert "| ars | inverted-pendulum | centers | 24 | 2 |" in (tmp_path / "report/table.md").read_text()


def test_a_foreign_config_json_is_skipped_and_named(runs, tmp_path):
    (runs / "notes").mkdir()
    (runs / "notes" / "config.json").write_text('{"something": "else"}')
    report = make_report([runs], tmp_path / "report")
    assert any("notes: not a BPS run folder, skipped" in m for m in report.missing)
    with pytest.raises(BPSError, match="No run folders under .*not a BPS run folder"):
        make_report([runs / "notes"], tmp_path / "other")


def test_an_unwritable_output_is_an_error_not_a_traceback(runs, tmp_path, capsys):
    (tmp_path / "file").write_text("")
    assert main(["report", str(runs), "--out", str(tmp_path / "file" / "report")]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"error: cannot use {tmp_path / 'file' / 'report'}") and "\n" == err[-1:]
    assert "Traceback" not in err


def test_report_without_folders_is_a_usage_error(capsys):
    for argv in (["report"], ["report", "--out", "x"]):
        assert main(argv) == 1
        err = capsys.readouterr().err
        assert err.startswith("error: Usage: bps report DIR...") and "Traceback" not in err


def test_the_report_runs_no_experiment(runs, tmp_path):
    """Fig. 1 needs `--landscape` (or `bps landscape`); reading folders imports no method."""
    code = ("import sys; from pathlib import Path; from bps.report import make_report; "
            f"make_report([Path({str(runs)!r})], Path({str(tmp_path / 'r')!r})); "
            "print(' '.join(sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = set(out.stdout.split())
    experiments = {"bps.experiments.landscape", "bps.methods.abs", "bps.methods.mpd",
                   "bps.methods.ars", "bps.critics.ensemble"}
    assert "bps.report.table" in loaded and not experiments & loaded
    assert not (tmp_path / "r" / "landscape.png").exists()


def test_landscape_only_on_request(runs, tmp_path, monkeypatch, capsys):
    import bps.experiments.landscape as landscape

    drawn = []

    def fake(out, seed=0):  # the experiment itself is tested in tests/experiments
        drawn.append(out)
        out.write_bytes(b"png")
        return out

    monkeypatch.setattr(landscape, "plot_landscape", fake)
    assert main(["report", str(runs), "--out", str(tmp_path / "r")]) == 0
    assert drawn == []
    assert main(["report", str(runs), "--out", str(tmp_path / "r"), "--landscape"]) == 0
    assert drawn == [tmp_path / "r" / landscape.LANDSCAPE_FILE]
    assert main(["report", str(runs), "--out", str(tmp_path / "r")]) == 0
    assert (tmp_path / "r" / "landscape.png").exists()  # not the report's to remove
