"""docs/: every metrics key a run writes is explained, every link resolves inside the repo, and
the README's Python example runs as a script."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from bps.run.records import read_metrics
from bps.run.runner import Runner
from tests.run.tiny import runnable, tiny_config

ROOT = Path(__file__).resolve().parents[2]


def documented_keys():
    text = (ROOT / "docs" / "run-folder.md").read_text()
    return set(re.findall(r"`([a-z_0-9]+(?:/[a-zA-Z_0-9]+)?)`", text))


@pytest.mark.parametrize("method", runnable(["mpd", "gibo", "abs", "ars", "cma-es", "sac", "td3"]))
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


def readme_example():
    """The README's Python example, with a budget of 30 episodes on 2 worker processes."""
    text = (ROOT / "README.md").read_text()
    source = re.search(r"From Python:\n\n```python\n(.*?)```", text, re.S).group(1)
    assert source.count("episodes=1000") == 1
    return source.replace("episodes=1000", "episodes=30, workers=2")


def run_script(folder, source):
    (folder / "example.py").write_text(source)
    return subprocess.run([sys.executable, "example.py"], cwd=folder, capture_output=True,
                          text=True, timeout=600, env={**os.environ, "PYTHONPATH": str(ROOT / "src")})


def test_the_readme_python_example_runs_as_a_script(tmp_path):
    result = run_script(tmp_path, readme_example())
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "runs" / "mpd-inverted-pendulum-s0" / "best_policy.npz").exists()


def test_the_readme_python_example_without_its_guard_says_how_to_fix_it(tmp_path):
    guarded = readme_example().splitlines()
    guard = guarded.index(next(line for line in guarded if line.startswith("if __name__")))
    unguarded = [*guarded[:guard], *(line.removeprefix("    ") for line in guarded[guard + 1:])]
    result = run_script(tmp_path, "\n".join(unguarded) + "\n")
    assert result.returncode == 1
    [line] = result.stderr.splitlines()
    assert "example.py starts BPS's worker processes at its top level" in line
    assert 'Put the script\'s code under `if __name__ == "__main__":`' in line
    assert not (tmp_path / "runs").exists()
