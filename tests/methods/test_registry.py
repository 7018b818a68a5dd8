"""The registry: traits, not names, decide validation and the report; the layers do not import
upwards."""

import ast
import dataclasses
from pathlib import Path

import pytest

import bps
from bps.config import PolicyConfig
from bps.configure import make_config
from bps.errors import ConfigError
from bps.methods.registry import LOCAL_BO, METHODS, MethodSpec, get_method
from bps.report.curves import RunData
from bps.report.figures import plot_ablation, plot_r_squared


def with_budget(config, episodes):
    return config.replace(run=dataclasses.replace(config.run, episodes=episodes))


@pytest.mark.parametrize("name", sorted(METHODS))
def test_the_budget_must_hold_the_initial_design_exactly_when_the_method_has_one(name):
    spec = get_method(name)
    config = make_config(name, "inverted-pendulum")
    design = config.bo.center_rollouts + config.bo.window - 1  # 2 + 21 − 1
    spec.validate(with_budget(config, design))
    if spec.has_initial_design:
        with pytest.raises(ConfigError, match=f"run.episodes={design - 1} is below the initial design"):
            spec.validate(with_budget(config, design - 1))
    else:
        spec.validate(with_budget(config, 1))


@pytest.mark.parametrize("name", sorted(METHODS))
def test_a_clipped_policy_is_refused_exactly_where_critics_need_a_gradient(name):
    spec = get_method(name)
    config = make_config(name, "inverted-pendulum").replace(policy=PolicyConfig(squash="clip"))
    if spec.needs_differentiable_squash:
        with pytest.raises(ConfigError, match="needs policy.squash=tanh"):
            spec.validate(config)
    else:
        spec.validate(config)


@pytest.mark.parametrize("name", sorted(METHODS))
def test_a_hidden_layer_is_refused_exactly_where_the_method_trains_its_own_networks(name):
    spec = get_method(name)
    config = make_config(name, "inverted-pendulum").replace(policy=PolicyConfig(hidden=8))
    if spec.reference:  # sac, td3
        with pytest.raises(ConfigError, match=f"{name} trains its own actor network .* takes no "
                           "policy.hidden \\(got 8\\); drop --policy.hidden"):
            spec.validate(config)
    else:
        assert spec.validate(config).policy.hidden == 8
    with pytest.raises(ConfigError, match="policy.hidden \\(--policy.hidden\\) must be ≥ 0, got -1"):
        spec.validate(config.replace(policy=PolicyConfig(hidden=-1)))


def test_a_method_registered_in_one_place_is_validated_and_reported(monkeypatch):
    abs_spec = get_method("abs")
    toys = {"toy-bo": MethodSpec(name="toy-bo", summary="a toy", factory=abs_spec.factory,
                                 requires=LOCAL_BO),
            "toy-arm": dataclasses.replace(abs_spec, name="toy-arm", ablation_of="abs")}
    monkeypatch.setitem(METHODS, "toy-bo", toys["toy-bo"])
    monkeypatch.setitem(METHODS, "toy-arm", toys["toy-arm"])
    with pytest.raises(ConfigError, match="initial design of toy-bo"):
        get_method("toy-bo").validate(make_config("toy-bo", "inverted-pendulum", episodes=5))
    assert make_config("toy-arm", "swimmer").abs == make_config("abs", "swimmer").abs

    def run(method, task, critics=True):
        rows = [{"episodes": e, "best_objective": e / 100, **({"critics/r2_aggregate": 0.5,
                 "critics/test_r2": 0.1} if critics else {})} for e in (10, 20)]
        return RunData(Path("."), method, task, 0, 20, rows, True)

    runs = [run("abs", "swimmer"), run("toy-arm", "swimmer"), run("toy-bo", "swimmer")]
    drawn = []
    monkeypatch.setattr("bps.report.figures.plot_learning_curves",
                        lambda arms, out, keys: drawn.append(sorted(r.method for r in arms)) or out)
    plot_ablation(runs, Path("ablation.png"))
    assert drawn == [["abs", "toy-arm"]]  # the arm beside what it ablates; toy-bo is no arm
    monkeypatch.setattr("bps.report.figures.save_figure", lambda fig, out: out)
    # the R² panels come from what a run logged, whatever its method
    assert plot_r_squared([run("toy-bo", "swimmer", critics=False)], Path("r2.png")) is None
    assert plot_r_squared([run("toy-arm", "swimmer")], Path("r2.png")) is not None


def imported_modules(path):
    """Every module a source file imports, at the top or inside a function."""
    tree = ast.parse(Path(path).read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


@pytest.mark.parametrize("module,above", [
    ("config", ("bps.presets", "bps.methods", "bps.configure")),
    ("presets", ("bps.methods", "bps.configure", "bps.run", "bps.report")),
])
def test_lower_layers_do_not_import_higher_ones(module, above):
    path = Path(bps.__file__).parent / f"{module}.py"
    assert not {m for m in imported_modules(path) if m.startswith(above)}


@pytest.mark.parametrize("method", [name for name, spec in METHODS.items() if spec.reference])
def test_a_reference_without_its_extra_says_how_to_install_it_and_leaves_no_folder(
        tmp_path, capsys, monkeypatch, method):
    import sys

    from bps.cli import main

    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # `import` raises ImportError
    out = tmp_path / "x"
    assert main(["run", method, "inverted-pendulum", "--episodes", "5", "--out", str(out),
                 "--no-progress"]) == 1
    assert "pip install -e '.[deeprl]'" in capsys.readouterr().err
    assert not out.exists()
