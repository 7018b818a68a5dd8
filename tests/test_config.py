"""Configuration details that the command-line tests do not reach."""

import dataclasses

from bps.config import differences
from bps.configure import make_config


def test_differences_name_each_differing_field_apart_from_those_ignored():
    a = make_config("abs", "swimmer", seed=3)
    b = a.replace(method="mpd", bo=dataclasses.replace(a.bo, queries=3),
                  run=dataclasses.replace(a.run, episodes=7))
    assert differences(a, a) == []
    assert differences(a, b) == ["method: 'abs' vs 'mpd'", f"bo.queries: {a.bo.queries} vs 3",
                                 f"run.episodes: {a.run.episodes} vs 7"]
    assert differences(a, b, ignore=("method", "run.episodes")) == [
        f"bo.queries: {a.bo.queries} vs 3"]


def test_the_task_table_names_its_measurement_and_options_override_it():
    from bps.configure import make_config

    assert make_config("mpd", "ant").run.eval_candidates == "centers"
    assert make_config("abs", "walker2d").run.eval_candidates == "screened"
    assert make_config("abs", "hopper").run.eval_candidates == "centers"
    assert make_config("mpd", "ant", protocol="paper").run.eval_candidates == "all"
    assert make_config("ars", "ant", eval_candidates="screened").run.eval_candidates == "screened"
