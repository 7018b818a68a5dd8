"""A damaged policy file or checkpoint (a flipped byte, a garbled zip directory) is named as
damaged in one line, wherever BPS reads one: `bps evaluate`, `bps export`, --init-policy,
`bps resume` and the Python API."""

import shutil
import zipfile

import pytest

from bps.archives import damage
from bps.cli import main
from bps.errors import CheckpointError
from bps.run.checkpoint import CHECKPOINT_FILE, read_checkpoint
from bps.run.records import BEST_POLICY, FINAL_POLICY, read_policy


def flip(path, offset):
    data = bytearray(path.read_bytes())
    data[offset] ^= 0x55
    path.write_bytes(bytes(data))


def last_data_byte(path, member):
    """The offset of the last byte of `member`'s stored data (read from its local header)."""
    data = path.read_bytes()
    with zipfile.ZipFile(path) as z:
        info = z.getinfo(member)
    start = info.header_offset
    names = int.from_bytes(data[start + 26:start + 28], "little")
    extra = int.from_bytes(data[start + 28:start + 30], "little")
    return start + 30 + names + extra + info.compress_size - 1


def version_needed_in_directory(path):
    """The offset of the first central-directory entry's "version needed to extract"."""
    return path.read_bytes().index(b"PK\x01\x02") + 6


def one_line_error(capsys, *args):
    assert main([str(a) for a in args]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.startswith("error: ") and err.count("\n") == 1, err
    return err


@pytest.fixture
def damaged_run(finished_run, tmp_path):
    """A copy of a finished run whose two policy files each have one flipped byte in θ."""
    folder = tmp_path / "run"
    shutil.copytree(finished_run, folder)
    for name in (BEST_POLICY, FINAL_POLICY):
        flip(folder / name, last_data_byte(folder / name, "theta.npy"))
    return folder


def test_a_policy_file_with_a_bad_crc_is_named_damaged_wherever_it_is_read(damaged_run, tmp_path,
                                                                          capsys):
    best = damaged_run / BEST_POLICY
    assert damage(best.read_bytes()) == "its member theta.npy fails its CRC-32 check"
    with pytest.raises(CheckpointError, match=f"The policy file {best} is damaged: its member "
                                              "theta.npy fails its CRC-32 check"):
        read_policy(best)
    for command in (["evaluate", damaged_run, "--episodes", "1"],
                    ["export", damaged_run, "--out", tmp_path / "p.npz"],
                    ["run", "ars", "inverted-pendulum", "--episodes", "40", "--no-progress",
                     "--init-policy", best, "--out", tmp_path / "warm"]):
        err = one_line_error(capsys, *command)
        assert "is damaged" in err and "CRC-32" in err, err
    assert not (tmp_path / "p.npz").exists() and not (tmp_path / "warm").exists()


def test_a_policy_file_with_a_garbled_zip_directory_is_named_damaged(finished_run, tmp_path):
    path = tmp_path / "p.npz"
    shutil.copy(finished_run / BEST_POLICY, path)
    flip(path, version_needed_in_directory(path))  # zipfile: NotImplementedError
    with pytest.raises(CheckpointError, match="is damaged: its zip structure is broken"):
        read_policy(path)
    path.write_bytes(b"{\"theta\": [0.0]}")  # not damaged: another kind of file
    with pytest.raises(CheckpointError, match="not a policy file: its first bytes"):
        read_policy(path)


def test_a_checkpoint_with_a_garbled_zip_directory_is_named_damaged(finished_run, tmp_path,
                                                                    capsys):
    folder = tmp_path / "run"
    shutil.copytree(finished_run, folder)
    (folder / FINAL_POLICY).unlink()  # unfinished: resume reads its checkpoint
    flip(folder / CHECKPOINT_FILE, version_needed_in_directory(folder / CHECKPOINT_FILE))
    with pytest.raises(CheckpointError, match="is damaged and cannot be read"):
        read_checkpoint(folder)
    assert "is damaged" in one_line_error(capsys, "resume", folder, "--no-progress")
