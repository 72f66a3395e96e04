"""The trade table (``stickslip tradeoff``) and scenes answered by the cheapest model that
meets their tolerance (``stickslip scene``)."""

import math
from pathlib import Path

import numpy as np
import pytest

from stickslip.campaigns.scenes import answer, choose, load_table, read_scene
from stickslip.campaigns.tradeoff import (
    NOISE,
    QUICK,
    STICK_SLIP,
    Resolution,
    continuum_tradeoff,
    richardson,
    run_stick_slip,
)
from stickslip.cli import main
from stickslip.core.tradetable import read_table
from stickslip.core.validation import ParameterError

SCENES = Path(__file__).resolve().parents[2] / "scenes"


def test_quick_study_writes_table_and_plots(tmp_path, capsys):
    assert main(["tradeoff", "--quick", "--quiet", "--out", str(tmp_path)]) == 0
    rows = read_table(tmp_path / "tradeoff.csv")
    assert sorted(p.name for p in tmp_path.glob("pareto_*.png")) == sorted(
        f"pareto_{name}.png" for name in {r["observable"] for r in rows}
    )
    # the sliding solver converges at second order in dy: the coarsest grid's error is 4x
    # the next one's (the reference extrapolates from the two finest, so only this ratio
    # is a measurement)
    error = {r["knob_value"]: r["rel_error"] for r in rows if r["model"] == "sliding"}
    assert np.log2(error[0.4] / error[0.2]) == pytest.approx(2.0, abs=0.3)
    # the PDE reference is the Richardson extrapolation of its two grids
    period = {
        r["knob_value"]: r for r in rows if r["observable"] == "period" and r["model"] == "pde"
    }
    assert period[0.2]["reference"] == pytest.approx(
        richardson(period[0.2]["value"], period[0.4]["value"], 2.0), rel=1e-12
    )
    assert "Pareto front" in capsys.readouterr().out


def test_runs_side_by_side_give_the_same_rows_in_the_same_order(tmp_path, capsys):
    """Two runs at a time (finishing in any order) give the serial study's rows, in its
    order; only the timings differ. --jobs reaches the study from the command line."""
    serial, parallel = continuum_tradeoff(QUICK), continuum_tradeoff(QUICK, jobs=2)
    assert [_untimed(row) for row in parallel] == [_untimed(row) for row in serial]
    assert main(["tradeoff", "--quick", "--jobs", "0", "--out", str(tmp_path)]) == 2
    assert "jobs = 0 is outside the valid range [1, 4096]" in capsys.readouterr().err


def _untimed(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in ("wall_s", "cost")}


def _scene_file(tmp_path, text):
    path = tmp_path / "scene.toml"
    path.write_text(text)
    return path


def test_bad_scenes_are_refused_with_one_message_per_problem(tmp_path):
    path = _scene_file(
        tmp_path,
        'question = "temperature"\ntolerance = 0\ncolour = 1\n[parameters]\nV0 = 0.01\nmass = 3\n',
    )
    with pytest.raises(ParameterError) as err:
        read_scene(path)
    lines = str(err.value).splitlines()
    assert len(lines) == 4
    assert any("question" in line and "temperature" in line for line in lines)
    assert any("tolerance = 0" in line for line in lines)
    assert any("'colour'" in line for line in lines)
    assert any("'mass'" in line for line in lines)
    with pytest.raises(ParameterError, match="V0"):
        read_scene(
            _scene_file(tmp_path, 'question = "period"\ntolerance = 0.1\n[parameters]\nV0 = -1\n')
        )


def test_a_tolerance_no_model_meets_is_refused(tmp_path):
    scene = read_scene(_scene_file(tmp_path, 'question = "period"\ntolerance = 1e-7\n'))
    with pytest.raises(ParameterError, match="tolerance = 1e-07: no model"):
        choose(scene, load_table())


def test_grain_questions_go_to_md():
    rows = load_table()
    for name in ("fig4_dilation", "drop_sizes"):
        scene = read_scene(SCENES / f"{name}.toml")
        assert choose(scene, rows).model == "md"
        with pytest.raises(ParameterError, match="does not answer"):
            choose(scene, rows, model="pde")


def test_every_shipped_scene_is_valid_and_answerable():
    rows = load_table()
    for path in sorted(SCENES.glob("*.toml")):
        choice = choose(read_scene(path), rows)
        assert choice.model in ("reduced", "pde", "sliding", "md"), path.name


def test_tolerances_choose_different_models_and_the_bounds_hold():
    """Three shipped scenes at V0 = 0.01: a loose one goes to the reduced model, 1 % to a
    cheap PDE, 0.1 % to a finer one; each answer lies within its reported bound of the
    finest PDE (dy = 0.05, rtol 1e-6) run here."""
    rows = load_table()
    names = ("onset_loose", "fig2_period", "period_strict")
    scenes = [read_scene(SCENES / f"{n}.toml") for n in names]
    choices = [choose(s, rows) for s in scenes]
    assert [c.model for c in choices] == ["reduced", "pde", "pde"]
    assert choices[2].bound < choices[1].bound and choices[2].cost > choices[1].cost
    finest, _ = run_stick_slip(
        Resolution("pde", "dy", 0.05, {"dy": 0.05, "rtol": 1e-6}),
        STICK_SLIP,
        NOISE,
        scenes[1].run_length(),
    )
    for scene, choice in zip(scenes, choices, strict=True):
        result = answer(scene, choice)
        assert math.isfinite(result["value"])
        assert abs(result["value"] - finest[scene.question]) <= result["error"], scene.name


def test_the_bound_carries_to_physics_near_a_table_scene(tmp_path):
    """V0 = 0.006, kappa = 4 is not in the table; its nearest scene's errors (V0 = 0.01,
    kappa = 2.7) choose the resolution, and the answer still lies within the bound of the
    finest PDE run at this physics."""
    scene = read_scene(
        _scene_file(
            tmp_path,
            'question = "period"\ntolerance = 0.01\n[parameters]\nV0 = 0.006\nkappa = 4.0\n',
        )
    )
    choice = choose(scene, load_table())
    assert choice.model == "pde" and "V0=0.01 kappa=2.7" in choice.reason
    result = answer(scene, choice)
    finest, _ = run_stick_slip(
        Resolution("pde", "dy", 0.05, {"dy": 0.05, "rtol": 1e-6}),
        scene.physics(),
        NOISE,
        scene.run_length(),
    )
    assert abs(result["value"] - finest["period"]) <= result["error"]
