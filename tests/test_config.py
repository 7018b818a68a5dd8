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
