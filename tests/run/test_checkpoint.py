"""Checkpoints load without running code: the allow-list admits every real checkpoint of every
method and refuses anything else, before it is imported or called."""

import dataclasses
import io
import os
import pickle
from fractions import Fraction

import numpy as np
import pytest
import torch

from bps.cli import main
from bps.errors import CheckpointError, UnsafeCheckpointError
from bps.methods.base import Method
from bps.methods.registry import METHODS
from bps.policies.saved import load_policy
from bps.run import checkpoint as checkpoint_module
from bps.run import runner as runner_module
from bps.run.checkpoint import CHECKPOINT_FILE, FORMAT, load_checkpoint
from bps.run.records import read_metrics, write_config
from bps.run.runner import Runner, RunState
from bps.run.safe_pickle import ALLOWED, safe_load
from tests.run.tiny import runnable, strip_times, tiny_config


class Recorder(pickle.Unpickler):
    """Plain unpickling that notes every global a pickle names."""

    def __init__(self, data, seen):
        super().__init__(io.BytesIO(data))
        self.seen = seen

    def find_class(self, module, name):
        self.seen.add((module, name))
        return super().find_class(module, name)


@pytest.mark.parametrize("method", runnable(sorted(METHODS)))
def test_every_checkpoint_of_every_method_loads_through_the_allow_list(tmp_path, monkeypatch,
                                                                       method):
    written = []
    original = checkpoint_module.save_checkpoint

    def keep(folder, state):  # every checkpoint: the start, each iteration, the end
        original(folder, state)
        written.append((folder / CHECKPOINT_FILE).read_bytes())

    monkeypatch.setattr(runner_module, "save_checkpoint", keep)
    config = tiny_config(method, tmp_path / "r", episodes=30)
    Runner(config.replace(run=dataclasses.replace(config.run, checkpoint_every=1))).run()
    assert len(written) >= 3
    for data in written:
        seen = set()
        plain = Recorder(data, seen).load()
        assert seen <= ALLOWED | {("torch.storage", "_load_from_bytes")}, seen - ALLOWED
        assert_same(safe_load(io.BytesIO(data), "test"), plain)
    center = load_checkpoint(tmp_path / "r", RunState).method.center
    final, _ = load_policy(tmp_path / "r" / "final_policy.npz")
    for a, b in zip(layers(center), layers(final), strict=True):
        np.testing.assert_array_equal(a, b)


def layers(policy):
    """A deep actor's weight matrices, or a linear policy's θ."""
    return policy.weights if hasattr(policy, "weights") else (policy.theta,)


def assert_same(a, b, where="state", seen=None):
    """Structural equality of two unpickled states (arrays, tensors, generators, objects)."""
    seen = set() if seen is None else seen
    if (id(a), id(b)) in seen:
        return
    seen.add((id(a), id(b)))
    assert type(a) is type(b), where
    if isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=where)
    elif isinstance(a, torch.Tensor):
        assert torch.equal(a, b), where
    elif isinstance(a, np.random.Generator):
        assert a.bit_generator.state == b.bit_generator.state, where
    elif isinstance(a, torch.Generator):
        assert torch.equal(a.get_state(), b.get_state()), where
    elif isinstance(a, torch.optim.Optimizer):
        assert_same(a.state_dict(), b.state_dict(), where + ".state_dict()", seen)
    elif isinstance(a, dict):
        assert list(a) == list(b), where
        for k in a:
            assert_same(a[k], b[k], f"{where}[{k!r}]", seen)
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{i}]", seen)
    elif isinstance(a, float) and np.isnan(a):
        assert np.isnan(b), where
    elif isinstance(a, Method) and hasattr(a, "state_dict"):  # it pickles through it
        assert_same(a.state_dict(), b.state_dict(), where + ".state_dict()", seen)
    elif hasattr(a, "__dict__") and not isinstance(a, type):
        assert_same(vars(a), vars(b), where, seen)
    else:
        assert a == b, where


class WritesMarker:
    """A pickle that, loaded by plain pickle, creates a file via `os.system`-like calls."""

    def __init__(self, how, marker):
        self.how, self.marker = how, str(marker)

    def __reduce__(self):
        if self.how == "os.system":
            return os.system, (f"touch {self.marker}",)
        if self.how == "exec":
            return exec, (f"open({self.marker!r}, 'w').write('x')",)
        if self.how == "pathlib":
            import pathlib

            return pathlib.Path.write_text, (pathlib.Path(self.marker), "x")
        if self.how == "torch-storage":  # torch's own nested loader, fed a hostile pickle
            inner = pickle.dumps(WritesMarker("os.system", self.marker), protocol=2)
            return torch.storage._load_from_bytes, (inner,)
        raise AssertionError(self.how)


def write_payload(folder, payload):
    folder.mkdir(exist_ok=True)
    with (folder / CHECKPOINT_FILE).open("wb") as f:
        pickle.dump(payload, f, protocol=pickle.HIGHEST_PROTOCOL)


@pytest.mark.parametrize("how", ["os.system", "exec", "pathlib", "torch-storage"])
def test_a_malicious_checkpoint_is_refused_and_runs_nothing(tmp_path, how):
    marker = tmp_path / "pwned"
    write_payload(tmp_path / "r", {"format": FORMAT, "state": WritesMarker(how, marker)})
    with pytest.raises(UnsafeCheckpointError) as error:
        load_checkpoint(tmp_path / "r", RunState)
    assert not marker.exists()
    message = str(error.value)
    assert "refused" in message and "arbitrary code" in message and "corrupt" not in message
    assert "--trust-checkpoint" in message


def test_a_malicious_checkpoint_inside_a_real_run_folder_is_refused_by_the_cli(tmp_path, capsys):
    folder = tmp_path / "r"
    Runner(tiny_config("ars", folder, episodes=12)).run()
    marker = tmp_path / "pwned"
    write_payload(folder, {"format": FORMAT, "state": WritesMarker("os.system", marker)})
    assert main(["resume", str(folder), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "posix.system" in err and "refused" in err and "Traceback" not in err
    assert not marker.exists()


def test_dotted_names_and_persistent_ids_are_refused(tmp_path):
    # protocol 4 resolves "a.b" names attribute by attribute: `RunState.__init__.__globals__`…
    data = b"\x80\x04\x8c\x0ebps.run.runner\x94\x8c\rshutil.rmtree\x94\x93\x94."
    with pytest.raises(UnsafeCheckpointError, match="bps.run.runner.shutil.rmtree"):
        safe_load(io.BytesIO(data), "test")
    persistent = b"\x80\x02P0\n."  # PERSID "0"
    with pytest.raises(UnsafeCheckpointError, match="persistent"):
        safe_load(io.BytesIO(persistent), "test")


@pytest.mark.parametrize("payload,expected", [
    ([1, 2, 3], "not a BPS checkpoint"),
    ({"format": FORMAT, "state": {"episodes": 3}}, "not a BPS checkpoint"),
    ({"something": "else"}, "not a BPS checkpoint"),
    ({"format": FORMAT + 1, "state": None}, f"format {FORMAT + 1}"),
])
def test_a_valid_pickle_of_the_wrong_kind_gets_a_clear_error(tmp_path, payload, expected):
    write_payload(tmp_path / "r", payload)
    with pytest.raises(CheckpointError, match=expected) as error:
        load_checkpoint(tmp_path / "r", RunState)
    assert not isinstance(error.value, UnsafeCheckpointError)


@pytest.mark.parametrize("data", [b"", b"not a pickle", b"\x80\x05\x95\xff\xff"])
def test_damaged_checkpoints_say_so(tmp_path, data):
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / CHECKPOINT_FILE).write_bytes(data)
    with pytest.raises(CheckpointError, match="damaged"):
        load_checkpoint(tmp_path / "r", RunState)


def test_trust_checkpoint_loads_a_foreign_type_that_the_allow_list_refuses(tmp_path, capsys):
    """An old or hand-edited checkpoint of one's own: refused by default, loaded when trusted,
    and the run then ends as an uninterrupted one."""
    full = tmp_path / "full"
    Runner(tiny_config("ars", full, episodes=24)).run()
    folder = tmp_path / "r"
    runner = Runner(tiny_config("ars", folder, episodes=24))
    runner.state.times = {"time/simulation": Fraction(0)}  # names fractions.Fraction
    folder.mkdir()
    write_config(folder, runner.config)
    checkpoint_module.save_checkpoint(folder, runner.state)
    assert main(["resume", str(folder), "--no-progress"]) == 1
    assert "fractions.Fraction" in capsys.readouterr().err
    assert main(["resume", str(folder), "--no-progress", "--trust-checkpoint"]) == 0
    assert strip_times(read_metrics(folder)) == strip_times(read_metrics(full))


def test_a_sweep_over_a_received_folder_refuses_its_malicious_checkpoint(tmp_path):
    from bps.configure import config_from_options
    from bps.run.sweep import plan, sweep

    options = ["--episodes", "12", "--env.max-episode-steps", "30", "--eval-episodes", "1"]
    (run,) = plan(["ars"], ["inverted-pendulum"], 1, tmp_path / "sweep")
    config = config_from_options("ars", "inverted-pendulum", [
        *options, "--seed", "0", "--out", str(run.folder), "--workers", "1"])
    Runner(config).run()
    (run.folder / "final_policy.npz").unlink()  # unfinished: the sweep will resume it
    marker = tmp_path / "pwned"
    write_payload(run.folder, {"format": FORMAT, "state": WritesMarker("os.system", marker)})
    (outcome,) = sweep([run], options, parallel=1, retries=0, poll_seconds=0.2)
    assert outcome.status == "failed" and "UnsafeCheckpointError" in outcome.error
    assert "posix.system" in outcome.error and not marker.exists()
