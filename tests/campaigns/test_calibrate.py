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
from stickslip.cli.calibrate import add_subcommands
from stickslip.continuum.order_parameter import bistability_edge
from stickslip.continuum.parameters import ContinuumParameters
from stickslip.core.calibration_file import CONSTANT_NAMES, read_calibration, read_constants
from stickslip.core.runformat import Profiles, Run, Series, read_run, write_run
from stickslip.core.validation import ParameterError
from stickslip.orchestrate.calibration import SlidingScene, StressCell


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(prog="stickslip")
    add_subcommands(top.add_subparsers(dest="command", required=True))
    return top


def test_the_default_campaign_is_the_stress_steps_and_nine_sliding_runs():
    runs = calibrate.default_runs()
    assert [r.name for r in runs][:4] == [
        "uniform",
        "sliding-m10-V0.1",
        "sliding-m10-V0.3",
        "sliding-m10-V1",
    ]
    assert len(runs) == 10
    cell = runs[0].scene
    assert isinstance(cell, StressCell) and cell.load == 20.0
    top = int(np.argmax(cell.deltas))  # stepped up, then down
    assert np.all(np.diff(cell.deltas[: top + 1]) > 0) and np.all(np.diff(cell.deltas[top:]) < 0)
    sliding = [r.scene for r in runs[1:]]
    assert all(isinstance(s, SlidingScene) for s in sliding)
    assert sorted({s.md.m for s in sliding}) == [10.0, 20.0, 40.0]
    assert sorted({s.V0 for s in sliding}) == [0.1, 0.3, 1.0]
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
    mean, se, chi2, _ = calibrate._weighted_mean([1.0, 3.0], [1.0, 1.0])
    assert mean == 2.0 and chi2 == 2.0 and se == pytest.approx(math.sqrt(0.5) * math.sqrt(2.0))
    mean, se, chi2, _ = calibrate._weighted_mean([1.0, 1.1], [0.1, 1.0])
    assert mean == pytest.approx((100 + 1.1) / 101) and se == pytest.approx(1 / math.sqrt(101))
    one = calibrate._pooled("eps", "relaxation", [_fit(0.02, 0.005, 1.3)], ["r.h5"])
    assert (one.value, one.standard_error, one.reduced_chi2) == (0.02, 0.005, 1.3)
    two = calibrate._pooled("eps", "relaxation", [_fit(0.02, 0.005), _fit(0.03, 0.005)], ["r"])
    assert two.value == pytest.approx(0.025) and "weighted mean of 2 fits" in two.note
    assert not calibrate._usable(_fit(0.02, 0.0), "eps")


def test_bins_whose_rho_never_changed_end_a_profile():
    y = -np.arange(0.5, 6)
    sem = np.array([0.01, 0.02, 0.01, 0.0, 0.01, 0.0])
    prof = SlidingProfile(y, np.full(6, 0.9), sem, np.ones(6), np.ones(6), 5.0, 0.1, 20.0, 0.3)
    cut = calibrate._leading_bins(prof)
    assert cut.y.tolist() == y[:3].tolist() and cut.rho_sem.tolist() == [0.01, 0.02, 0.01]


def test_snapshots_with_an_empty_bin_are_left_out():
    rho = np.full((4, 3), 0.9)
    rho[2, 0] = np.nan
    prof = Profiles(y=-np.arange(0.5, 3), t=np.arange(4.0), rho=rho, v=np.zeros((4, 3)))
    run = Run(model="m", parameters={}, series=Series(*(np.zeros(2) for _ in range(6))))
    run.profiles = prof
    said = []
    kept = calibrate._gapless("uniform", run, said.append)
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
    if not _calibration_run_registered():
        pytest.skip("stickslip.cli does not register cli/calibrate.py (cli/__init__.py)")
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
    shutil.copytree(COMMITTED / "runs", tmp_path / "cal" / "runs")
    monkeypatch.chdir(tmp_path)
    paths = {run.name: calibrate.run_path(Path("cal"), run) for run in calibrate.default_runs()}
    assert all(path.exists() for path in paths.values())
    result = calibrate.fit_campaign(paths, "cal", say=lambda text: None)
    refit = read_calibration(tmp_path / "cal" / "calibration.toml").constants
    committed = read_calibration(COMMITTED / "calibration.toml").constants
    # the same constants, each within a tenth of its standard error: rounding (another BLAS)
    # may move a fit, but not by a part of its uncertainty that matters
    assert set(refit) == set(committed)
    for name, c in committed.items():
        assert abs(refit[name].value - c.value) <= REFIT_TOLERANCE * c.standard_error, name
    assert set(result.missing) == set(CONSTANT_NAMES) - set(committed)
    sources = read_calibration(tmp_path / "cal" / "calibration.toml").constants["q"].runs
    assert all(source.startswith("runs/") for source in sources)  # relative to the folder
    edges = read_constants(result.edge_file)  # the same but A, now failing where the MD did
    refit_values = read_constants(tmp_path / "cal" / "calibration.toml")
    assert {k: v for k, v in edges.items() if k != "A"} == {
        k: v for k, v in refit_values.items() if k != "A"
    }
    low, high = (0.38, 0.40)  # the MD solid's failure in data/calibration/runs
    assert bistability_edge(ContinuumParameters(**edges)) == pytest.approx(0.5 * (low + high))
