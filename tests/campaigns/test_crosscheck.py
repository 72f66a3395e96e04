"""The cross-check table (campaigns/crosscheck.py, analysis/crosscheck.py): the MD's pooled
statistics from ensemble folders against the continuum models, differences in combined
standard errors, the sliding thresholds, and the table in the report."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from stickslip.analysis.crosscheck import html_table, markdown_table, rows_as_cells
from stickslip.campaigns import crosscheck
from stickslip.cli import main
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.continuum.reduced import run_reduced
from stickslip.core.calibration_file import CalibratedConstant, Calibration, Gate
from stickslip.core.runformat import write_run
from stickslip.core.sweeptable import COLUMNS, write_table

PDE_AND_REDUCED = ("pde", "reduced")
"""The models most tests run (the variants' columns have a test of their own)."""


def _ensemble(folder, V0, seeds=(1, 2)):
    """An ensemble folder whose members are reduced-model runs (standing in for MD runs:
    the table reads any run file)."""
    for seed in seeds:
        p = ContinuumParameters(V0=V0, eps=0.02 * (1 + 0.05 * seed))
        write_run(folder / f"seed{seed}" / "segment000.h5", run_reduced(p, Noise(1e-4), t_end=600))
    return folder


def test_each_model_is_set_against_the_md_in_combined_standard_errors(tmp_path):
    folder = _ensemble(tmp_path / "md", 0.03)
    rows, joint = crosscheck.crosscheck(
        {(0.03, 2.7): folder}, {"calibrated": {"eps": 0.03}}, slips=4, models=PDE_AND_REDUCED
    )
    assert [r["observable"] for r in rows] == list(crosscheck.OBSERVABLES)
    assert [t["column"] for t in joint] == crosscheck.column_names(
        {"calibrated": {}}, PDE_AND_REDUCED
    )[1:]
    assert all(1 <= t["dof"] <= len(crosscheck.OBSERVABLES) and 0 <= t["p"] <= 1 for t in joint)
    for r in rows:
        md, pde = r["md"], r["pde (paper)"]
        assert md["n"] > 4  # both members' slips
        combined = math.hypot(md["sem"], pde["sem"])
        assert pde["z"] == pytest.approx((pde["mean"] - md["mean"]) / combined)
        assert "reduced (calibrated)" in r and "pde (calibrated)" in r


def test_the_sliding_thresholds_are_the_models_own():
    found = crosscheck.thresholds(None, {"calibrated": {"eps": 0.03}}, models=PDE_AND_REDUCED)
    assert found["pde (paper)"] == pytest.approx(0.229, abs=2e-3)  # docs/results.md
    assert 0.01 < found["reduced (calibrated)"] < 1.0 and found["md"] is None


def test_the_command_writes_the_table_the_report_shows(tmp_path):
    folder = _ensemble(tmp_path / "md", 0.03)
    out = tmp_path / "figs"
    assert (
        main(
            [
                "crosscheck",
                "--md",
                f"0.03,2.7={folder}",
                "--slips",
                "3",
                "--draws",
                "30",
                "--models",
                "pde",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    record = json.loads((out / "crosscheck.json").read_text())
    assert (out / "crosscheck.png").is_file() and record["md_runs"]
    table = markdown_table(record)
    # header and rule, the rows, the joint test, the threshold
    assert table.count("\n") == 1 + len(crosscheck.OBSERVABLES) + 1 + 1
    assert "joint test" in table and "T2 = " in table and record["draws"] == 30
    page = html_table(record)  # what stickslip report shows of a folder that holds it
    assert all(name in page for name in crosscheck.OBSERVABLES) and "z = " in page
    assert main(["report", str(out)]) == 0  # a cross-check folder alone, no figures
    report = (out / "report.html").read_text()
    assert page in report and "crosscheck.png" in report and "paper says" not in report
    assert main(["crosscheck", "--md", f"0.03,2.7={tmp_path / 'none'}", "--out", str(out)]) == 2


def test_each_calibration_has_its_columns_and_a_model_that_never_slips_shows_its_regime(
    tmp_path,
):
    folder = _ensemble(tmp_path / "md", 0.03)
    frozen = {"rho_star": 0.92, "delta_star": 0.28, "A": 1e-6}  # delta_c = 87: fails at t ~ 2e4
    calibrations = {"fit": frozen, "faster": {"eps": 0.03}}
    rows, _ = crosscheck.crosscheck(
        {(0.03, 2.7): folder}, calibrations, slips=3, max_t_end=2000, models=PDE_AND_REDUCED
    )
    record = {"rows": rows}
    names = crosscheck.column_names(calibrations, PDE_AND_REDUCED)
    assert names == ["md", "pde (paper)", "pde (fit)", "reduced (fit)"] + [
        "pde (faster)",
        "reduced (faster)",
    ]
    header, cells = rows_as_cells(record)
    assert header[3:] == names
    period = cells[0]
    assert period[header.index("pde (fit)")] == "stuck (0)"
    assert period[header.index("reduced (fit)")] == "stuck (0)"
    assert "z = " in period[header.index("pde (faster)")]


def test_a_bad_variant_is_refused_before_anything_runs(tmp_path, capsys):
    folder = _ensemble(tmp_path / "md", 0.03, seeds=(1,))
    out = tmp_path / "out"
    command = ["crosscheck", "--md", f"0.03,2.7={folder}", "--out", str(out), "--variant"]
    assert main([*command, "paper=x.toml", f"edges={tmp_path / 'none.toml'}"]) == 2
    err = capsys.readouterr().err
    assert "variant = 'paper=x.toml'" in err and "no such calibration file" in err
    assert not out.exists()


def test_a_model_slow_to_slip_runs_until_it_has_the_slips_asked_for():
    # the committed least-squares calibration, rounded: delta_c = 2.31, so the first onset
    # comes at t ~ 2.31 m/(kappa V0) = 1700, beyond the run the paper's constants would need
    calibrated = dict(rho_star=0.92, delta_star=0.28, A=0.0014, mu_f=5e-4, q=5.06, D=0.112)
    p = ContinuumParameters(V0=0.01, eps=5e-5, **calibrated)
    assert crosscheck.stick_slip_t_end(p, 6) < 1700
    found = crosscheck.model_estimates("reduced", p, slips=3)
    assert found["period"].n >= 3 and found["period"].mean > 1000
    assert found["onset_stress_ratio"].mean > 2.31  # not before Eq. 2's solid edge


def test_the_continuum_runs_in_worker_processes_give_the_same_table(tmp_path):
    folder = _ensemble(tmp_path / "md", 0.03, seeds=(1,))
    scenes = {(0.03, 2.7): folder}
    calibrations = {"faster": {"eps": 0.03}}
    shown = []
    serial = crosscheck.crosscheck(scenes, calibrations, slips=3, models=PDE_AND_REDUCED)
    parallel = crosscheck.crosscheck(
        scenes, calibrations, slips=3, jobs=2, say=shown.append, models=PDE_AND_REDUCED
    )
    assert parallel == serial
    columns = crosscheck.column_names(calibrations, PDE_AND_REDUCED)[1:]
    assert sorted(shown) == sorted(f"V0 = 0.03, kappa = 2.7: {c} done" for c in columns)


def test_kept_continuum_runs_are_reused_and_a_changed_constant_runs_again(tmp_path, monkeypatch):
    scenes = {(0.03, 2.7): _ensemble(tmp_path / "md", 0.03, seeds=(1,))}
    store = tmp_path / "models"
    only = {"models": PDE_AND_REDUCED}
    first = crosscheck.crosscheck(scenes, {"c": {"eps": 0.03}}, slips=3, store=store, **only)
    assert len(list(store.glob("*.json"))) == 3  # pde (paper), pde (c), reduced (c)
    drawn = crosscheck.crosscheck(
        scenes, {"c": {"eps": 0.03}}, slips=3, store=store, draws=2, **only
    )
    assert len(list(store.glob("*.json"))) == 6  # each column's second seed

    def refused(*args):
        raise AssertionError("a kept run was run again")

    monkeypatch.setattr(crosscheck, "model_estimates", refused)
    again = crosscheck.crosscheck(scenes, {"c": {"eps": 0.03}}, slips=3, store=store, **only)
    assert json.dumps(again) == json.dumps(first)  # NaN-safe equality
    assert json.dumps(
        crosscheck.crosscheck(scenes, {"c": {"eps": 0.03}}, slips=3, store=store, draws=2, **only)
    ) == json.dumps(drawn)
    with pytest.raises(AssertionError, match="run again"):
        crosscheck.crosscheck(scenes, {"c": {"eps": 0.031}}, slips=3, store=store, **only)


def test_the_md_threshold_is_where_every_point_above_slides(tmp_path):
    # the committed MD sweep's pattern: the up branch slides for one short point at 0.158,
    # stick-slips at 0.251 and 0.398 and slides from 0.631; the down branch slides to 0.398
    regimes = {
        "up": ["stick-slip", "oscillating sliding", "stick-slip", "stick-slip", "sliding"],
        "down": ["stick-slip", "stick-slip", "stick-slip", "sliding", "sliding"],
    }
    V0s = [0.1, 0.158, 0.251, 0.398, 0.631]
    rows = [
        dict.fromkeys(COLUMNS, math.nan)
        | {"model": "md", "kappa": 2.7, "direction": d, "index": i, "V0": v, "regime": r}
        for d, chain in regimes.items()
        for i, (v, r) in enumerate(zip(V0s, chain, strict=True))
    ]
    write_table(rows, tmp_path / "sweep.csv")
    found = crosscheck.md_sliding_threshold(tmp_path, 2.7)
    assert (found["up"], found["down"]) == (0.631, 0.398)
    assert found["coexistence"] == (0.398, 0.631)
    assert crosscheck.md_sliding_threshold(tmp_path, 10.0) is None


def test_a_calibrations_column_is_its_draws_mean_and_spread(tmp_path):
    """With a covariance, each draw runs its own constants and noise seed: the column is the
    draws' mean, its error their standard deviation, and the joint test takes their
    covariance."""
    scenes = {(0.03, 2.7): _ensemble(tmp_path / "md", 0.03, seeds=(1,))}
    eps = CalibratedConstant("eps", 0.03, 0.003, "relaxation", 1.0, 0.01)
    calibration = Calibration(
        constants={"eps": eps}, covariance_names=("eps",), covariance=np.array([[0.003**2]])
    )
    draws = crosscheck.constant_draws(calibration, 6)
    assert len({d["eps"] for d in draws}) == 6
    assert np.std([d["eps"] for d in draws]) == pytest.approx(0.003, rel=0.8)
    rows, joint = crosscheck.crosscheck(
        scenes, {"c": calibration}, slips=3, draws=6, models=PDE_AND_REDUCED
    )
    each = [
        crosscheck.model_estimates("reduced", ContinuumParameters(V0=0.03, **d), 3, seed=k)
        for k, d in enumerate(draws)
    ]
    period = rows[0]["reduced (c)"]
    values = [e["period"].mean for e in each]
    assert period["mean"] == pytest.approx(np.mean(values))
    assert period["sem"] == pytest.approx(np.std(values, ddof=1)) and period["n"] == 6
    assert {t["column"] for t in joint} == {"pde (paper)", "pde (c)", "reduced (c)"}


def test_a_sliding_tolerance_without_its_calibration_is_refused_naming_those_there(
    tmp_path, capsys
):
    folder = _ensemble(tmp_path / "md", 0.03, seeds=(1,))
    out = tmp_path / "out"
    command = ["crosscheck", "--md", f"0.03,2.7={folder}", "--out", str(out)]
    committed = Path(__file__).parents[2] / "data" / "calibration"  # fitted at 1e-9 and 1e-2
    calibrations = ["--calibrations", str(committed)]
    assert main([*command, *calibrations, "--sliding-tolerance", "1e-9", "1e-3"]) == 2
    err = capsys.readouterr().err
    assert f"sliding_tolerance = 0.001: 0 calibration files in {committed}" in err
    assert "0.01 (calibration-tol0.01.toml), 1e-09 (calibration.toml)" in err
    assert not out.exists()


def test_the_saddle_node_variant_runs_at_the_papers_constants_and_with_each_calibration(
    tmp_path,
):
    """The footnote's variant is a column at the paper's constants and with each calibration
    (its constants are Eq. 2's); a column whose model has no gate of its own carries the
    constants' gate (Eqs. 1-6's), and its statistics come from its own runs."""
    folder = _ensemble(tmp_path / "md", 0.03, seeds=(1,))
    failed = Gate(passed=False, rms=0.06, chi2=90.0, dof=12)
    calibration = Calibration(constants={}, gates={"pde": failed})
    models = ("pde", "pde-saddle-node")
    names = crosscheck.column_names({"c": calibration}, models)
    assert names == [
        "md",
        "pde (paper)",
        "pde-saddle-node (paper)",
        "pde (c, gate failed)",
        "pde-saddle-node (c, gate failed)",
    ]
    rows, joint = crosscheck.crosscheck(
        {(0.03, 2.7): folder}, {"c": calibration}, slips=3, models=models
    )
    assert [t["column"] for t in joint] == names[1:]
    period = rows[0]
    variant, pde = period["pde-saddle-node (paper)"], period["pde (paper)"]
    assert variant["n"] >= 3 and variant["regime"] == "stick-slip"
    assert variant["mean"] != pde["mean"]  # a run of its own, not the PDE's
