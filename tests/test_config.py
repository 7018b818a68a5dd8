"""Configuration details that the command-line tests do not reach."""

import pickle

from bps.config import Config, PolicyConfig
from bps.configure import make_config


def test_a_checkpoint_from_before_a_section_existed_gets_its_defaults():
    config = make_config("ars", "swimmer", seed=3)
    old = pickle.loads(pickle.dumps(config))
    del old.__dict__["policy"]  # as pickled by a version without the policy section
    restored = pickle.loads(pickle.dumps(old))
    assert restored.policy == PolicyConfig() and restored.run.seed == 3
    assert isinstance(restored, Config) and restored == config


def test_a_checkpoint_from_before_a_new_option_unpickles_with_its_default():
    """Pickles store a frozen section's fields by name; fields added since get their defaults."""
    import dataclasses

    from bps.config import ABSConfig, BOConfig, EnvConfig, RunConfig

    for section in (EnvConfig(gamma=0.9), BOConfig(queries=3), ABSConfig(critics=2),
                    RunConfig(seed=4)):
        newest = dataclasses.fields(section)[-1].name
        blob = pickle.dumps(section)
        old = pickle.loads(blob)
        del old.__dict__[newest]  # as if written before the field existed
        restored = pickle.loads(pickle.dumps(old))
        assert getattr(restored, newest) == getattr(type(section)(), newest)
        assert restored == section


def test_the_task_table_names_its_measurement_and_options_override_it():
    from bps.configure import make_config

    assert make_config("mpd", "ant").run.eval_candidates == "centers"
    assert make_config("abs", "hopper").run.eval_candidates == "screened"
    assert make_config("mpd", "ant", protocol="paper").run.eval_candidates == "all"
    assert make_config("ars", "ant", eval_candidates="screened").run.eval_candidates == "screened"
