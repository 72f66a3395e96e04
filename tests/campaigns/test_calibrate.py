"""The calibration campaign (campaigns/calibrate.py) and its command (cli/calibrate.py): the
default runs, the refusals before anything runs, the reuse of complete runs, and the pooling
of fits. The MD runs themselves and the campaign end to end: tests/orchestrate/
test_md_calibration.py."""

import argparse
import math
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from stickslip.analysis.calibration import FitResult, SlidingProfile
from stickslip.campaigns import calibrate
from stickslip.campaigns import calibration_fit as fitting
from stickslip.cli.calibrate import add_subcommands
from stickslip.core.calibration_file import read_calibration
from stickslip.core.runformat import Profiles, Run, Series, read_run, write_run
from stickslip.core.validation import ParameterError
from stickslip.orchestrate.calibration import SlidingScene, StressCell


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(prog="stickslip")
    add_subcommands(top.add_subparsers(dest="command", required=True))
    return top


def test_the_default_campaign_is_six_stress_cells_nine_sliding_runs_and_three_held_out():
    runs = calibrate.default_runs()
    names = [r.name for r in runs]
    assert names[:3] == ["uniform-seed1-T15", "uniform-seed1-T30", "uniform-seed2-T15"]
    assert len(runs) == 6 + 9 + 3
    cells = [r.scene for r in runs[:6]]
    assert all(isinstance(c, StressCell) and c.load == 20.0 for c in cells)
    assert {(c.md.seed, c.step_time) for c in cells} == {
        (s, t) for s in calibrate.CELL_SEEDS for t in calibrate.CELL_DWELLS
    }
    top = int(np.argmax(cells[0].deltas))  # stepped up, then down
    deltas = cells[0].deltas
    assert np.all(np.diff(deltas[: top + 1]) > 0) and np.all(np.diff(deltas[top:]) < 0)
    sliding = [r.scene for r in runs[6:15]]
    assert all(isinstance(s, SlidingScene) for s in sliding)
    assert sorted({s.md.m for s in sliding}) == [10.0, 20.0, 40.0]
    assert sorted({s.V0 for s in sliding}) == [0.1, 0.3, 1.0]
    held = [r for r in runs[15:]]
    assert all(r.name.startswith(calibrate.GATE) for r in held)
    assert {(r.scene.md.m, r.scene.V0) for r in held} == set(calibrate.GATE_PAIRS)
    assert not {(s.md.m, s.V0) for s in sliding} & set(calibrate.GATE_PAIRS)
    cost = calibrate.estimated_cost(runs)
    assert cost == pytest.approx(sum(r.estimated_cost for r in runs)) and cost > 0


def test_settings_reach_every_run_and_bad_ones_are_refused_together():
    runs = calibrate.default_runs({"mu": 0.4, "seed": 3}, quick=True)
    assert len(runs) == 3 and {(r.scene.md.mu, r.scene.md.seed) for r in runs} == {(0.4, 3)}
    assert {r.scene.md.grains for r in runs} == {200}
    with pytest.raises(ParameterError) as err:
        calibrate.default_runs({"m": 5.0, "t_end": 3.0})
    assert str(err.value).splitlines() == [
        "settings hold 'm': the campaign sets it",
        "settings hold 't_end': the campaign sets it",
    ]
    with pytest.raises(ParameterError, match="mu = -1.0 is outside the valid range"):
        calibrate.default_runs({"mu": -1.0})


def test_the_command_refuses_every_bad_option_at_once(tmp_path):
    args = parser().parse_args(
        ["calibrate", "--out", str(tmp_path), "--jobs", "0", "--grains", "5", "--mu", "-1"]
    )
    with pytest.raises(ParameterError) as err:
        args.func(args)
    assert str(err.value).splitlines() == [
        "jobs = 0 is outside the valid range [1, 4096]",
        "grains = 5 is outside the valid range [10, 100000]",
        "mu = -1.0 is outside the valid range [0, 10]",
    ]
    assert not any(tmp_path.iterdir())


def _complete_run() -> Run:
    n = 3
    series = Series(*(np.zeros(n) for _ in range(6)))
    prof = Profiles(y=-np.arange(0.5, 3), t=np.arange(1.0), rho=np.ones((1, 3)), v=np.zeros((1, 3)))
    return Run(model="md-uniform-delta", parameters={}, series=series, profiles=prof)


@pytest.mark.usefixtures("lammps")
def test_complete_runs_are_reused_and_nothing_runs(tmp_path):
    runs = calibrate.default_runs(quick=True)
    folder = tmp_path / "cal"
    for run in runs:
        write_run(calibrate.run_path(folder, run), _complete_run())
    said = []
    result = calibrate.run_campaign(runs, folder, jobs=1, cache=tmp_path / "none", say=said.append)
    assert result.reused == [r.name for r in runs] and not result.failed
    assert said == [f"{r.name}: complete in {result.paths[r.name].name} (reused)" for r in runs]
    assert not (tmp_path / "none").exists()  # no packing was prepared
    assert (folder / "campaign.json").exists()
    keys = {calibrate.run_path(folder, r).name for r in runs}
    assert len(keys) == 3 and all(k.startswith(("stress-", "sliding-")) for k in keys)


def _fit(value: float, error: float, chi2: float = 1.0) -> FitResult:
    return FitResult(
        names=("eps",),
        values={"eps": value},
        standard_errors={"eps": error},
        covariance=np.array([[error**2]]),
        reduced_chi2=chi2,
        rms=0.01,
        dof=10,
        residuals=np.zeros(3),
        normalized_residuals=np.zeros(3),
    )


def test_fits_are_pooled_by_inverse_variance_with_the_scatter_allowed_for():
    mean, se, chi2, _ = fitting.weighted_mean([1.0, 3.0], [1.0, 1.0])
    assert mean == 2.0 and chi2 == 2.0 and se == pytest.approx(math.sqrt(0.5) * math.sqrt(2.0))
    mean, se, chi2, _ = fitting.weighted_mean([1.0, 1.1], [0.1, 1.0])
    assert mean == pytest.approx((100 + 1.1) / 101) and se == pytest.approx(1 / math.sqrt(101))
    one = fitting.pooled("eps", "relaxation", [_fit(0.02, 0.005, 1.3)], ["r.h5"])
    assert (one.value, one.standard_error, one.reduced_chi2) == (0.02, 0.005, 1.3)
    two = fitting.pooled("eps", "relaxation", [_fit(0.02, 0.005), _fit(0.03, 0.005)], ["r"])
    assert two.value == pytest.approx(0.025) and "weighted mean of 2 fits" in two.note
    assert not fitting.usable(_fit(0.02, 0.0), "eps")


def test_bins_whose_rho_never_changed_end_a_profile():
    y = -np.arange(0.5, 6)
    sem = np.array([0.01, 0.02, 0.01, 0.0, 0.01, 0.0])
    prof = SlidingProfile(y, np.full(6, 0.9), sem, np.ones(6), np.ones(6), 5.0, 0.1, 20.0, 0.3)
    cut = fitting.leading_bins(prof)
    assert cut.y.tolist() == y[:3].tolist() and cut.rho_sem.tolist() == [0.01, 0.02, 0.01]


def test_snapshots_with_an_empty_bin_are_left_out():
    rho = np.full((4, 3), 0.9)
    rho[2, 0] = np.nan
    prof = Profiles(y=-np.arange(0.5, 3), t=np.arange(4.0), rho=rho, v=np.zeros((4, 3)))
    run = Run(model="m", parameters={}, series=Series(*(np.zeros(2) for _ in range(6))))
    run.profiles = prof
    said = []
    kept = fitting.gapless("uniform", run, said.append)
    assert kept.profiles.t.tolist() == [0.0, 1.0, 3.0]
    assert said == ["uniform: 1 of 4 profiles have empty bins, left out"]


def _calibration_run_registered() -> bool:
    from stickslip.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    return "calibration-run" in sub.choices


@pytest.mark.usefixtures("lammps")
def test_a_run_on_a_dask_cluster_writes_its_file_and_says_so(small, small_cache, tmp_path):
    """One short stress-cell run (the session's small packing) as a task of a local Dask
    cluster of one worker, in a process of its own (stickslip calibration-run)."""
    pytest.importorskip("distributed")
    assert _calibration_run_registered()
    md = replace(small, sample_interval=0.04, profile_interval=0.04)
    run = calibrate.CalibrationRun("uniform", StressCell(md=md, deltas=(0.1,), step_time=1.0))
    said = []
    result = calibrate.run_campaign(
        [run], tmp_path, scheduler="local", workers=1, cache=small_cache, say=said.append
    )
    assert not result.failed and result.reused == []
    written = read_run(result.paths["uniform"])
    assert written.complete and written.parameters["delta_schedule"] == [[0.0, 0.1]]
    assert said[-1].startswith("1/1 uniform: ")
    assert (tmp_path / "runs" / f"{result.paths['uniform'].stem}.scene.json").exists()


COMMITTED = Path(__file__).resolve().parents[2] / "data" / "calibration"
REFIT_TOLERANCE = 0.1
"""A refit from the committed runs agrees with the committed file to this many of each
constant's standard errors."""


@pytest.mark.skipif(not COMMITTED.exists(), reason="the committed calibration is not here")
def test_the_committed_calibration_refits_from_its_runs_in_a_relative_folder(tmp_path, monkeypatch):
    """From the campaign's record alone (no LAMMPS needed to find the runs), in a relative
    folder, every calibration file the campaign committed is made again."""
    shutil.copytree(COMMITTED / "runs", tmp_path / "cal" / "runs")
    shutil.copy(COMMITTED / calibrate.RECORD, tmp_path / "cal")
    monkeypatch.chdir(tmp_path)
    paths = calibrate.recorded_runs(Path("cal"))
    assert paths and all(path.exists() for path in paths.values())
    committed_files = sorted(COMMITTED.glob("calibration*.toml"))
    assert committed_files
    for path in committed_files:
        committed = read_calibration(path)
        result = fitting.fit_campaign(
            paths, "cal", say=lambda text: None, tolerance=committed.sliding_tolerance
        )
        again = read_calibration(result.file)
        assert result.file.name == path.name
        # the same constants, each within a tenth of its standard error (or of its interval,
        # on a bound): rounding (another BLAS) may move a fit, but not by a part of its
        # uncertainty that matters
        assert set(again.constants) == set(committed.constants)
        for name, c in committed.constants.items():
            width = c.standard_error if c.interval_95 is None else np.ptp(c.interval_95)
            assert abs(again.constants[name].value - c.value) <= REFIT_TOLERANCE * width, name
        assert set(again.undetermined) == set(committed.undetermined)
        assert {m: g.passed for m, g in again.gates.items()} == {
            m: g.passed for m, g in committed.gates.items()
        }
        sources = again.constants["q"].runs
        assert all(source.startswith("runs/") for source in sources)  # relative to the folder


def test_a_constant_on_its_bound_enters_the_file_as_its_interval_not_the_covariance():
    fit = FitResult(
        names=("rho_star", "delta_star"),
        values={"rho_star": 0.93, "delta_star": 0.3},
        standard_errors={"rho_star": 0.01, "delta_star": 1e-4},
        covariance=np.array([[1e-4, 0.0], [0.0, 1e-8]]),
        reduced_chi2=2.0,
        rms=0.01,
        dof=8,
        residuals=np.zeros(10),
        normalized_residuals=np.zeros(10),
        on_bound={"delta_star": "upper"},
        interval_95={"delta_star": (0.21, 0.3)},
    )
    out = fitting.Calibration()
    fitting._add_fit(out, fit, "fluid_branch", ["u.h5"])
    bound = next(c for c in out.constants if c.name == "delta_star")
    assert bound.interval_95 == (0.21, 0.3) and math.isnan(bound.standard_error)
    names, matrix = out.covariance_matrix()
    assert names == ("rho_star",) and matrix.tolist() == [[1e-4]]


def test_the_gate_averages_the_models_rho_over_the_mds_depth_bins():
    """A model's rho linear in depth, on its grid to Ly = 10: each MD bin gets its centre's
    value; a bin below the layer gets none."""
    rho = 1.0 - 0.01 * np.linspace(0.0, 10.0, 201)
    centres = -np.arange(11.0) - 0.5
    binned = fitting.rho_in_bins(rho, 10.0, centres, 1.0)
    np.testing.assert_allclose(binned[:10], 1.0 - 0.01 * np.abs(centres[:10]), atol=1e-12)
    assert math.isnan(binned[10])
