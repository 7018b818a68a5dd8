"""`bps run METHOD TASK --help` lists the sections METHOD reads; parsing still takes every option."""

import dataclasses
import logging
import re

import pytest

from bps.cli import main
from bps.config import Config
from bps.methods.registry import METHODS
from bps.options import sections_used


def full_help(capsys):
    """The help of every section, as tyro draws it for Config itself."""
    import tyro

    with pytest.raises(SystemExit):
        tyro.cli(Config, args=["--help"])
    return capsys.readouterr().out


def help_of(capsys, method):
    with pytest.raises(SystemExit) as exit_:
        main(["run", method, "hopper", "--help"])
    assert exit_.value.code == 0
    return capsys.readouterr().out


WALK = {("bo", "mpd-step"), ("bo", "mpd-probability"), ("bo", "mpd-max-steps")}


@pytest.mark.parametrize("method,shown,unread", [
    ("mpd", {"env", "policy", "bo"}, {("bo", "gibo-lr")}),
    ("gibo", {"env", "policy", "bo"}, WALK),
    ("ars", {"env", "policy", "ars"}, set()),
    ("ars-original", {"env", "policy", "ars"}, set()),
    ("cma-es", {"env", "policy", "cma"}, set()),
    ("abs", {"env", "policy", "bo", "abs"}, WALK | {("bo", "gibo-lr")}),
    ("abs-single", {"env", "policy", "bo", "abs"}, WALK | {("bo", "gibo-lr")})])
def test_help_shows_only_what_the_method_reads(capsys, method, shown, unread):
    text = help_of(capsys, method)
    options = set(re.findall(r"--(\w+)\.([\w-]+)", text))
    assert {section for section, _ in options} == shown
    every = set(re.findall(r"--(\w+)\.([\w-]+)", full_help(capsys)))
    assert options == {(s, o) for s, o in every if s in shown} - unread
    assert "--episodes" in text and "--resume" in text and "--tensorboard" in text
    assert "ALGORITHM" not in text  # the spec is not part of the package
    assert "Policies tried per iteration" in text or "bo" not in shown  # help texts kept
    assert "(default: 5000)" in text  # the budget of the hopper preset is the default shown


def test_every_registered_method_has_a_family():
    every = {f.name for f in dataclasses.fields(Config)} - {"method", "task", "run"}
    for spec in METHODS.values():
        used = set(sections_used(spec.factory())) - {"run"}
        assert used < every, spec.name  # some section is left out of each method's help


def test_options_of_a_section_the_method_does_not_read_still_parse_with_a_warning(
        capsys, caplog, tmp_path):
    with caplog.at_level(logging.WARNING):
        main(["run", "mpd", "inverted-pendulum", "--abs.hidden", "8", "--episodes", "0",
              "--out", str(tmp_path / "x")])
    assert "mpd does not read the abs section" in caplog.text
    assert "run.episodes (--episodes) must be" in capsys.readouterr().err  # parsed, then validated
