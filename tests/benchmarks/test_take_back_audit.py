"""benchmarks/take_back_audit.py: falls, take-backs, rechecks and what the limit let through."""

from tests.benchmarks import script

take_back_audit = script("take_back_audit")


def test_falls_are_sorted_into_given_up_let_through_and_reversed():
    def row(i, objective, fall=None, taken=None, rechecked=None):
        r = {"iteration": i, "center_objective": objective}
        if fall is not None:
            r.update({"center/fall": fall, "center/taken_back": taken})
        if rechecked is not None:
            r["center/fall_rechecked"] = rechecked
        return r

    rows = [row(0, 0.30),                       # the first center: not judged
            row(1, 0.40, -1.0, 0.0),            # rose: kept
            row(2, 0.40, 5.0, 1.0),             # fell: given up
            row(3, 0.05, 9.0, 0.0),             # fell right after: let through by the limit
            row(4, 0.10, 1.5, 0.0),             # a small fall, within κ = 2
            row(5, 0.12, 4.0, 0.0, 1.0),        # fell against the old bar, not the new one
            row(6, 0.12, 4.0, 1.0, 3.0)]        # fell against both: given up
    a = take_back_audit.audit(rows, kappa=2.0)
    assert (a.judged, a.fell, a.given_up, a.reversed) == (6, 4, 2, 1)
    assert a.let_through == [(3, 0.40, 0.05)]
    text = take_back_audit.report("run", a)
    assert "let through 1 (largest drops: it 3: 0.400→0.050)" in text
    assert take_back_audit.report("run", take_back_audit.audit(rows[:2], 2.0)).endswith("none)")


def test_a_run_folder_is_audited_by_its_own_kappa_and_one_without_a_take_back_says_so(
        tmp_path, capsys, checkpoint):
    import json
    import shutil

    take_back_audit.main([str(checkpoint.parent)])  # the default `abs` takes back at κ = 2
    assert capsys.readouterr().out.startswith(f"{checkpoint.parent.name}: judged ")
    off = tmp_path / "off"
    shutil.copytree(checkpoint.parent, off)
    config = json.loads((off / "config.json").read_text())
    config["config"]["bo"]["take_back"] = 0.0
    (off / "config.json").write_text(json.dumps(config))
    take_back_audit.main([str(off)])
    assert "no take-back" in capsys.readouterr().out
