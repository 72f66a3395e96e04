"""Short MD runs on a small packing (120 grains, Lx = 40): the run file, the cache, the
physics of the plate and spring, MPI ranks and threads, and errors.

Each sheared run goes in its own process (``python -m stickslip.cli md``), as LAMMPS restores
the contact history of a restart file only into the first granular pair style of a process.
"""

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from stickslip.cli import main
from stickslip.cli.md import options_for
from stickslip.core import mobilisation
from stickslip.core.runformat import read_run
from stickslip.orchestrate.engine import Engine, LammpsError
from stickslip.orchestrate.packing import ensure_packing, find_packing
from stickslip.orchestrate.parameters import MDParameters

pytestmark = pytest.mark.usefixtures("lammps")  # skipped without LAMMPS, failed in CI

SMALL = MDParameters(grains=120, Lx=40.0, ke_tol=1e-5, settle_chunk=1.0, V0=0.05, t_end=0.3)


def run_md_process(p: MDParameters, cache, out, *extra: str):
    """Run ``p`` in a fresh process and read its run file."""
    cmd = [sys.executable, "-m", "stickslip.cli", "md", *options_for(p), "--cache", str(cache)]
    cmd += ["--out", str(out), "--quiet", *extra]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return read_run(out)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("packings")


@pytest.fixture(scope="module")
def packing(cache):
    return ensure_packing(SMALL, cache)


def test_the_packing_is_prepared_once_and_then_found_in_the_cache(cache, packing):
    assert packing.restart.exists()
    assert {f.name for f in packing.folder.iterdir()} >= {"in.prepare", "log.prepare"}
    assert packing.summary["ke_grain"] < SMALL.ke_tol
    assert packing.layer_depth > 2.0
    again = ensure_packing(replace(SMALL, V0=0.3, kappa=10.0, t_end=7.0), cache)
    assert not again.prepared_now and again.folder == packing.folder
    assert find_packing(replace(SMALL, seed=2), cache) is None
    assert not [f for f in cache.iterdir() if f.name.startswith(".")]


def test_the_settled_area_fraction_matches_a_prepared_packing(packing):
    """The estimate behind the grains check (test_md_validation), against the small packing's
    measured layer."""
    assert SMALL.layer_depth_estimate == pytest.approx(packing.layer_depth, rel=0.1)


def test_cli_md_writes_a_run_file_that_analyze_reads(cache, packing, tmp_path, capsys):
    out = tmp_path / "run.h5"
    run_md_process(SMALL, cache, out)
    run = read_run(out)
    p = SMALL
    assert run.model == "md" and run.complete
    assert len(run.series.t) == p.n_steps // p.n_series + 1
    assert np.diff(run.series.t) == pytest.approx(p.n_series * p.time_step)
    for key in ("m", "kappa", "V0", "V_tr"):
        assert key in run.parameters
    assert run.attrs["packing_prepared_now"] == 0  # the fixture's packing was reused
    assert "read_restart" in run.attrs["deck"]
    h = run.series.extra["plate_height"]
    assert np.abs(h - h[0]).max() < 0.05  # the plate rests on the layer
    prof = run.profiles
    assert prof.rho.shape == (len(prof.t), len(prof.y)) and prof.v.shape == prof.rho.shape
    assert np.all((prof.rho >= 0) & (prof.rho <= 1))
    assert np.all(prof.y < 0) and np.all(np.diff(prof.y) < 0)
    # the mobilisation counts give the stored rho again at the MD's own tolerance, and at a
    # looser one fewer static contacts: those near the Coulomb limit count as sliding then
    assert prof.mobilisation.shape == (*prof.rho.shape, mobilisation.EDGES.size - 1)
    assert prof.rho_at(1e-9) == pytest.approx(prof.rho, abs=1e-6)
    assert np.all(prof.rho_at(1e-2) <= prof.rho + 1e-6)
    assert prof.mobilisation.sum() > 0 and prof.mobilisation[..., 1:-1].sum() > 0
    capsys.readouterr()
    assert main(["analyze", str(out), "--json"]) == 0
    assert '"model": "md"' in capsys.readouterr().out


def test_spring_plate_and_stress_obey_the_equation_of_motion(cache, packing, tmp_path):
    """Sampled every step: F = kappa Delta, Delta = V0 t - x, and m dV/dt = sigma + F,
    integrated with the trapezoid rule as velocity Verlet does (Eq. 1 of the paper)."""
    p = replace(SMALL, t_end=0.05, series_interval=SMALL.time_step)
    s = run_md_process(p, cache, tmp_path / "eom.h5").series
    assert p.n_series == 1 and s.F[0] == pytest.approx(0.0, abs=1e-12)  # starts unloaded
    assert s.F == pytest.approx(p.kappa * s.Delta, abs=1e-12)
    assert s.Delta == pytest.approx(p.V0 * s.t - s.x, abs=1e-9)
    impulse = np.concatenate(
        [
            [0.0],
            np.cumsum(
                0.5 * np.diff(s.t) * (s.F + s.sigma)[1:] + 0.5 * np.diff(s.t) * (s.F + s.sigma)[:-1]
            ),
        ]
    )
    momentum = p.m * (s.V - s.V[0])
    assert np.abs(momentum - impulse).max() < 1e-6 * np.abs(p.m * s.V).max() + 1e-12
    assert np.abs(s.sigma).max() > 0.01  # the grains do hold the plate


def test_preload_starts_the_spring_at_a_fraction_of_the_plate_weight(cache, packing, tmp_path):
    p = replace(SMALL, preload=0.3, V0=0.0, t_end=0.02)
    s = run_md_process(p, cache, tmp_path / "preload.h5").series
    assert s.F[0] == pytest.approx(0.3 * p.m)
    assert s.Delta == pytest.approx(p.Delta0 - s.x, abs=1e-9)


def test_runs_at_other_speeds_start_from_the_same_packing(cache, packing, tmp_path):
    a = run_md_process(replace(SMALL, V0=0.02, t_end=0.05), cache, tmp_path / "a.h5").series
    b = run_md_process(replace(SMALL, V0=0.2, t_end=0.05), cache, tmp_path / "b.h5").series
    assert a.extra["plate_height"][0] == b.extra["plate_height"][0]
    assert a.x[0] == pytest.approx(0.0, abs=1e-12) and b.x[0] == pytest.approx(0.0, abs=1e-12)
    assert a.Delta[-1] < b.Delta[-1]


def test_two_mpi_ranks_follow_the_serial_run(cache, packing, tmp_path):
    p = replace(SMALL, t_end=0.1)
    serial = run_md_process(p, cache, tmp_path / "serial.h5")
    two = run_md_process(p, cache, tmp_path / "np2.h5", "--np", "2")
    assert two.attrs["mpi_ranks"] == 2 and serial.attrs["mpi_ranks"] == 1
    # the ranks sum forces in another order, so the runs agree closely, not bit for bit
    assert two.series.x == pytest.approx(serial.series.x, abs=1e-8)
    assert two.series.F == pytest.approx(serial.series.F, abs=1e-8)
    assert two.profiles.rho == pytest.approx(serial.profiles.rho, abs=1e-6)
    assert two.profiles.rho_at(1e-2) == pytest.approx(serial.profiles.rho_at(1e-2), abs=1e-6)
    # the surface rows are sums over the ranks' shares
    assert two.surface.vx == pytest.approx(serial.surface.vx, abs=1e-6, nan_ok=True)
    assert two.surface.participation == pytest.approx(serial.surface.participation, rel=1e-5)
    assert two.surface.plate_stuck.tolist() == serial.surface.plate_stuck.tolist()


def test_the_surface_rows_follow_the_plate_and_its_grains(cache, packing, tmp_path):
    """One row per contact sample; the grains touching the plate are the ones it rests on
    (of the order of one per plate disk, Lx / 2 of them), at least as many as those stuck to
    it; their x force on the plate is the series' sigma; the surface layer moves no faster
    than the plate, which drags it."""
    p = replace(SMALL, t_end=0.5, V0=0.5)
    run = run_md_process(p, cache, tmp_path / "surface.h5")
    surface = run.surface
    steps = np.minimum(np.arange(1, -(-p.n_steps // p.n_sample) + 1) * p.n_sample, p.n_steps)
    assert surface.vx.shape == (steps.size, round(p.Lx / 2))  # a row per chunk, the last short
    assert surface.t == pytest.approx(steps * p.time_step)
    assert np.all(surface.plate_stuck <= surface.plate_grains)
    assert 0.2 * p.Lx / 2 < surface.plate_grains.mean() < 3 * p.Lx / 2
    assert np.all((surface.participation >= 1) & (surface.participation <= surface.plate_grains))
    # every contact on the plate counted: the grains' x force is the series' sigma, but for
    # the damping, which the contact compute forms from the full step's velocities and the
    # step from the half step's (up to 4e-5 of sigma's scale at the start, measured)
    sigma = np.interp(surface.t, run.series.t, run.series.sigma)
    assert surface.force == pytest.approx(sigma, abs=1e-4 * np.abs(sigma).max())
    V_plate = np.interp(surface.t, run.series.t, run.series.V)
    assert np.nanmean(surface.vx, axis=1).max() <= 1.2 * V_plate.max() + 0.01


@pytest.mark.slow
def test_openmp_threads_run_from_their_own_packing(cache, tmp_path, monkeypatch):
    """A run with threads prepares (and then finds) a packing of its own, the /omp pair
    style's, beside the plain one of the same scene: LAMMPS restores the contact history
    only into the variant that wrote it. A shallow scene (60 grains, Lx = 20) keeps the
    preparation with threads short. Slow: two threads need two free cores (13 s here; with
    another process holding a core, 146 s with OpenMP's spinning threads, 31 s with passive
    waiting)."""
    monkeypatch.setenv("OMP_WAIT_POLICY", "PASSIVE")  # the threads sleep at barriers
    tiny = replace(SMALL, grains=60, Lx=20.0, t_end=0.05)
    plain = ensure_packing(tiny, cache)
    run = run_md_process(tiny, cache, tmp_path / "omp.h5", "--threads", "2")
    assert run.attrs["omp_threads"] == 2 and run.attrs["pair_style_variant"] == "omp"
    omp = find_packing(tiny, cache, threads=2)
    assert omp is not None and omp.summary["style_variant"] == "omp"
    assert run.attrs["packing_key"] == omp.key != plain.key
    assert 0.9 < run.attrs["contact_history_restored"] <= 1.0 + 1e-6


def test_a_second_sheared_run_in_one_process_is_refused(cache, packing):
    """LAMMPS would silently drop the contact history; run_md says so instead."""
    script = (
        "import sys; from stickslip.orchestrate.packing import find_packing; "
        "from stickslip.orchestrate.parameters import MDParameters; "
        "from stickslip.orchestrate.shear import run_md; "
        "p = MDParameters(grains=120, Lx=40.0, ke_tol=1e-5, settle_chunk=1.0, t_end=0.01); "
        "pk = find_packing(p, sys.argv[1]); run_md(p, pk); print('first run done'); "
        "run_md(p, pk)"
    )
    done = subprocess.run(
        [sys.executable, "-c", script, str(cache)], capture_output=True, text=True, timeout=300
    )
    assert done.returncode != 0 and "first run done" in done.stdout
    assert "did not restore the contact history" in done.stderr


def test_lammps_errors_carry_lammps_message():
    with Engine() as engine, pytest.raises(LammpsError) as err:
        engine.command("pair_style no_such_style")
    assert "Unrecognized pair style 'no_such_style'" in str(err.value)
    assert err.value.command == "pair_style no_such_style"


def test_bad_parameters_stop_md_before_any_work(tmp_path, capsys):
    cache = tmp_path / "cache"
    out = tmp_path / "run.h5"
    code = main(["md", "--grains", "5", "--dt", "0.01", "--cache", str(cache), "--out", str(out)])
    assert code == 2
    err = capsys.readouterr().err
    assert "grains = 5 is outside the valid range [10, 100000]" in err
    assert "dt = 0.01 is outside the valid range" in err and "t_c/25" in err
    assert not cache.exists() and not out.exists()
    assert main(["md", "--np", "0", "--out", str(out)]) == 2
    assert "np = 0" in capsys.readouterr().err
