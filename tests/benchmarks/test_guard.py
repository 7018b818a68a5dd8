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


def test_plateau_counts_the_seeds_above_it_and_fisher_matches_the_hypergeometric_tail():
    # 8 of 15 against 2 of 15: the two-sided p of Fisher's test sums the hypergeometric
    # probabilities of every table with these margins that is no more likely than this one
    out = guard("--new-values", *[0.9] * 8, *[0.45] * 7, "--old-values", *[0.95] * 2, *[0.4] * 13,
                "--plateau", 0.6)
    assert "new: 8 of 15 seeds above 0.6" in out and "old: 2 of 15 seeds above 0.6" in out
    tables = stats.hypergeom(30, 10, 15)
    observed = tables.pmf(8)
    p = sum(tables.pmf(k) for k in range(11) if tables.pmf(k) <= observed * (1 + 1e-7))
    assert f"Fisher's exact p = {p:.2f}" in out
    assert 0.04 < p < 0.06  # the count differs; the means' t-test is printed beside it


def test_plateau_is_optional():
    assert "Fisher" not in guard("--new-values", 0.9, 0.5, "--old-values", 0.4, 0.5)


def test_permutation_p_is_twice_the_smaller_share_of_relabellings_as_extreme():
    from itertools import combinations

    import numpy as np

    new, old = [0.9, 0.5, 0.7, 0.8], [0.4, 0.5, 0.45]
    pooled = np.array(new + old)
    observed = np.mean(new) - np.mean(old)
    splits = [np.mean(pooled[list(c)]) - np.mean(np.delete(pooled, list(c)))
              for c in combinations(range(7), 4)]  # all 35: the exact test
    splits = np.array(splits)  # two-sided: twice the smaller one-sided share
    tol = 1e-12
    p = 2 * min(np.mean(splits >= observed - tol), np.mean(splits <= observed + tol))
    assert f"p = {p:.3f}" in guard("--new-values", *new, "--old-values", *old)
