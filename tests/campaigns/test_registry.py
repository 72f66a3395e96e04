"""The model registry: models found by name, their settings checked, a model added by one
file and one registration (the footnote's saddle-node variant) running through every
command that takes a model, and a model registered for one test treated by its hooks and
its measurements, not by its name."""

import dataclasses
import json

import pytest

from stickslip.analysis import load_run
from stickslip.campaigns import registry
from stickslip.campaigns.scenes import Scene, asks_md, choose, read_scene
from stickslip.cli import main
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.core.sweeptable import read_table
from stickslip.core.validation import ParameterError


def test_models_are_found_by_name_and_by_what_they_answer():
    assert set(registry.names()) >= {"reduced", "pde", "sliding", "md", "pde-saddle-node"}
    assert registry.names(registry.GRAINS) == ("md",)
    assert "sliding" not in registry.names(time_run=True)
    assert "pde-saddle-node" in registry.names(registry.STICK_SLIP, time_run=True)
    with pytest.raises(ParameterError, match="model = 'lattice' is not one of reduced, pde"):
        registry.get("lattice")


def test_settings_take_the_defaults_and_refuse_what_the_model_lacks():
    pde = registry.get("pde")
    assert pde.settings({"dy": 0.2}) == {
        "rtol": None,
        "dt": None,
        "dy": 0.2,
        "profile_interval": 0.5,
    }
    with pytest.raises(ParameterError, match="xi_c = 0.1: model 'pde' has no such setting"):
        pde.settings({"xi_c": 0.1})


def test_every_in_process_model_runs_into_the_run_format():
    p = ContinuumParameters(V0=0.05)
    for name in registry.names(time_run=True):
        model = registry.get(name)
        if model.separate_process:
            continue
        run = model.run(p, Noise(rate=1e-4), model.settings(), t_end=5.0)
        assert run.model == name and run.series.t[-1] == pytest.approx(5.0)


def test_the_saddle_node_model_runs_through_continuum_sweep_compare_and_scene(tmp_path, capsys):
    variant, standard = tmp_path / "variant.h5", tmp_path / "standard.h5"
    quiet = ["--noise", "0", "--t-end", "500", "--quiet"]
    assert main(["continuum", "--model", "pde-saddle-node", *quiet, "--out", str(variant)]) == 0
    assert main(["continuum", "--model", "pde", *quiet, "--out", str(standard)]) == 0
    assert load_run(variant).parameters["solid_shift"] == 1e-4
    capsys.readouterr()

    assert main(["compare", str(variant), str(standard), "--skip", "0", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    regimes = {r["statistic"]: r["values"] for r in rows}["regime"]
    assert regimes == ["stick-slip", "stuck"]

    sweep = ["sweep", "--model", "pde-saddle-node", "--V0", "0.02:0.04:2", "--direction", "up"]
    sweep += ["--noise-rate", "0", "--t-point", "250", "--solid-shift", "3e-4"]
    assert main([*sweep, "--jobs", "1", "--quiet", "--out", str(tmp_path / "sweep")]) == 0
    table = read_table(tmp_path / "sweep" / "sweep.csv")
    assert [r["model"] for r in table] == ["pde-saddle-node"] * 2
    points = [load_run(tmp_path / "sweep" / "points" / f"{r['key']}.h5") for r in table]
    assert {run.parameters["solid_shift"] for run in points} == {3e-4}
    assert all(r["regime"] == "stick-slip" for r in table)

    assert main(["scene", "fig2_period", "--model", "pde-saddle-node", "--json"]) == 0
    answer = json.loads(capsys.readouterr().out)
    assert answer["model"] == "pde-saddle-node" and "not measured" in answer["why"]
    assert 50 < answer["answer"] < 150  # its period at the paper's noise, V0 = 0.01


def test_a_setting_the_model_lacks_is_refused_on_the_command_line(tmp_path, capsys):
    out = tmp_path / "r.h5"
    assert main(["continuum", "--model", "pde", "--solid-shift", "1e-3", "--out", str(out)]) == 2
    assert "solid_shift = 0.001: model 'pde' does not take it" in capsys.readouterr().err
    assert not out.exists()


@pytest.fixture
def register(monkeypatch):
    """Register a throwaway model for one test (the registry is restored after it)."""

    def add(name: str, **hooks) -> registry.Model:
        model = registry.Model(
            name=name,
            summary="a throwaway model",
            parameters=ContinuumParameters,
            answers=frozenset({registry.STICK_SLIP}),
            run=registry.get("pde").run,
            **hooks,
        )
        monkeypatch.setitem(registry.MODELS, name, model)
        return model

    return add


def test_a_new_model_of_its_own_process_sends_its_scenes_to_the_md(register):
    register("lattice")
    register("lattice-md", separate_process=True)
    scene = read_scene("fig2_period")
    assert not asks_md(scene) and not asks_md(scene, "lattice")
    assert asks_md(scene, "lattice-md") and asks_md(dataclasses.replace(scene, model="lattice-md"))
    assert asks_md(read_scene("fig4_dilation"))
    assert choose(scene, [], "lattice-md") == choose(scene, [], "md")  # no trade table read
    assert "does not hold it" in choose(scene, [], "lattice").reason  # the table's route


def test_a_new_model_takes_the_seed_spread_measured_for_it_as_its_error_floor(register):
    register("lattice")
    where = "stick-slip V0=0.01 kappa=2.7"

    def row(model, knob, settings, value, cost):
        return {
            "scene": where,
            "model": model,
            "knob": knob,
            "settings": settings,
            "observable": "period",
            "value": value,
            "reference": 1.0,
            "rel_error": abs(value - 1.0),
            "cost": cost,
        }

    rows = [
        row("lattice", "dy", "dy=0.1", 1.001, 1.0),
        row("lattice", "seed", "dy=0.1 seed=1", 1.051, 1.0),  # its seeds scatter by 0.05
        row("reduced", "rtol", "rtol=0.001", 1.002, 2.0),  # no seeds measured: no floor
    ]
    loose = choose(Scene("period", tolerance=0.5), rows)
    assert loose.model == "lattice" and loose.bound == pytest.approx(0.1)
    assert "seed spread 0.05" in loose.reason
    strict = choose(Scene("period", tolerance=0.05), rows)
    assert strict.model == "reduced" and strict.bound == pytest.approx(0.004)
    assert "seed spread" not in strict.reason
