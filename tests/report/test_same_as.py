"""bps report --same-as OLD=NEW: runs of OLD reported as NEW only where they are NEW."""

import dataclasses
import json
import shutil

import pytest

from bps.cli import main
from bps.config import differences
from bps.configure import make_config
from bps.errors import BPSError
from bps.report import make_report
from bps.report.same_as import UNCOMPARED, parse_same_as
from bps.run.records import write_config


def as_run(finished_run, folder, config, seed):
    """A copy of a finished run's files whose config.json is `config` at `seed`."""
    shutil.copytree(finished_run, folder)
    write_config(folder, config.replace(run=dataclasses.replace(
        config.run, seed=seed, episodes=24, out=folder, workers=2, checkpoint_every=7)))
    return folder


@pytest.fixture
def v6_with_take_back(finished_run, tmp_path):
    """Two runs made as abs-critic-v6 --bo.take-back 2 (that is abs-critic-v8) and one of v8."""
    v6 = make_config("abs-critic-v6", "swimmer")
    v6 = v6.replace(bo=dataclasses.replace(v6.bo, take_back=2.0))
    for seed in (0, 2):
        as_run(finished_run, tmp_path / "old" / f"v6-s{seed}", v6, seed)
    as_run(finished_run, tmp_path / "new" / "v8-s1", make_config("abs-critic-v8", "swimmer"), 1)
    return tmp_path


def table_rows(out):
    return [line.split(" | ")[:4] for line in (out / "table.md").read_text().splitlines()[2:]]


def test_runs_that_are_the_new_method_are_reported_under_its_name(v6_with_take_back):
    folders = [v6_with_take_back / "old", v6_with_take_back / "new"]
    plain = v6_with_take_back / "plain"
    make_report(folders, plain)
    assert sorted(r[0] for r in table_rows(plain)) == ["| abs-critic-v6", "| abs-critic-v8"]
    merged = v6_with_take_back / "merged"
    make_report(folders, merged, same_as={"abs-critic-v6": "abs-critic-v8"})
    assert table_rows(merged) == [["| abs-critic-v8", "swimmer", "24", "3"]]
    assert main(["report", *map(str, folders), "--out", str(v6_with_take_back / "cli"),
                 "--same-as", "abs-critic-v6=abs-critic-v8"]) == 0
    assert table_rows(v6_with_take_back / "cli") == table_rows(merged)


def test_a_run_that_differs_is_refused_with_the_fields_that_differ(finished_run, tmp_path, capsys):
    as_run(finished_run, tmp_path / "runs" / "v6-s0", make_config("abs-critic-v6", "swimmer"), 0)
    with pytest.raises(BPSError, match=r"bo\.take_back: 0\.0 vs 2\.0") as e:
        make_report([tmp_path / "runs"], tmp_path / "out", same_as={"abs-critic-v6": "abs-critic-v8"})
    assert "v6-s0" in str(e.value) and not (tmp_path / "out" / "table.md").exists()
    args = ["report", str(tmp_path / "runs"), "--out", str(tmp_path / "cli")]
    for bad, expected in [("abs-critic-v6=abs-critic-v8", "bo.take_back"),
                          ("abs-critic-v6", "OLD=NEW"), ("=abs", "OLD=NEW"),
                          ("mpd=abs", "no run of 'mpd'"),
                          ("abs-critic-v6=nonsense", "Unknown method 'nonsense'")]:
        assert main([*args, "--same-as", bad]) == 1
        err = capsys.readouterr().err
        assert expected in err and "Traceback" not in err, (bad, err)


def test_differences_leave_out_the_name_seed_budget_folder_and_workers_only():
    v8 = make_config("abs-critic-v8", "hopper")
    moved = v8.replace(method="abs-critic-v6", run=dataclasses.replace(
        v8.run, seed=4, episodes=9, out=None, workers=3, checkpoint_every=1, tensorboard=True))
    assert differences(moved, v8, ignore=UNCOMPARED) == []
    assert differences(moved, v8)[0] == "method: 'abs-critic-v6' vs 'abs-critic-v8'"
    for section, field, value in [("run", "eval_candidates", "promising"), ("abs", "tau", 0.5),
                                  ("env", "gamma", 0.5), ("bo", "queries", 3)]:
        changed = v8.replace(**{section: dataclasses.replace(getattr(v8, section), **{field: value})})
        assert differences(changed, v8, ignore=UNCOMPARED) == [
            f"{section}.{field}: {value!r} vs {getattr(getattr(v8, section), field)!r}"]


def test_same_as_pairs_are_parsed_and_contradictions_refused():
    assert parse_same_as(["a=b", "c=d", "a=b"]) == {"a": "b", "c": "d"}
    with pytest.raises(BPSError, match="twice"):
        parse_same_as(["a=b", "a=c"])
    for bad in ["a", "a=", "=b", "a=b=c"]:
        with pytest.raises(BPSError, match="OLD=NEW"):
            parse_same_as([bad])


def test_the_flag_repeats_and_takes_one_pair_each_time(v6_with_take_back, capsys):
    root = v6_with_take_back
    as_run(root / "new" / "v8-s1", root / "gated" / "g-s3", make_config("abs-gated", "swimmer"), 3)
    folders = [str(root / "old"), str(root / "new"), str(root / "gated")]
    out = root / "two-flags"
    assert main(["report", *folders, "--same-as", "abs-critic-v6=abs-critic-v8",
                 "--same-as", "abs-gated=abs-gated", "--out", str(out)]) == 0
    assert sorted(r[0] for r in table_rows(out)) == ["| abs-critic-v8", "| abs-gated"]
    assert [r[3] for r in sorted(table_rows(out))] == ["3", "1"]  # the first flag was kept
    capsys.readouterr()
    with pytest.raises(SystemExit):  # a folder after the flag is not read as a second pair
        main(["report", folders[0], "--same-as", "abs-critic-v6=abs-critic-v8", folders[1],
              "--out", str(root / "late")])
    assert "Unrecognized" in capsys.readouterr().err  # tyro names the stray folder
    assert not (root / "late").exists()


def test_a_seed_that_renaming_would_count_twice_is_refused(finished_run, tmp_path):
    v6 = make_config("abs-critic-v6", "swimmer")
    as_run(finished_run, tmp_path / "runs" / "v6-s1",
           v6.replace(bo=dataclasses.replace(v6.bo, take_back=2.0)), 1)
    as_run(finished_run, tmp_path / "runs" / "v8-s1", make_config("abs-critic-v8", "swimmer"), 1)
    with pytest.raises(BPSError, match="two runs of seed 1 on swimmer") as e:
        make_report([tmp_path / "runs"], tmp_path / "out", same_as={"abs-critic-v6": "abs-critic-v8"})
    assert "v6-s1" in str(e.value) and "v8-s1" in str(e.value)


def test_a_task_that_no_longer_resolves_is_named_with_its_folder(finished_run, tmp_path):
    folder = as_run(finished_run, tmp_path / "runs" / "old", make_config("abs-gated", "swimmer"), 0)
    config = json.loads((folder / "config.json").read_text())
    config["config"]["task"] = "swimmer-of-2019"
    (folder / "config.json").write_text(json.dumps(config))
    with pytest.raises(BPSError, match="Unknown task 'swimmer-of-2019'") as e:
        make_report([tmp_path / "runs"], tmp_path / "out", same_as={"abs-gated": "abs"})
    assert str(folder) in str(e.value) and "--same-as abs-gated=abs" in str(e.value)


def test_no_runs_at_all_is_still_said_so_with_same_as(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(BPSError, match="No run folders under"):
        make_report([tmp_path / "empty"], tmp_path / "out", same_as={"a": "b"})
