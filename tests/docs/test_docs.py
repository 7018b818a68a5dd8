"""docs/: every metrics key a run writes is explained, and every link resolves inside the repo."""

import re
from pathlib import Path

import pytest

from bps.run.records import read_metrics
from bps.run.runner import Runner
from tests.run.tiny import tiny_config

ROOT = Path(__file__).resolve().parents[2]


def documented_keys():
    text = (ROOT / "docs" / "run-folder.md").read_text()
    return set(re.findall(r"`([a-z_0-9]+(?:/[a-zA-Z_0-9]+)?)`", text))


@pytest.mark.parametrize("method", ["mpd", "gibo", "abs", "ars", "cma-es"])
def test_every_metrics_key_is_documented(tmp_path, method):
    Runner(tiny_config(method, tmp_path / "r", episodes=24)).run()
    written = {key for row in read_metrics(tmp_path / "r") for key in row}
    per_critic = {re.sub(r"_\d+$", "_K", k) for k in written}  # critics/r2_0 → critics/r2_K
    assert per_critic - documented_keys() == set()


def test_links_resolve_and_nothing_points_outside_the_repository():
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        text = page.read_text()
        assert "../shared" not in text and "ALGORITHM.md" not in text, page
        for target in re.findall(r"\]\(([^)#]+)\)", text):
            if not target.startswith("http"):
                assert (page.parent / target).exists(), f"{page.name} links to {target}"
