"""config.json is read as the command line reads options: every value is checked against its
type and range, and keyword arguments that name files need the same trust as an entry point."""

import json
import shutil

import pytest

from bps.cli import main
from bps.envs.make import names_a_file
from bps.errors import CheckpointError, UntrustedEntryPointError
from bps.run.load import load_run
from bps.run.records import CONFIG_FILE, read_config
from bps.run.runner import Runner
from tests.run.tiny import tiny_config


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ars") / "run"
    Runner(tiny_config("ars", folder, episodes=24)).run()
    return folder


def edited_copy(tmp_path, finished, section, key, value):
    folder = tmp_path / "run"
    shutil.copytree(finished, folder)
    payload = json.loads((folder / CONFIG_FILE).read_text())
    payload["config"][section][key] = value
    (folder / CONFIG_FILE).write_text(json.dumps(payload))
    return folder


@pytest.mark.parametrize("section,key,value,expected", [
    ("env", "gamma", 5, r"env.gamma \(--env.gamma\) must be in \(0, 1\], got 5"),
    ("run", "episodes", "abc", r"run.episodes \(--episodes\) must be a number \(int\), got 'abc'"),
    ("run", "episodes", 10**30, r"run.episodes \(--episodes\) must be a whole number of at most "
                                r"9223372036854775807 in size, got 10{30}"),
    ("run", "episodes", 2.5, r"run.episodes \(--episodes\) must be a whole number, got 2.5"),
    ("bo", "queries", True, r"bo.queries \(--bo.queries\) must be a number \(int\), got True"),
    ("env", "normalize_observations", "yes", "env.normalize_observations .* must be true or "
                                             "false"),
    ("bo", "lengthscale_bounds", [0.1], r"bo.lengthscale_bounds .* must be 2 numbers"),
])
def test_a_value_out_of_its_range_is_refused_with_the_field_named(tmp_path, finished, capsys,
                                                                   section, key, value, expected):
    if value == 10**30:
        expected = expected.replace("10{30}", "1" + "0" * 30)
    folder = edited_copy(tmp_path, finished, section, key, value)
    with pytest.raises(CheckpointError, match=expected):
        read_config(folder)
    for argv in (["show", str(folder)], ["resume", str(folder), "--no-progress"]):
        assert main(argv) == 1
        err = capsys.readouterr().err
        assert f"{section}.{key}" in err and "Traceback" not in err


def test_the_command_line_refuses_the_same_values(capsys):
    assert main(["run", "ars", "inverted-pendulum", "--episodes", str(10**30)]) == 1
    assert "run.episodes (--episodes) must be a whole number of at most" in capsys.readouterr().err
    assert main(["run", "ars", "inverted-pendulum", "--env.gamma", "5"]) == 1
    assert "env.gamma (--env.gamma) must be in (0, 1], got 5" in capsys.readouterr().err


@pytest.mark.parametrize("key,value,names", [
    ("xml_file", "walker.xml", True), ("model_path", 3, True), ("asset_dir", "x", True),
    ("frame_skip", 4, False), ("include_cfrc_ext_in_observation", False, False),
    ("terrain", "../../etc/passwd", True), ("mesh", "/opt/m.stl", True), ("mode", "~x", True),
    ("skin", "model.urdf", True), ("render_mode", "rgb_array", False), ("name", "a.b.c", True),
])
def test_keyword_arguments_that_name_files(key, value, names):
    assert names_a_file(key, value) is names


def test_keyword_arguments_that_name_files_need_the_trust_flag(tmp_path, finished, capsys):
    folder = edited_copy(tmp_path, finished, "env", "env_kwargs", {"xml_file": "/tmp/model.xml"})
    with pytest.raises(UntrustedEntryPointError, match=r"keyword arguments that name files "
                                                       r"\(xml_file='/tmp/model.xml'\)"):
        load_run(folder)
    run = load_run(folder, trust_env_entry_point=True)  # trusted: the policy loads
    assert run.env.env_kwargs == {"xml_file": "/tmp/model.xml"}
    for argv in (["resume", str(folder), "--no-progress"],
                 ["evaluate", str(folder), "--episodes", "1"]):
        assert main(argv) == 1
        err = capsys.readouterr().err
        assert "name files" in err and "--trust-env-entry-point" in err and "Traceback" not in err
    plain = edited_copy(tmp_path / "b", finished, "env", "env_kwargs", {"frame_skip": 2})
    assert load_run(plain).env.env_kwargs == {"frame_skip": 2}


def test_a_choice_of_another_version_is_read_but_not_run(tmp_path, finished, capsys):
    """0.1.0's runs name --eval-candidates promising, which this version does not have: reports
    still read them, and a resumed run is refused with the field named."""
    folder = edited_copy(tmp_path, finished, "run", "eval_candidates", "promising")
    assert read_config(folder).run.eval_candidates == "promising"
    assert main(["show", str(folder)]) == 0
    capsys.readouterr()
    assert main(["resume", str(folder), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "run.eval_candidates (--eval-candidates) must be one of 'screened'" in err
    numbers = edited_copy(tmp_path / "b", finished, "run", "eval_candidates", 3)
    with pytest.raises(CheckpointError, match="run.eval_candidates .* must be one of"):
        read_config(numbers)
