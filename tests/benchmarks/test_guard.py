"""benchmarks/guard.py: a group's values are its finished folders' plus the ones given by hand."""

import json
import subprocess
import sys
from pathlib import Path

from scipy import stats

from bps.run.records import FINAL_POLICY

GUARD = Path(__file__).parents[2] / "benchmarks" / "guard.py"


def fake_run(folder: Path, objective: float, finished: bool = True) -> Path:
    folder.mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps({"config": {"run": {"episodes": 100}}}))
    rows = [{"iteration": i, "episodes": 10 * (i + 1), "best_objective": objective * i / 4,
             "best_return": 1.0, "critics/r2_aggregate": 0.1 * i} for i in range(5)]
    (folder / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    if finished:
        (folder / FINAL_POLICY).write_bytes(b"")
    return folder


def guard(*args) -> str:
    return subprocess.run([sys.executable, str(GUARD), *map(str, args)], check=True,
                          capture_output=True, text=True).stdout


def test_folders_and_values_make_one_group_and_unfinished_runs_are_left_out(tmp_path):
    runs = [fake_run(tmp_path / "a-s0", 0.9), fake_run(tmp_path / "a-s1", 0.5),
            fake_run(tmp_path / "a-s2", 0.1, finished=False)]
    out = guard("--new", *runs, "--new-values", 0.7, 0.8, "--old-values", 0.4, 0.5, 0.45)
    new, old = [0.9, 0.5, 0.7, 0.8], [0.4, 0.5, 0.45]
    t, p = stats.ttest_ind(new, old, equal_var=False)
    assert "new: 0.725 ± 0.085 (n = 4)" in out and "old: 0.450 ± 0.029 (n = 3)" in out
    assert f"Welch's t = {t:.2f}, p = {p:.2f}" in out
    assert "| a-s2 | 0.100 |" in out and "| no |" in out  # listed, not counted
    assert "| a-s0 | 0.900 | 1.0 | 50 / 100 | yes | 0.35 | – |" in out  # R² over iterations ≥ 3
