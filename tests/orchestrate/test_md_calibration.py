"""The MD calibration scenes (orchestrate/calibration.py): checks before LAMMPS starts, the
decks, the stress cell's control of the stress ratio and its runaway rule, the plate at
controlled speed, and a quick calibration end to end.

The stress control is judged by the top wall's momentum balance. Per unit length the wall
(mass m_w) obeys m_w dV/dt = delta P + sigma, so over a time T of one step
<-sigma>/P = delta - m_w (V(end) - V(start))/(P T) exactly; the series samples sigma every
series interval, so their mean differs from the time average by its sampling error (the
standard error of 10 block means, SE). The measured |<sigma>|/p of a step equals the asked
delta within

    tolerance = m_w |Delta V|/(P T) + 3 SE,

the wall's acceleration term and three standard errors. In a steady step the acceleration
term is itself small, below the runaway rule's 0.02 (module docstring of the orchestrator).

Each scene runs in a process of its own (a spawned interpreter), as LAMMPS restores the
contact history of a restart file only into the first granular pair style of a process.
"""

import math
import multiprocessing
import re
import subprocess
import sys
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from stickslip.core import mobilisation
from stickslip.core.runformat import SERIES_FIELDS, read_run
from stickslip.core.validation import ParameterError
from stickslip.orchestrate.calibration import (
    SLIDING_MODEL,
    STRESS_MODEL,
    SlidingScene,
    StressCell,
    render_deck,
    run_scene_to_file,
    scene_from_json,
    scene_key,
    scene_to_json,
)
from stickslip.orchestrate.parameters import MDParameters

pytestmark = pytest.mark.usefixtures("lammps")  # skipped without LAMMPS, failed in CI

N_BLOCKS = 10  # block means for the sampling error (as the fits take them)
STEADY_ACCELERATION = 0.02  # the runaway rule's bound on m_w dV/dt / P in a steady step


def run_scene(scene, out: Path, cache: Path):
    """Run ``scene`` in a fresh (spawned) process into ``out`` and read the run file."""
    process = multiprocessing.get_context("spawn").Process(
        target=run_scene_to_file, args=(scene, out, cache)
    )
    process.start()
    process.join(timeout=900)
    assert process.exitcode == 0, f"the scene's process ended with {process.exitcode}"
    return read_run(out)


def step_balance(run, k: int) -> dict:
    """The steady part of step ``k``: measured |<sigma>|/p, the acceleration term
    m_w Delta V/(P T), the sampling error SE of <-sigma>/p, and the tolerance."""
    par = run.parameters
    t_start, delta = par["delta_schedule"][k]
    span = par["step_time"]
    begin = t_start + (1.0 - par["steady_fraction"]) * span
    s = run.series
    inside = (s.t >= begin - 1e-9) & (s.t <= t_start + span + 1e-9)
    t, V, ratio = s.t[inside], s.V[inside], -s.sigma[inside] / par["p"]
    acceleration = par["wall_mass"] * (V[-1] - V[0]) / (par["p"] * (t[-1] - t[0]))
    blocks = np.array([b.mean() for b in np.array_split(ratio, N_BLOCKS)])
    se = blocks.std(ddof=1) / math.sqrt(N_BLOCKS)
    return {
        "delta": delta,
        "measured": abs(ratio.mean()),
        "acceleration": acceleration,
        "se": se,
        "tolerance": abs(acceleration) + 3 * se,
        "balance": ratio.mean() + acceleration - delta,
    }


@pytest.fixture(scope="module")
def small_cell_md(small) -> MDParameters:
    """The session's small packing (120 grains, Lx = 40: a layer ~3 d_p deep), profiles at
    every contact sample."""
    return replace(small, sample_interval=0.04, profile_interval=0.04)


# ------------------------------------------------------------------ before LAMMPS starts
def test_scene_parameters_are_refused_one_line_each():
    with pytest.raises(ParameterError) as err:
        StressCell(deltas=(0.1, -0.2), step_time=0.0, P=1e9, wall_mass=0.01, I_runaway=0)
    lines = str(err.value).splitlines()
    assert lines == [
        "deltas[1] = -0.2 is outside the valid range [0, 2]",
        "step_time = 0.0 is outside the valid range (0, 100000]",
        "I_runaway = 0 is outside the valid range (0, 10]",
        "P = 1000000000.0 is outside the valid range (0, 8000] (the contacts overlap by about "
        "P/kn, at most 0.05 of the smallest grain diameter)",
        "wall_mass = 0.01 is outside the valid range [0.32, 10000] (a wall disk no lighter than "
        "the lightest grain, 0.64 m_p: dt is set by that pair)",
    ]
    with pytest.raises(ParameterError, match=r"^V0 = 0.0 is outside the valid range \(0, 10\]"):
        SlidingScene(V0=0.0)
    with pytest.raises(ParameterError, match=r"step_time = 0.4\d* holds 5 profiles .* need 10"):
        StressCell(step_time=0.4)  # profiles every 0.04: 10 in the step, 5 in its last half


def test_scene_json_round_trips_and_unknown_fields_are_refused():
    cell = StressCell(deltas=(0.1, 0.3), step_time=5.0, P=10.0)
    assert scene_from_json(scene_to_json(cell)) == cell
    sliding = SlidingScene(V0=0.5, t_end=10.0)
    assert scene_from_json(scene_to_json(sliding)) == sliding
    text = scene_to_json(sliding).replace('"t_end": 10.0', '"duration": 10.0')
    with pytest.raises(ParameterError, match="sliding has no parameter 'duration'"):
        scene_from_json(text)


def test_the_key_follows_what_determines_a_run():
    cell = StressCell()
    assert scene_key(cell) == scene_key(StressCell())
    assert scene_key(cell) != scene_key(replace(cell, step_time=16.0))
    assert scene_key(cell) != scene_key(replace(cell, md=replace(cell.md, mu=0.4)))


def _commands(deck: str) -> list[str]:
    """The deck's commands: comments left out, continued lines joined, spaces single."""
    text = "\n".join(ln.split("#", 1)[0].rstrip() for ln in deck.splitlines())
    return [" ".join(ln.split()) for ln in text.replace("&\n", " ").splitlines() if ln.strip()]


def test_the_decks_render_completely_with_their_variables_documented():
    for scene in (StressCell(), SlidingScene()):
        deck = render_deck(scene, "/data/packing.restart")
        assert "{{" not in deck and "{%" not in deck
        assert deck.startswith("# ====") and "Scene:" in deck.splitlines()[1]
        header = deck.split("variables (with units)")[1].split("# ----")[0]
        inputs = [ln for ln in header.splitlines() if ln.startswith("variable ")]
        assert len(inputs) >= 6 and all("#" in ln for ln in inputs)
        assert "read_restart ${packing}" in _commands(deck)
    stress = _commands(render_deck(StressCell(), "p.restart"))
    assert not [c for c in stress if "gravity" in c]
    load = stress.index("fix load plate addforce v_fx_disk v_fy_disk 0.0")
    assert load < stress.index(
        "fix wall_body plate rigid single force * on on off torque * off off off"
    )
    sliding = _commands(render_deck(SlidingScene(V0=0.25), "p.restart"))
    assert "fix grav all gravity 1.0 vector 0 -1 0" in sliding
    assert "fix plate_body plate rigid single force * off on off torque * off off off" in sliding
    assert "variable V0 equal 0.25" in sliding


# ------------------------------------------------------------------ the stress cell
def test_the_stress_control_holds_the_asked_ratio_small(small_cell_md, small_cache, tmp_path):
    """120 grains, a layer 3 d_p deep: a step below yield (the layer holds) and one at which
    it flows. In so thin a layer the wall still gains speed at the end of that step (its
    acceleration term is about 0.04): the runaway rule's second test marks it, at the step's
    end, leaving the drive as it was, and the balance holds all the same, with that term."""
    cell = StressCell(md=small_cell_md, deltas=(0.15, 0.35), step_time=3.0)
    run = run_scene(cell, tmp_path / "cell.h5", small_cache)
    assert run.model == STRESS_MODEL and run.complete
    assert all(len(getattr(run.series, f)) == len(run.series.t) for f in SERIES_FIELDS)
    assert np.all(run.series.F == 0) and np.all(run.series.Delta == 0)
    assert run.series.extra["plate_height"].shape == run.series.t.shape
    par = run.parameters
    assert par["p"] == small_cell_md.m and par["delta_schedule"][1][1] == 0.35
    assert par["steady_fraction"] == 0.5
    assert par["runaway_steps"] == [1] and par["runaway_t"] == [pytest.approx(run.series.t[-1])]
    assert {"kn", "kt", "gamma_n", "gamma_t", "mu", "grains", "Lx", "m"} <= set(par)
    assert run.profiles.rho.shape == (len(run.profiles.t), len(run.profiles.y))
    assert np.all(run.profiles.y < 0) and run.profiles.y[0] == -0.5
    held, flowing = step_balance(run, 0), step_balance(run, 1)
    for step in (held, flowing):
        assert abs(step["measured"] - step["delta"]) <= step["tolerance"], step
    assert abs(held["acceleration"]) < 0.01
    assert np.mean(run.profiles.rho[run.profiles.t < par["delta_schedule"][1][0]]) > 0.95
    assert np.mean(run.series.V[run.series.t > par["delta_schedule"][1][0] + 1]) > 0.1
    assert flowing["acceleration"] > STEADY_ACCELERATION


@pytest.mark.slow
def test_the_stress_control_holds_below_yield_and_in_steady_flow(tmp_path_factory):
    """300 grains under Lx = 30 (a layer ~10 d_p deep), about 30 s: delta = 0.2 holds; 0.45
    makes the layer fail and flow, and 0.4 after it flows steadily (the wall's acceleration
    term below the runaway rule's 0.02). Each step's measured |sigma|/p is delta within the
    tolerance."""
    cache = tmp_path_factory.mktemp("packings")
    md = MDParameters(grains=300, Lx=30.0, ke_tol=1e-5, sample_interval=0.04, profile_interval=0.04)
    cell = StressCell(md=md, deltas=(0.2, 0.45, 0.4), step_time=8.0)
    run = run_scene(cell, tmp_path_factory.mktemp("cell") / "cell.h5", cache)
    steps = [step_balance(run, k) for k in range(3)]
    for step in steps:
        assert abs(step["measured"] - step["delta"]) <= step["tolerance"], step
    held, flowing = steps[0], steps[2]
    assert abs(held["acceleration"]) < 0.005
    assert 2 not in run.parameters["runaway_steps"]
    assert abs(flowing["acceleration"]) < STEADY_ACCELERATION
    s, prof = run.series, run.profiles
    assert np.mean(s.V[s.t > 20.0]) > 1.0  # it flows
    solid = (prof.t > 4.0) & (prof.t < 8.0)  # the steady half of the first step
    assert np.nanmean(prof.rho[solid]) > 0.99 > np.nanmean(prof.rho[prof.t > 20.0])


def test_a_runaway_wall_is_detected_and_held_back(small_cell_md, small_cache, tmp_path):
    """delta = 1, twice the grains' friction: the wall runs away (the step is recorded, the
    drive falls back to the last ratio that held, 0.15) and the run ends with every atom."""
    cell = StressCell(md=small_cell_md, deltas=(0.15, 1.0, 0.15), step_time=2.0)
    run = run_scene(cell, tmp_path / "away.h5", small_cache)
    par = run.parameters
    assert par["runaway_steps"] == [1]
    t1, t2 = par["delta_schedule"][1][0], par["delta_schedule"][2][0]
    assert t1 < par["runaway_t"][0] <= t2
    V = run.series.V
    assert V.max() > par["V_runaway"]
    assert V[-1] < V.max()  # slowed once the drive fell back
    assert np.all(np.isfinite(run.series.extra["plate_height"]))


# ------------------------------------------------------------------ the plate at controlled V
def test_the_plate_slides_at_the_prescribed_speed(small, small_cache, tmp_path):
    scene = SlidingScene(md=replace(small, profile_interval=0.08), V0=0.5, t_end=2.0)
    run = run_scene(scene, tmp_path / "sliding.h5", small_cache)
    s = run.series
    assert run.model == SLIDING_MODEL and run.parameters["V0"] == 0.5
    assert run.parameters["m"] == small.m
    assert np.max(np.abs(s.V - 0.5)) <= 1e-12
    assert np.max(np.abs(s.x - 0.5 * s.t)) <= 1e-9
    assert np.mean(s.sigma[s.t >= 1.0]) < 0
    assert np.all(s.F == 0) and np.all(s.Delta == 0)
    assert len(run.profiles.t) == 25 and np.nanmean(run.profiles.v[:, 0]) > 0
    # every profile keeps its own mobilisation counts (not the accumulator's, reset after it)
    counts = run.profiles.mobilisation
    assert counts.shape == (*run.profiles.rho.shape, mobilisation.EDGES.size - 1)
    assert np.all(counts.sum(axis=(1, 2)) > 0)
    np.testing.assert_allclose(run.profiles.rho_at(1e-9), run.profiles.rho, atol=1e-6)
    assert np.nanmean(run.profiles.rho_at(1e-2)) < np.nanmean(run.profiles.rho)


# ------------------------------------------------------------------ end to end
def _calibrate_registered() -> bool:
    from stickslip.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    return "calibrate" in sub.choices and "calibration-run" in sub.choices


@pytest.mark.slow
def test_a_quick_calibration_runs_fits_what_it_can_and_says_what_it_cannot(tmp_path):
    """``stickslip calibrate --quick`` (200 grains; ~1 minute with its packing): three runs;
    the law's constants (mu_f, q) with finite standard errors and their figure; the cell's
    steps of 2 time units are too short for the wall to settle within the steadiness lines
    (analysis/cell.py: at 200 grains the wall still accelerates by 4-7 % of the applied
    stress), so the fluid branch's constants stay undetermined, with the reason in the file,
    the steadiness line says which criteria removed the steps, and the command exits 1.
    Started again, it reuses every run."""
    assert _calibrate_registered()
    out, cache = tmp_path / "cal", tmp_path / "packings"
    command = [sys.executable, "-m", "stickslip.cli", "calibrate", "--quick", "--out", str(out)]
    command += ["--cache", str(cache), "--jobs", "2"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=900)
    data = tomllib.loads((out / "calibration.toml").read_text())
    for name in ("mu_f", "q"):
        entry = data["constants"][name]
        assert math.isfinite(entry["value"]) and entry["standard_error"] > 0, name
        assert name in done.stdout
    assert done.returncode == 1
    for name in ("rho_star", "delta_star", "A"):
        assert "fluid branch" in data["undetermined"][name]["reason"], name
    steady = re.search(r"fluid branch: (\d+) of (\d+) fluid steps in 1 cells steady", done.stderr)
    assert steady and int(steady[1]) < 5 <= int(steady[2]), done.stderr
    assert "constitutive_law.png" in {f.name for f in (out / "figures").iterdir()}
    runs = sorted((out / "runs").glob("*.h5"))
    assert len(runs) == 3 and all(read_run(r).complete for r in runs)
    again = subprocess.run(command, capture_output=True, text=True, timeout=900)
    assert again.returncode == done.returncode and again.stderr.count("(reused)") == 3
