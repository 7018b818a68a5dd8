"""Variant files and the method list against the resolved configurations of bps 0.1.0, whose
registry built them in code: every one of its 31 methods is a registered method or a variant
file today, with the same options on every task (tests/methods/data/presets-0.1.0.json.gz)."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import pytest

from bps.config import to_jsonable
from bps.configure import make_config
from bps.errors import ConfigError
from bps.methods.registry import METHODS
from bps.removed_options import REMOVED
from bps.variants import load_variant

ROOT = Path(__file__).resolve().parents[2]
VARIANTS = ROOT / "benchmarks" / "variants"
OLD = json.loads(gzip.decompress((Path(__file__).parent / "data" / "presets-0.1.0.json.gz")
                                 .read_bytes()))["configs"]

TODAY: dict[str, tuple[str, str]] = {
    "abs-gated": ("abs", "bps"), "abs-softmax-reset": ("abs-paper", "bps"),
    "abs-paper": ("abs-paper", "paper"), "abs-cpu-v1": ("abs-paper", "paper"),
    "abs-paper-budget": ("abs-paper-budget", "paper"), "abs-released": ("abs-released", "paper"),
    "mpd-paper": ("mpd", "paper"), "gibo-paper": ("gibo", "paper"),
    "abs": (str(VARIANTS / "abs-critic-v11.toml"), "bps"),
    **{name: (name, "bps") for name in ("abs-single", "abs-average", "abs-softmax",
                                        "abs-average-reset", "mpd", "gibo", "ars",
                                        "ars-original")},
    **{p.stem: (str(p), "bps") for p in VARIANTS.glob("*.toml") if p.stem in OLD},
}
"""Each method of 0.1.0: what runs it today (a registered method or a variant file) and under
which protocol."""

CHANGED = {("run", "eval_candidates"), ("run", "eval_margin")}
"""The re-evaluation schedule, which changes no learning number, is today set by the protocol."""


def today(config: dict, section: str, name: str) -> object:
    """A field of a configuration today; a removed option reads as its default, which is what
    this BPS does."""
    removed = REMOVED.get(f"{section}.{name}")
    if name not in config[section] and removed is not None:
        return removed.default
    return config[section].get(name, "absent")


def test_every_old_method_is_a_method_or_a_variant_file_today():
    assert sorted(OLD) == sorted(TODAY)
    assert len(METHODS) <= 15


@pytest.mark.parametrize("old", sorted(OLD))
def test_the_same_options_as_before_on_every_task(old):
    method, protocol = TODAY[old]
    for task, sections in OLD[old].items():
        if old in ("abs", "abs-critic-v11") and task == "InvertedPendulum-v5":
            continue  # 0.1.0 keyed this override by Gymnasium id; variant files key it by preset
        new = to_jsonable(make_config(method, task, protocol))
        diffs = [(s, f) for s, fields in sections.items() for f, v in fields.items()
                 if (s, f) not in CHANGED and today(new, s, f) != v]
        assert not diffs, f"{old} on {task}: {diffs}"


def test_the_gymnasium_id_of_a_preset_gets_no_preset_override():
    ip = make_config(str(VARIANTS / "abs-critic-v11.toml"), "inverted-pendulum")
    gym_id = make_config(str(VARIANTS / "abs-critic-v11.toml"), "InvertedPendulum-v5")
    assert ip.abs.gated_offset == "none" and gym_id.abs.gated_offset == "fitted"
    assert ip.variant == "abs-critic-v11" and ip.label == "abs-critic-v11" and ip.method == "abs-paper"


def test_the_paper_protocol_sets_the_gp_fits_and_the_reevaluation():
    paper, bps = make_config("mpd", "hopper", "paper"), make_config("mpd", "hopper")
    assert (paper.bo.gp_restarts, paper.bo.gp_warm_start, paper.run.eval_candidates) == \
        (32, False, "all")
    assert (bps.bo.gp_restarts, bps.bo.gp_warm_start) == (8, True)


@pytest.mark.parametrize("text, expected", [
    ('method = "nope"', "registered method"),
    ('method = "abs"\ncolour = 1', "unknown key"),
    ('method = "abs"\n[abs]\nwidth = 3', "has no option 'width'"),
    ('method = "abs"\n[abs]\naggregation = "best"', "must be one of"),
    ('method = "abs"\n[abs]\ncritics = "five"', "must be a int"),
    ('method = "abs"\n[abs]\ncritics = 2.5', "must be a int"),
    ('method = "abs"\n[bo]\nlengthscale_bounds = [1]', "array of 2"),
    ('method = "abs"\n[tasks.moon.abs]\ncritics = 2', "names no task preset"),
    ('method = "abs"\nprotocol = "fast"', "protocol"),
    ('method = "abs"\n[run]\nseed = 3', "seed and out"),
    ('method = [', "Cannot read"),
])
def test_a_bad_variant_file_names_the_problem(tmp_path, text, expected):
    path = tmp_path / "v.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=expected):
        load_variant(path)


def test_a_missing_variant_file_says_what_was_expected(tmp_path):
    with pytest.raises(ConfigError, match="No variant file"):
        make_config(str(tmp_path / "absent.toml"), "hopper")


@pytest.mark.parametrize("path", sorted(VARIANTS.glob("*.toml")), ids=lambda p: p.stem)
def test_every_variant_file_builds_a_valid_configuration_on_every_task(path):
    from bps.methods.registry import get_method
    from bps.presets import TASKS

    for task in TASKS:
        config = make_config(str(path), task)
        assert config.variant == path.stem
        get_method(config.method).validate(config)
