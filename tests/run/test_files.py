"""A run folder's files are regular files in it: a link (pointing anywhere), a FIFO or a device
in the place of one is refused at once by every command, nothing is read or written through it,
and an oversize file is refused before it is read."""

import dataclasses
import os
import shutil

import numpy as np
import pytest

from bps.cli import main
from bps.errors import RunFileError
from bps.run import files
from bps.run.folder import LOCK_FILE
from bps.run.load import load_run
from bps.run.records import (
    BEST_POLICY,
    CHECKPOINT_FILE,
    CONFIG_FILE,
    CONFIG_LIMIT,
    FINAL_POLICY,
    METRICS_FILE,
    TENSORBOARD_DIR,
    read_metrics,
)
from bps.run.runner import Runner
from tests.run.tiny import strip_times, tiny_config


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ars") / "run"
    Runner(tiny_config("ars", folder, episodes=24)).run()
    return folder


@pytest.fixture
def folder(tmp_path, finished):
    """A copy of the finished run, and an outside file that a link points to."""
    copy = tmp_path / "run"
    shutil.copytree(finished, copy)
    return copy


def outside(tmp_path, name, data):
    path = tmp_path / "elsewhere" / name
    path.parent.mkdir(exist_ok=True)
    path.write_bytes(data)
    return path


def replace_by(path, kind, target=None):
    """Put a link to `target`, a FIFO or a link to /dev/zero where `path` was."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        path.unlink(missing_ok=True)
    if kind == "link":
        path.symlink_to(target)
    elif kind == "fifo":
        os.mkfifo(path)
    elif kind == "zero":
        path.symlink_to("/dev/zero")


REFUSED = {"link": "is a symbolic link, not a regular file",
           "fifo": "is a FIFO \\(named pipe\\), not a regular file",
           "zero": "is a symbolic link, not a regular file"}


def test_the_helpers_refuse_links_fifos_and_devices_and_bound_what_they_read(tmp_path):
    regular = outside(tmp_path, "a.txt", b"0123456789")
    assert files.read_bytes(regular, 10) == b"0123456789"
    with pytest.raises(RunFileError, match="holds 10 bytes, more than the 9"):
        files.read_bytes(regular, 9)
    link, fifo = tmp_path / "link", tmp_path / "fifo"
    link.symlink_to(regular)
    os.mkfifo(fifo)
    for path, kind in ((link, "a symbolic link"), (fifo, "a FIFO"), (tmp_path, "a folder")):
        with pytest.raises(RunFileError, match=f"is {kind}"):
            files.read_bytes(path, 100)
    with pytest.raises(RunFileError, match="a character device"):
        files.read_bytes(files.Path("/dev/zero"), 100)  # named directly: fstat sees the device
    for path in (link, fifo):
        with pytest.raises(RunFileError):
            files.open_append(path)
        with pytest.raises(RunFileError):
            files.write_bytes(path, b"x")
    assert regular.read_bytes() == b"0123456789" and link.is_symlink()
    with pytest.raises(FileNotFoundError):
        files.read_bytes(tmp_path / "absent", 10)
    files.write_bytes(tmp_path / "new", b"whole")
    assert (tmp_path / "new").read_bytes() == b"whole"
    assert not files.temporary_name(tmp_path / "new").exists()


@pytest.mark.timeout(60)
@pytest.mark.parametrize("name,kind", [
    (METRICS_FILE, "link"), (METRICS_FILE, "fifo"), (METRICS_FILE, "zero"),
    (CONFIG_FILE, "link"), (CONFIG_FILE, "fifo"), (CONFIG_FILE, "zero"),
    (BEST_POLICY, "link"), (FINAL_POLICY, "fifo"), (CHECKPOINT_FILE, "zero"),
])
def test_show_and_report_refuse_a_file_that_is_not_regular_at_once(
        tmp_path, folder, capsys, name, kind):
    target = outside(tmp_path, name, (folder / name).read_bytes())
    replace_by(folder / name, kind, target)
    assert main(["show", str(folder)]) == 1
    err = capsys.readouterr().err
    assert f"{folder / name} " in err and "not a regular file" in err and "Traceback" not in err
    assert main(["report", str(folder), "--out", str(tmp_path / "report")]) == 1
    err = capsys.readouterr().err
    assert "not a regular file" in err and "Traceback" not in err


@pytest.mark.timeout(60)
@pytest.mark.parametrize("name,kind", [
    (METRICS_FILE, "link"), (METRICS_FILE, "fifo"), (METRICS_FILE, "zero"),
    (CONFIG_FILE, "link"), (CHECKPOINT_FILE, "link"), (CHECKPOINT_FILE, "fifo"),
    (LOCK_FILE, "link"), (LOCK_FILE, "fifo"),
])
def test_resume_refuses_such_a_file_and_writes_nothing_through_it(tmp_path, folder, name, kind):
    source = folder / name if (folder / name).exists() else None
    target = outside(tmp_path, name, source.read_bytes() if source else b"")
    for policy in (FINAL_POLICY, BEST_POLICY):  # unfinished: the resumed run would play on
        (folder / policy).unlink()
    replace_by(folder / name, kind, target)
    before = target.read_bytes()
    with pytest.raises(RunFileError, match=REFUSED[kind]):
        Runner(tiny_config("ars", folder, episodes=40), resume=True).run()
    assert target.read_bytes() == before
    assert not (folder / FINAL_POLICY).exists()


def test_a_linked_policy_file_is_refused_by_load_run_and_evaluate(tmp_path, folder, capsys):
    target = outside(tmp_path, BEST_POLICY, (folder / BEST_POLICY).read_bytes())
    replace_by(folder / BEST_POLICY, "link", target)
    with pytest.raises(RunFileError, match=REFUSED["link"]):
        load_run(folder)
    with pytest.raises(RunFileError, match=REFUSED["link"]):
        load_run(folder / BEST_POLICY)
    np.testing.assert_array_equal(load_run(folder, "final").policy.theta,
                                  np.load(folder / FINAL_POLICY)["theta"])
    assert main(["evaluate", str(folder), "--episodes", "1", "--workers", "1"]) == 1
    assert REFUSED["link"] in capsys.readouterr().err


def test_a_finished_run_never_writes_its_policies_through_a_link(tmp_path, folder):
    """Given more episodes, the run writes its policies anew; a link put in their place is
    refused before the run plays (the file it points to is untouched)."""
    target = outside(tmp_path, FINAL_POLICY, b"someone else's file")
    replace_by(folder / FINAL_POLICY, "link", target)
    with pytest.raises(RunFileError, match=REFUSED["link"]):
        Runner(tiny_config("ars", folder, episodes=40), resume=True).run()
    assert target.read_bytes() == b"someone else's file"


def test_a_linked_tensorboard_folder_is_refused(tmp_path, folder, capsys):
    pytest.importorskip("tensorboard")
    elsewhere = tmp_path / "elsewhere-tb"
    elsewhere.mkdir()
    (folder / TENSORBOARD_DIR).symlink_to(elsewhere, target_is_directory=True)
    for policy in (FINAL_POLICY, BEST_POLICY):
        (folder / policy).unlink()
    config = tiny_config("ars", folder, episodes=40)
    config = config.replace(run=dataclasses.replace(config.run, tensorboard=True))
    with pytest.raises(RunFileError, match="is a symbolic link, not a folder"):
        Runner(config, resume=True).run()
    assert list(elsewhere.iterdir()) == []
    assert main(["show", str(folder)]) == 1
    assert "is a symbolic link, not a folder" in capsys.readouterr().err


def test_an_oversize_file_is_refused_before_it_is_read(folder, capsys):
    with open(folder / CONFIG_FILE, "r+b") as f:
        f.truncate(CONFIG_LIMIT + 1)  # sparse: nothing is written, and nothing may be read
    assert main(["show", str(folder)]) == 1
    err = capsys.readouterr().err
    assert f"holds {CONFIG_LIMIT + 1} bytes, more than the {CONFIG_LIMIT}" in err


def test_a_regular_folder_still_resumes_to_the_same_numbers(tmp_path, finished):
    """The checks change nothing for a folder as BPS wrote it: a resumed copy given a larger
    budget logs what a run with that budget from the start logs."""
    copy = tmp_path / "copy"
    shutil.copytree(finished, copy)
    Runner(tiny_config("ars", copy, episodes=40), resume=True).run()
    Runner(tiny_config("ars", tmp_path / "whole", episodes=40)).run()
    assert strip_times(read_metrics(copy)) == strip_times(read_metrics(tmp_path / "whole"))


def test_a_full_disk_names_the_file_keeps_the_last_checkpoint_and_the_run_resumes(
        tmp_path, monkeypatch, capsys):
    """The disk fills up while the third checkpoint is written: one line names the file, says
    that the run keeps its last checkpoint and how to resume; no temporary file is left, and
    the resumed run ends with the numbers of an uninterrupted one."""
    import errno
    import zipfile

    from bps.run.checkpoint import STATE_MEMBER

    args = ["ars", "inverted-pendulum", "--episodes", "40", "--env.max-episode-steps", "30",
            "--eval-episodes", "1", "--workers", "1", "--no-progress", "--checkpoint-every", "1"]
    assert main(["run", *args, "--out", str(tmp_path / "full")]) == 0
    real, checkpoints = zipfile.ZipFile.writestr, [0]

    def writestr(self, info, data, *rest, **kwargs):
        if getattr(info, "filename", info) == STATE_MEMBER:
            checkpoints[0] += 1
            if checkpoints[0] == 3:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))  # no file name, as a disk
        return real(self, info, data, *rest, **kwargs)

    monkeypatch.setattr(zipfile.ZipFile, "writestr", writestr)
    folder = tmp_path / "cut"
    capsys.readouterr()
    assert main(["run", *args, "--out", str(folder)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert f"Cannot write {folder / CHECKPOINT_FILE}: No space left on device (the disk is " \
           "full)" in err
    assert "keeps its checkpoint at" in err and f"`bps resume {folder}`" in err
    assert not [p.name for p in folder.iterdir() if "tmp" in p.name]
    monkeypatch.undo()
    assert main(["resume", str(folder), "--no-progress"]) == 0
    assert strip_times(read_metrics(folder)) == strip_times(read_metrics(tmp_path / "full"))


def test_a_full_disk_outside_a_run_folder_says_the_disk_is_full(monkeypatch, capsys):
    import errno

    from bps import cli

    def export(argv):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setitem(cli.COMMANDS, "export", export)
    assert main(["export", "run", "--out", "p.onnx"]) == 1
    err = capsys.readouterr().err
    assert "No space left on device (the disk is full). Free space" in err
    assert "Check that the path exists" not in err
