"""A run folder that names an option this BPS no longer has: read as if the option were absent
when it holds the option's default, and refused for `bps resume` / `bps rerun` (but still shown
and reported) when it holds another value."""

import dataclasses
import json
import shutil
import typing

import pytest

from bps.cli import main
from bps.config import Config
from bps.errors import ConfigError
from bps.removed_options import REMOVED, changed_removed_options
from bps.run.records import CONFIG_FILE, read_config, read_metrics
from bps.run.runner import Runner
from tests.run.tiny import strip_times, tiny_config


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    folder = tmp_path_factory.mktemp("abs") / "run"
    Runner(tiny_config("abs", folder, episodes=16)).run()
    return folder


def with_options(tmp_path, finished, name, values, bps=None):
    """A copy of the finished run whose config.json sets the removed `values`
    ({"section.field": value}), and says BPS `bps` made it."""
    folder = tmp_path / name
    shutil.copytree(finished, folder)
    payload = json.loads((folder / CONFIG_FILE).read_text())
    for key, value in values.items():
        section, field = key.split(".")
        payload["config"][section][field] = value
    if bps is not None:
        payload["versions"]["bps"] = bps
    (folder / CONFIG_FILE).write_text(json.dumps(payload))
    return folder


def test_every_removed_option_is_gone_from_its_section():
    hints = typing.get_type_hints(Config)
    for key in REMOVED:
        section, field = key.split(".")
        assert field not in {f.name for f in dataclasses.fields(hints[section])}, key


def test_a_removed_option_at_its_default_is_read_and_repeated_as_if_absent(tmp_path, finished,
                                                                           capsys):
    defaults = {key: option.default for key, option in REMOVED.items()}
    folder = with_options(tmp_path, finished, "run", defaults)
    assert changed_removed_options(json.loads((folder / CONFIG_FILE).read_text())["config"]) == {}
    assert read_config(folder, to_repeat=True) == read_config(finished)
    assert main(["show", str(folder)]) == 0
    assert main(["resume", str(folder), "--no-progress"]) == 0  # finished: nothing to play
    repeat = tmp_path / "repeat"
    assert main(["rerun", str(folder), "--out", str(repeat), "--no-progress"]) == 0
    assert strip_times(read_metrics(repeat)) == strip_times(read_metrics(finished))
    capsys.readouterr()


@pytest.mark.parametrize("values", [
    {"abs.reset_grace": 2},
    {"abs.td_samples_per_transition": 3.5},
    {"abs.reset_grace": 1, "abs.td_samples_per_transition": 2.0},
])
def test_a_removed_option_set_otherwise_is_shown_but_not_repeated(tmp_path, finished, capsys,
                                                                  values):
    folder = with_options(tmp_path, finished, "run", values, bps="0.1.7")
    assert read_config(folder) == read_config(finished)  # dropped: shown and reported
    assert main(["show", str(folder)]) == 0
    assert main(["report", str(folder), "--out", str(tmp_path / "report")]) == 0
    assert (tmp_path / "report" / "table.md").is_file()
    capsys.readouterr()
    with pytest.raises(ConfigError, match="cannot repeat that run"):
        read_config(folder, to_repeat=True)
    for argv in (["resume", str(folder), "--no-progress"],
                 ["rerun", str(folder), "--out", str(tmp_path / "repeat"), "--no-progress"],
                 ["run", "abs", "inverted-pendulum", "--out", str(folder), "--resume",
                  "--no-progress"]):
        assert main(argv) == 1
        err = capsys.readouterr().err
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
        for key, value in values.items():
            section, field = key.split(".")
            assert f"{key} (--{section}.{field.replace('_', '-')}) to {value!r}" in err
        assert "BPS 0.1.7 at commit" in err and "pip install bps==0.1.0" in err
    assert not (tmp_path / "repeat").exists()
