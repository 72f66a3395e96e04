"""The model registry: models found by name, their settings checked, and a model added by one
file and one registration (the footnote's saddle-node variant) running through every
command that takes a model."""

import json

import pytest

from stickslip.analysis import load_run
from stickslip.campaigns import registry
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
