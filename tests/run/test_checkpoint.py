"""Checkpoints are data: every checkpoint of every method reads back to the state it saved and
resumes to the uninterrupted numbers, and a hostile or damaged one is refused before anything
runs."""

import dataclasses
import hashlib
import io
import json
import os
import shutil
import zipfile

import numpy as np
import pytest

from bps.cli import main
from bps.errors import CheckpointError
from bps.methods.registry import METHODS
from bps.policies.saved import load_policy
from bps.run import runner as runner_module
from bps.run.checkpoint import (
    CHECKPOINT_FILE,
    FORMAT,
    PICKLED_CHECKPOINT_FILE,
    STATE_MEMBER,
    load_checkpoint,
    read_checkpoint,
    save_checkpoint,
)
from bps.run.records import FINAL_POLICY, METRICS_FILE, read_metrics
from bps.run.runner import Runner
from tests.run.tiny import DEEPRL, strip_times, tiny_config, with_hidden


def run_keeping_checkpoints(monkeypatch, config):
    """Run `config` with a checkpoint after every iteration; the bytes of each, in order."""
    written, original = [], runner_module.save_checkpoint

    def keep(folder, *args):
        original(folder, *args)
        written.append((folder / CHECKPOINT_FILE).read_bytes())

    monkeypatch.setattr(runner_module, "save_checkpoint", keep)
    Runner(config.replace(run=dataclasses.replace(config.run, checkpoint_every=1))).run()
    monkeypatch.undo()
    return written


def crashed_copy(full, cut, checkpoint):
    """`full`'s folder as a crash right after `checkpoint` would leave it: unfinished, and with
    the records written after the checkpoint still in metrics.jsonl."""
    shutil.copytree(full, cut)
    for name in (FINAL_POLICY, "best_policy.npz"):
        (cut / name).unlink()
    (cut / CHECKPOINT_FILE).write_bytes(checkpoint)


@pytest.mark.parametrize("method,hidden", [
    *[pytest.param(name, 0, marks=DEEPRL) if METHODS[name].reference else (name, 0)
      for name in sorted(METHODS)], ("mpd", 4), ("abs", 4)])  # 4: a hidden layer
def test_every_checkpoint_of_every_method_reads_back_to_its_bytes_and_resumes_exactly(
        tmp_path, monkeypatch, method, hidden):
    full = tmp_path / "full"
    written = run_keeping_checkpoints(
        monkeypatch, with_hidden(tiny_config(method, full, episodes=30), hidden))
    assert len(written) >= 3
    for data in written:  # the start, each iteration, the end
        (tmp_path / "one").mkdir(exist_ok=True)
        (tmp_path / "one" / CHECKPOINT_FILE).write_bytes(data)
        checkpoint = read_checkpoint(tmp_path / "one")
        state = load_checkpoint(tmp_path / "one")
        save_checkpoint(tmp_path / "one", checkpoint.config, checkpoint.metrics, state.state_dict())
        assert (tmp_path / "one" / CHECKPOINT_FILE).read_bytes() == data
    center = load_checkpoint(full).method.center
    final, _ = load_policy(full / FINAL_POLICY)
    for a, b in zip(layers(center), layers(final), strict=True):
        np.testing.assert_array_equal(a, b)  # a deep actor's weight matrices, or θ
    middle = written[len(written) // 2]
    crashed_copy(full, tmp_path / "cut", middle)
    assert len(read_metrics(tmp_path / "cut")) > read_checkpoint(tmp_path / "cut").metrics.records
    Runner(with_hidden(tiny_config(method, tmp_path / "cut", episodes=30), hidden),
           resume=True).run()
    assert strip_times(read_metrics(tmp_path / "cut")) == strip_times(read_metrics(full))
    assert load_checkpoint(tmp_path / "cut").method.iteration == load_checkpoint(
        full).method.iteration


def without_hidden_fields(node):
    """A state tree as a BPS without --policy.hidden wrote it: its policies and policy forms
    have no `hidden` field. Returns how many it changed."""
    changed = 0
    if isinstance(node, dict):
        if node.get("$value") in ("LinearPolicy", "PolicyForm"):
            assert node["fields"].pop("hidden") == 0
            changed += 1
        return changed + sum(without_hidden_fields(v) for v in node.values())
    if isinstance(node, list):
        return sum(without_hidden_fields(v) for v in node)
    return 0


def test_a_checkpoint_written_before_the_hidden_layer_resumes_exactly(tmp_path, monkeypatch):
    """The same format without the fields added for --policy.hidden (in the configuration, the
    policies and ABS's policy forms) reads as the linear policy and resumes to the same numbers."""
    full = tmp_path / "full"
    written = run_keeping_checkpoints(monkeypatch, tiny_config("abs", full, episodes=30))
    files = members(written[len(written) // 2])
    head = json.loads(files[STATE_MEMBER])
    assert without_hidden_fields(head["state"]) >= 2
    kinds = json.dumps(head["state"])
    assert '"$value": "PolicyForm"' in kinds and '"$value": "LinearPolicy"' in kinds
    del head["config"]["policy"]["hidden"]
    head["config_sha256"] = hashlib.sha256(json.dumps(
        head["config"], sort_keys=True, separators=(",", ":")).encode()).hexdigest()
    files[STATE_MEMBER] = json.dumps(head).encode()
    crashed_copy(full, tmp_path / "cut", zipped(files))
    assert load_checkpoint(tmp_path / "cut").method.center.hidden == 0
    Runner(tiny_config("abs", tmp_path / "cut", episodes=30), resume=True).run()
    assert strip_times(read_metrics(tmp_path / "cut")) == strip_times(read_metrics(full))


def layers(policy):
    """A deep actor's weight matrices, or a linear policy's θ."""
    return policy.weights if hasattr(policy, "weights") else (policy.theta,)


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished tiny MPD run and the checkpoints it wrote (after every iteration)."""
    folder = tmp_path_factory.mktemp("mpd") / "full"
    with pytest.MonkeyPatch.context() as monkeypatch:
        written = run_keeping_checkpoints(monkeypatch, tiny_config("mpd", folder))
    return folder, written


def members(data):
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        return {name: z.read(name) for name in z.namelist()}


def zipped(files, compression=zipfile.ZIP_STORED):
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", compression) as z:
        for name, data in files.items():
            z.writestr(name, data)
    return out.getvalue()


def edited(data, edit_head=None, **arrays):
    """The checkpoint `data` with its state.json changed by `edit_head(head)` and the members
    named in `arrays` (by the name of the state entry whose array they hold) replaced."""
    files = members(data)
    head = json.loads(files[STATE_MEMBER])
    for entry, array in arrays.items():
        buffer = io.BytesIO()
        np.save(buffer, array, allow_pickle=array.dtype.hasobject)
        files[head["state"]["method"][entry]["$array"]] = buffer.getvalue()
    if edit_head is not None:
        edit_head(head)
    files[STATE_MEMBER] = json.dumps(head).encode()
    return zipped(files)


class WritesMarker:
    """Unpickled, it creates the file `marker` (as any pickled callable could do anything)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def first_value_named(node, name):
    """The first `$value` node of type `name` in a state tree."""
    if isinstance(node, dict):
        if node.get("$value") == name:
            return node
        node = list(node.values())
    if isinstance(node, list):
        for child in node:
            found = first_value_named(child, name)
            if found is not None:
                return found
    return None


def rename_first(name):
    """An edit of state.json that renames the first value of type `name` to os.system."""
    def rename(head):
        first_value_named(head["state"], name)["$value"] = "os.system"

    return rename


def hostile(case, data, marker):
    """The bytes of a checkpoint.zip, or (name, bytes) of a file to put beside it."""
    object_array = np.array([WritesMarker(marker)], dtype=object)
    return {
        "unknown type": lambda: edited(data, rename_first("Normalizer")),
        "unexpected key": lambda: edited(data, lambda h: h["state"]["method"].update(extra=1)),
        "missing key": lambda: edited(data, lambda h: h["state"]["method"].pop("theta")),
        "wrong array shape": lambda: edited(data, theta=np.zeros(3)),
        "wrong array dtype": lambda: edited(data, theta=np.zeros(4, np.float32)),
        "object array": lambda: edited(data, theta=object_array),
        "absent member": lambda: edited(data, lambda h: h["state"]["method"].update(
            theta={"$array": "arrays/999.npy"})),
        "unknown tag": lambda: edited(data, lambda h: h["state"]["method"].update(
            theta={"$call": "os.system"})),
        "unknown scalar": lambda: edited(data, lambda h: h["state"].update(
            elapsed={"$scalar": "object", "value": 1})),
        "edited config": lambda: edited(data, lambda h: h["config"]["bo"].update(queries=5)),
        "other format": lambda: edited(data, lambda h: h.update(format=FORMAT + 1, bps="9.9")),
        "older format": lambda: edited(data, lambda h: h.update(format=FORMAT - 1,
                                                               bps="0.2.0.dev1")),
        "not a zip": lambda: b"not a zip file",
        "empty": lambda: b"",
        "cut zip": lambda: data[: len(data) // 2],
        "zip without state": lambda: zipped({"notes.txt": b"hello"}),
        "compressed": lambda: zipped(members(data), zipfile.ZIP_DEFLATED),
        "a pickle": lambda: b"\x80\x05" + b"\x00" * 20,
    }[case]()


EXPECTED = {
    "unknown type": "'os.system', which is not among the value types",
    "unexpected key": r"unexpected keys \['extra'\]", "missing key": r"lacks \['theta'\]",
    "wrong array shape": r"theta is a float64 array of shape \(3,\), expected a float64 array "
                         r"of shape \(4\)",
    "wrong array dtype": "theta is a float32 array", "object array": "not a plain .npy array",
    "absent member": "'arrays/999.npy', which the file does not hold",
    "unknown tag": "tagged '\\$call'", "unknown scalar": "is not one of",
    "edited config": "does not match its sha256",
    "other format": f"written by BPS 9.9 in checkpoint format {FORMAT + 1}; this BPS .* reads "
                    f"format {FORMAT}. Resume the run with BPS 9.9",
    "older format": f"written by BPS 0.2.0.dev1 in checkpoint format {FORMAT - 1}; this BPS .* "
                    f"reads format {FORMAT}. Resume the run with BPS 0.2.0.dev1, or start it again",
    "not a zip": "damaged", "empty": "damaged", "cut zip": "damaged",
    "zip without state": "not a BPS checkpoint", "compressed": "compressed member",
    "a pickle": "older BPS \\(checkpoint format 1, a pickle\\).* bps 0.1.0",
}


@pytest.mark.parametrize("case", sorted(EXPECTED))
def test_a_hostile_or_damaged_checkpoint_is_refused_and_nothing_runs(tmp_path, finished, case):
    full, written = finished
    folder, marker = tmp_path / "r", tmp_path / "pwned"
    crashed_copy(full, folder, written[2])
    (folder / CHECKPOINT_FILE).write_bytes(hostile(case, written[2], marker))
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    with pytest.raises(CheckpointError, match=EXPECTED[case]) as error:
        Runner(tiny_config("mpd", folder), resume=True).run()
    message = str(error.value)
    if case not in ("not a zip", "empty", "cut zip", "zip without state"):
        assert "BPS" in message and ("start it again" in message or "start the run" in message)
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before
    assert not marker.exists()


def test_a_hostile_checkpoint_in_a_run_folder_is_refused_by_the_cli_and_by_a_sweep(
        tmp_path, finished, capsys):
    from bps.configure import config_from_options
    from bps.run.sweep import plan, sweep

    full, written = finished
    marker = tmp_path / "pwned"
    crashed_copy(full, tmp_path / "r", written[2])
    (tmp_path / "r" / CHECKPOINT_FILE).write_bytes(hostile("object array", written[2], marker))
    assert main(["resume", str(tmp_path / "r"), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "not a plain .npy array" in err and "Traceback" not in err and not marker.exists()

    options = ["--episodes", "12", "--env.max-episode-steps", "30", "--eval-episodes", "1"]
    (run,) = plan(["ars"], ["inverted-pendulum"], 1, tmp_path / "sweep")
    Runner(config_from_options("ars", "inverted-pendulum", [
        *options, "--seed", "0", "--out", str(run.folder), "--workers", "1"])).run()
    (run.folder / FINAL_POLICY).unlink()  # unfinished: the sweep will resume it
    data = (run.folder / CHECKPOINT_FILE).read_bytes()
    (run.folder / CHECKPOINT_FILE).write_bytes(edited(data, rename_first("Normalizer")))
    (outcome,) = sweep([run], options, parallel=1, retries=0, poll_seconds=0.2)
    assert outcome.status == "failed" and "CheckpointError" in outcome.error
    assert "not among the value types" in outcome.error


def test_a_folder_with_a_pickled_checkpoint_says_which_bps_resumes_it(tmp_path, finished, capsys):
    """A checkpoint.pkl of BPS ≤ 0.1.0 is never unpickled; `bps resume` and a sweep both name the
    version that reads it (a sweep keeps the folder rather than starting the run again)."""
    from bps.run.sweep import plan, sweep

    full, _ = finished
    folder = tmp_path / "old"
    crashed_copy(full, folder, b"")
    (folder / CHECKPOINT_FILE).unlink()
    (folder / PICKLED_CHECKPOINT_FILE).write_bytes(b"\x80\x04K\x01.")
    assert main(["resume", str(folder), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "written by an older BPS (checkpoint format 1, a pickle)" in err
    assert "bps 0.1.0" in err and "Traceback" not in err
    (run,) = plan(["mpd"], ["inverted-pendulum"], 1, tmp_path / "sweep")
    shutil.copytree(folder, run.folder)
    (outcome,) = sweep([run], ["--episodes", "40"], parallel=1, retries=0, poll_seconds=0.2)
    assert outcome.status == "failed" and "checkpoint format 1" in outcome.error
    assert (run.folder / PICKLED_CHECKPOINT_FILE).exists()


@pytest.mark.parametrize("edit,shown", [
    ({"method": "gibo"}, "method: 'mpd' vs 'gibo'"),
    ({"bo": {"queries": 3}}, "bo.queries: 2 vs 3"),
])
def test_an_edited_config_json_is_refused(tmp_path, finished, capsys, edit, shown):
    full, written = finished
    folder = tmp_path / "r"
    crashed_copy(full, folder, written[2])
    payload = json.loads((folder / "config.json").read_text())
    for key, value in edit.items():
        if isinstance(value, dict):
            payload["config"][key].update(value)
        else:
            payload["config"][key] = value
    (folder / "config.json").write_text(json.dumps(payload))
    before = (folder / METRICS_FILE).read_bytes()
    assert main(["resume", str(folder), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "is not the configuration the run's checkpoint was written with" in err
    assert shown in err and "(checkpoint vs config.json)" in err and "Traceback" not in err
    assert (folder / METRICS_FILE).read_bytes() == before


def test_a_metrics_file_with_a_cut_last_line_is_repaired_to_the_checkpoint_and_resumes(
        tmp_path, finished):
    full, written = finished
    folder = tmp_path / "r"
    crashed_copy(full, folder, written[2])
    prefix = read_checkpoint(folder).metrics
    assert prefix.records >= 1
    kept = (full / METRICS_FILE).read_bytes()[: prefix.bytes]
    (folder / METRICS_FILE).write_bytes(kept + b'{"iteration": 9, "epis')  # cut by a crash
    Runner(tiny_config("mpd", folder), resume=True).run()
    assert strip_times(read_metrics(folder)) == strip_times(read_metrics(full))
    assert (folder / METRICS_FILE).read_bytes().startswith(kept)


@pytest.mark.parametrize("damage,found", [
    (lambda data, n: b"", "is empty"),
    (lambda data, n: None, "is missing"),
    (lambda data, n: data[: n - 5], "holds only"),
    (lambda data, n: data.replace(b'"iteration": 0', b'"iteration": 7', 1), "differ from them"),
])
def test_a_metrics_file_that_lost_or_changed_checkpointed_records_is_refused(
        tmp_path, finished, damage, found):
    full, written = finished
    folder = tmp_path / "r"
    crashed_copy(full, folder, written[2])
    n = read_checkpoint(folder).metrics.bytes
    damaged = damage((folder / METRICS_FILE).read_bytes(), n)
    if damaged is None:
        (folder / METRICS_FILE).unlink()
    else:
        (folder / METRICS_FILE).write_bytes(damaged)
    with pytest.raises(CheckpointError, match=found) as error:
        Runner(tiny_config("mpd", folder), resume=True)
    assert "cannot be continued from this folder" in str(error.value)
    if damaged is not None:
        assert (folder / METRICS_FILE).read_bytes() == damaged
