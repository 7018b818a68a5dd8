"""--tensorboard: every metrics.jsonl scalar, read back from the event files, equals the record's."""

import dataclasses
import sys

import numpy as np
import pytest

from bps.errors import BPSError
from bps.run.records import read_metrics
from bps.run.runner import Runner
from bps.run.tensorboard import TENSORBOARD_DIR, tensorboard_log
from tests.run.tiny import tiny_config

event_accumulator = pytest.importorskip("tensorboard.backend.event_processing.event_accumulator")


def with_tensorboard(config):
    return config.replace(run=dataclasses.replace(config.run, tensorboard=True))


def read_events(folder):
    acc = event_accumulator.EventAccumulator(str(folder / TENSORBOARD_DIR),
                                             size_guidance={event_accumulator.SCALARS: 0})
    acc.Reload()
    return {tag: [(e.step, e.value) for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}


def expected_events(rows):
    """The scalars as TensorBoard stores them: float32, at the record's episode count."""
    tags = {}
    for r in rows:
        for key, value in r.items():
            tags.setdefault(key, []).append((r["episodes"], float(np.float32(value))))
    return tags


@pytest.mark.parametrize("method", ["mpd", "abs"])
def test_every_metric_is_a_tensorboard_scalar(tmp_path, method):
    Runner(with_tensorboard(tiny_config(method, tmp_path / "r", episodes=24))).run()
    rows = read_metrics(tmp_path / "r")
    assert len(rows) >= 3
    assert read_events(tmp_path / "r") == expected_events(rows)


def test_a_resumed_run_shows_each_iteration_once(tmp_path):
    """A crash after the last checkpoint: the resumed run plays those iterations again, and the
    events the crashed process wrote for them are purged."""
    config = with_tensorboard(tiny_config("mpd", tmp_path / "r", episodes=40))
    calls = [0]

    def crash_at_third(record):
        calls[0] += 1
        if calls[0] == 3:  # the checkpoint (every 2 iterations) holds 2 records
            raise RuntimeError("simulated crash")

    with pytest.raises(RuntimeError, match="simulated crash"):
        Runner(config, on_record=crash_at_third).run()
    assert len(read_metrics(tmp_path / "r")) == 3
    Runner(config, resume=True).run()
    rows = read_metrics(tmp_path / "r")
    assert len(rows) > 3
    assert read_events(tmp_path / "r") == expected_events(rows)


def test_a_missing_extra_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "torch.utils.tensorboard", None)
    with pytest.raises(BPSError, match=r"pip install -e '\.\[tensorboard\]'"):
        with tensorboard_log(tmp_path):
            pass


def test_a_sweep_passes_tensorboard_to_its_runs(tmp_path):
    from bps.run.sweep import execute, plan

    (run,) = plan(["ars"], ["inverted-pendulum"], 1, tmp_path)
    execute(run, ["--episodes", "12", "--env.max-episode-steps", "30", "--eval-episodes", "1",
                  "--tensorboard"])
    assert read_events(run.folder) == expected_events(read_metrics(run.folder))
