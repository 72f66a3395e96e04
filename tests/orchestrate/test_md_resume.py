"""Checkpoints, ``--resume`` and ``--from-state`` on the small scene (120 grains, Lx = 40).

Every run goes in a process of its own (LAMMPS restores contact history only into the first
granular pair style of a process). The sliding scene (V0 = 1, kappa = 500: the plate's
period on its spring 2 pi sqrt(m/kappa) = 1.3) slides steadily after t ~ 5; over four runs
that parted ways (other checkpoint intervals) the means and spreads of V and sigma scattered
less than their block standard errors (at V0 = 0.5 the spread of V switched between 0.08 and
0.23 from run to run, far beyond its block error: not a scene for this comparison).
"""

import math
import shutil
import signal
import subprocess
from dataclasses import replace

import numpy as np
import pytest

from stickslip.analysis.agreement import discrepancy, window_statistics
from stickslip.core.runformat import read_run
from stickslip.orchestrate.checkpoint import Checkpoint

SLIDING = {"V0": 1.0, "kappa": 500.0}


def run(command: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run(command, capture_output=True, text=True, timeout=600)


def restart_files(run_file) -> list[str]:
    return sorted(f.name for f in run_file.parent.glob(f"{run_file.name}.*.restart"))


def interrupt(command, run_file, p, stop_hook, restart_every: int, k: int = 1) -> float:
    """Run ``command`` (checkpoints every ``restart_every`` steps), SIGTERMed by itself after
    its ``k``-th checkpoint (launch's test hook); the run file must end one contact sample
    later, at the stop's checkpoint. Returns that time."""
    done = subprocess.run(
        command, capture_output=True, text=True, timeout=600, env=stop_hook.env(k, "SIGTERM")
    )
    assert done.returncode == 128 + signal.SIGTERM, done.stderr
    step = stop_hook.stop_step(p, restart_every, k)
    cut = read_run(run_file)
    assert not cut.complete and Checkpoint.from_json(cut.attrs["checkpoint_json"]).step == step
    assert len(cut.series.t) == step // p.n_series + 1
    assert cut.series.t[-1] == pytest.approx(step * p.time_step, rel=1e-9)
    return float(cut.series.t[-1])


def test_an_interrupted_run_goes_on_where_it_stopped(small, md_command, stop_hook, tmp_path):
    """The joined run has the uninterrupted run's times, rows and profile times; it is that
    run up to the cut (same seed, same checkpoints) and stays within 1e-4 of it for a while
    after it (a run without its contact history would be ~1e-2 off within 0.05)."""
    p = replace(small, t_end=3.0, **SLIDING)
    every = ["--restart-every", "2000"]
    whole_file, joined_file = tmp_path / "whole.h5", tmp_path / "joined.h5"
    assert run(md_command(p, "--out", str(whole_file), *every)).returncode == 0
    # stopped after the first checkpoint (2 contact samples), at 3 samples of 300
    t_cut = interrupt(
        md_command(p, "--out", str(joined_file), *every), joined_file, p, stop_hook, 2000
    )
    done = run(md_command(None, "--resume", str(joined_file)))
    assert done.returncode == 0, done.stderr
    whole, joined = read_run(whole_file), read_run(joined_file)
    assert joined.complete and list(joined.attrs["resumed_at_t"]) == [t_cut]
    # LAMMPS's steps and the load while they ran go on from the checkpoint
    for r in (whole, joined):
        assert r.attrs["steps_run"] == p.n_steps and r.attrs["cores"] >= 1
        assert 0 < r.attrs["load_average_mean"] <= r.attrs["load_average_max"]
    a, b = whole.series, joined.series
    assert np.array_equal(a.t, b.t)  # no row lost or repeated at the join
    assert np.array_equal(whole.profiles.t, joined.profiles.t)
    # the surface rows go on from the checkpoint: one per sample, the same up to the cut
    assert np.array_equal(whole.surface.t, joined.surface.t)
    kept = joined.surface.t <= t_cut
    assert np.array_equal(whole.surface.plate_stuck[kept], joined.surface.plate_stuck[kept])
    # the driver and the spring went on: Delta = Delta0 + V0 t - x holds across the join
    assert b.Delta == pytest.approx(p.Delta0 + p.V0 * b.t - b.x, abs=1e-9)
    assert b.F == pytest.approx(p.kappa * b.Delta, abs=1e-9)
    before = b.t <= t_cut
    assert np.array_equal(a.x[before], b.x[before]) and np.array_equal(a.V[before], b.V[before])
    after = (b.t > t_cut) & (b.t <= t_cut + 0.05)
    assert np.abs(b.x - a.x)[after].max() < 1e-4
    assert np.abs(b.V - a.V)[after].max() < 1e-3
    assert np.abs(b.sigma - a.sigma)[after].max() < 0.05 * np.abs(a.sigma[after]).max()
    # one restart file stays, the final state, and the run file names it
    ckpt = Checkpoint.from_json(joined.attrs["checkpoint_json"])
    assert restart_files(joined_file) == [f"joined.h5.{p.n_steps}.restart"] == [ckpt.restart]
    assert not [f for f in tmp_path.iterdir() if f.name.startswith(".")]


COMPARED = [("sigma", "mean"), ("sigma", "spread"), ("V", "mean")]


def assert_same_statistics(a, b, quantities, t_min: float = 5.0) -> None:
    """Each (series, "mean" or "spread") of runs ``a`` and ``b`` over t >= t_min agrees
    within three combined standard errors; the runs have parted ways (not bit for bit)."""
    assert np.abs(a.series.x - b.series.x)[-100:].min() > 1e-6
    for name, what in quantities:
        sa, sb = window_statistics(a, name, t_min), window_statistics(b, name, t_min)
        d_mean, d_spread = discrepancy(sa, sb)
        assert (d_mean if what == "mean" else d_spread) <= 3.0, (what, sa, sb)


def joined_and_whole(p, md_command, stop_hook, folder, t_cut_min: float):
    """The run ``p`` uninterrupted, and stopped after its first checkpoint at or after
    t_cut_min, then resumed."""
    whole_file, joined_file = folder / "whole.h5", folder / "joined.h5"
    assert run(md_command(p, "--out", str(whole_file))).returncode == 0
    command = md_command(p, "--out", str(joined_file), "--restart-every", "5000")
    k = math.ceil(t_cut_min / (stop_hook.every(p, 5000) * p.time_step))
    t_cut = interrupt(command, joined_file, p, stop_hook, 5000, k)
    assert t_cut_min <= t_cut < p.t_end - 5.0  # a sliding window on either side of the cut
    assert run(md_command(None, "--resume", str(joined_file))).returncode == 0
    return read_run(whole_file), read_run(joined_file)


def test_the_joined_run_has_the_statistics_of_an_uninterrupted_one(
    small, md_command, stop_hook, tmp_path
):
    """After the join the runs part ways, but sigma's mean and spread and V's mean over the
    sliding window agree within three standard errors. (V's spread is not compared: from run
    to run it scattered by more than its block error, docs/md.md.)"""
    p = replace(small, t_end=25.0, **SLIDING)
    whole, joined = joined_and_whole(p, md_command, stop_hook, tmp_path, 10.0)
    assert_same_statistics(whole, joined, COMPARED)
    assert window_statistics(joined, "V", 5.0).mean.mean == pytest.approx(p.V0, rel=0.05)


@pytest.fixture(scope="module")
def larger(small, small_cache):
    """300 grains under Lx = 30 (a layer 10 d_p deep), sliding."""
    from stickslip.orchestrate.packing import ensure_packing

    p = replace(small, grains=300, Lx=30.0, t_end=25.0, **SLIDING)
    ensure_packing(p, small_cache)
    return p


def test_a_new_run_starts_from_another_runs_final_state(small, md_command, tmp_path):
    """--from-state: t and x start at 0, the plate, the grains and the spring's deflection
    are those of the other run's end (no jump to a preload), and V0 is the new one."""
    source_file, new_file = tmp_path / "fast.h5", tmp_path / "slow.h5"
    done = run(md_command(replace(small, t_end=1.0, **SLIDING), "--out", str(source_file)))
    assert done.returncode == 0, done.stderr
    source = read_run(source_file)
    done = run(
        md_command(
            None,
            "--from-state",
            str(source_file),
            "--V0",
            "0.05",
            "--t-end",
            "0.2",
            "--out",
            str(new_file),
        )
    )
    assert done.returncode == 0, done.stderr
    new = read_run(new_file)
    s, n = source.series, new.series
    assert n.t[0] == 0.0 and n.x[0] == pytest.approx(0.0, abs=1e-12)
    assert n.V[0] == pytest.approx(s.V[-1], rel=1e-12)
    assert n.extra["plate_height"][0] == pytest.approx(s.extra["plate_height"][-1], rel=1e-12)
    assert n.Delta[0] == pytest.approx(s.Delta[-1], abs=1e-9)
    assert n.F[0] == pytest.approx(s.F[-1], abs=1e-8)
    assert n.sigma[0] == pytest.approx(s.sigma[-1], rel=0.02)  # the grains hold as before
    q = new.parameters
    assert (q["V0"], q["kappa"], q["Delta0"]) == (0.05, 500.0, pytest.approx(s.Delta[-1]))
    assert n.Delta == pytest.approx(q["Delta0"] + 0.05 * n.t - n.x, abs=1e-9)
    assert new.attrs["from_state"] == str(source_file)
    assert new.attrs["from_state_t"] == s.t[-1]
    assert new.attrs["contact_history_restored"] == pytest.approx(1.0, abs=1e-3)
    assert restart_files(source_file) == [f"fast.h5.{source.parameters['n_steps']}.restart"]


def test_resume_refuses_other_parameters_and_a_wrong_or_missing_restart(
    small, md_command, stop_hook, tmp_path
):
    p = replace(small, t_end=20.0, **SLIDING)
    out, other = tmp_path / "cut.h5", tmp_path / "other.h5"
    interrupt(md_command(p, "--out", str(out), "--restart-every", "2000"), out, p, stop_hook, 2000)
    done = run(md_command(None, "--resume", str(out), "--V0", "0.2", "--kappa", "500.0"))
    assert done.returncode == 2
    assert "V0 = 0.2 differs from V0 = 1.0" in done.stderr and "kappa" not in done.stderr
    done = run(md_command(None, "--resume", str(out), "--threads", "2"))
    assert done.returncode == 2 and "threads = 2: " in done.stderr  # another pair style
    new = tmp_path / "new.h5"
    done = run(
        md_command(
            None,
            "--from-state",
            str(out),
            "--preload",
            "0.2",
            "--grains",
            "121",
            "--V0",
            "0.1",
            "--out",
            str(new),
        )
    )
    assert done.returncode == 2 and not new.exists()
    assert "preload = 0.2 differs" in done.stderr and "grains = 121 differs" in done.stderr
    assert "V0" not in done.stderr  # a new run from a state may take another V0
    # a restart file of another step under the checkpoint's name: refused after reading it
    interrupt(
        md_command(p, "--out", str(other), "--restart-every", "4000"), other, p, stop_hook, 4000, 3
    )
    (restart,) = [f for f in tmp_path.iterdir() if f.name.startswith("cut.h5.")]
    (foreign,) = [f for f in tmp_path.iterdir() if f.name.startswith("other.h5.")]
    shutil.copy(foreign, restart)
    done = run(md_command(None, "--resume", str(out)))
    assert done.returncode == 1 and "does not belong to" in done.stderr
    assert "Traceback" not in done.stderr
    restart.unlink()
    done = run(md_command(None, "--resume", str(out)))
    assert done.returncode == 2 and f"its restart file {restart} is missing" in done.stderr
    assert not read_run(out).complete  # the refusals left the run file as it was


@pytest.mark.slow
def test_two_mpi_ranks_give_the_statistics_of_one(larger, md_command, tmp_path):
    """Two ranks sum forces in another order: the runs part ways, their sliding statistics
    (sigma's mean and spread, V's mean) agree within three standard errors."""
    one_file, two_file = tmp_path / "one.h5", tmp_path / "two.h5"
    assert run(md_command(larger, "--out", str(one_file))).returncode == 0
    assert run(md_command(larger, "--out", str(two_file), "--np", "2")).returncode == 0
    one, two = read_run(one_file), read_run(two_file)
    assert two.attrs["mpi_ranks"] == 2
    assert_same_statistics(one, two, COMPARED)
