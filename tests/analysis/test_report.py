"""The report words a run's resolution from the settings its file records and knows its runs
by their files: a run of a model it has never heard of is described, not taken for the MD."""

import dataclasses
import shutil

import pytest

from stickslip.analysis.report import ONSET_NOTES, resolution, table_rows
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.continuum.pde import run_pde
from stickslip.continuum.reduced import run_reduced
from stickslip.continuum.stepping import StepControl
from stickslip.core.paper import FIGURE_NOISES
from stickslip.core.resources import kept_md_run
from stickslip.core.runformat import read_run, write_run
from stickslip.core.sweeptable import COLUMNS, TEXT, write_table

P = ContinuumParameters(V0=0.1)
NOISE = Noise(rate=0.01)


def _kept_md():
    kept = kept_md_run("md3000_V0.01.h5")
    if kept is None:  # pragma: no cover - a wheel without the repository's data/md
        pytest.skip("no MD run kept in data/md")
    return kept


def test_the_resolution_is_the_settings_the_run_file_records():
    adaptive = run_pde(P, NOISE, t_end=0.2)
    assert resolution(adaptive) == "dy = 0.1, adaptive rtol = 1e-05, noise rate 0.01"
    fixed = run_pde(P, NOISE, t_end=0.2, control=StepControl(dt=0.01))
    assert resolution(fixed) == "dy = 0.1, dt = 0.01, noise rate 0.01"
    front = run_reduced(P, NOISE, t_end=0.2)
    assert resolution(front) == "adaptive rtol = 0.0001, xi_c = 0.01, noise rate 0.01"
    md = read_run(_kept_md())
    assert resolution(md) == "3000 grains, Lx = 100, dt = 7.95e-05, preload 0.25"
    assert resolution(dataclasses.replace(adaptive, model="lattice")) == resolution(adaptive)


def test_the_table_notes_each_run_by_its_file_whatever_model_wrote_it(tmp_path):
    runs = tmp_path / "runs"
    (runs / "sweeps").mkdir(parents=True)
    lattice = dataclasses.replace(run_pde(P.replace(V0=0.01), NOISE, t_end=5.0), model="lattice")
    write_run(runs / "fig2_pde_V0.01.h5", lattice)
    write_run(runs / "fig2_reduced_V0.01.h5", run_reduced(P.replace(V0=0.01), NOISE, t_end=5.0))
    write_run(runs / "fig3_eps0.02.h5", run_reduced(P, NOISE, t_end=1.0))
    for xi in FIGURE_NOISES:
        write_run(runs / f"fig1a_k2.7_xi{xi:g}.h5", run_reduced(P, NOISE, t_end=1.0))
    shutil.copyfile(_kept_md(), runs / "md_V0.01.h5")
    point = {c: "x" if c in TEXT else 0.0 for c in COLUMNS}
    write_table([{**point, "kappa": 2.7, "V0": 0.1, "direction": "up"}], runs / "sweeps/sweep.csv")

    onsets = [r for r in table_rows(runs) if r["paper"].startswith("slip onset")]
    assert [r["model"] for r in onsets] == ["lattice", "reduced", "md"]
    assert [r["note"] for r in onsets] == list(ONSET_NOTES.values())
    assert onsets[0]["resolution"] == resolution(lattice)
    assert ["+-" in r["measured"] for r in onsets] == [False, False, True]  # the MD's sem
