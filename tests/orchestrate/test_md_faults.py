"""Faults of a running ``stickslip md`` on the small scene: kill -9, SIGINT and SIGTERM (on one
rank and on two), and a LAMMPS error in the middle of the run.

After each, the run file is a whole run file (``analysis.load_run`` reads it), holds the run
up to its last checkpoint and says it is incomplete, and ``--resume`` finishes the run into
one series as long as an uninterrupted one. The runs start in a session of their own, so that
a signal to their process group reaches no one else.
"""

import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from stickslip.analysis import load_run
from stickslip.orchestrate.checkpoint import Checkpoint

LONG = {"V0": 0.5, "kappa": 50.0, "t_end": 5.0}  # ~1.5 s to run: it is stopped long before


def start(command: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )


def assert_a_valid_partial_run(run_file: Path, p) -> float:
    """The run file after a stop: readable, incomplete, its series and its restart file end
    at the same step; no temporaries left. Returns its last time."""
    run = load_run(run_file)
    assert not run.complete
    ckpt = Checkpoint.from_json(run.attrs["checkpoint_json"])
    assert ckpt.path(run_file).is_file()
    assert len(run.series.t) == ckpt.step // p.n_series + 1  # every output up to the stop
    assert run.series.t[-1] == pytest.approx(ckpt.step * p.time_step, rel=1e-9)
    assert np.all(np.diff(run.series.t) > 0)
    assert len(run.profiles.t) == ckpt.step // (p.n_sample * p.samples_per_profile)
    assert not [f for f in run_file.parent.iterdir() if f.name.startswith(".")]
    return float(run.series.t[-1])


def assert_resumes_to_the_end(md_command, run_file: Path, p, *extra: str) -> None:
    done = subprocess.run(
        md_command(None, "--resume", str(run_file), *extra),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    run = load_run(run_file)
    s = run.series
    assert run.complete and len(s.t) == p.n_steps // p.n_series + 1
    assert np.diff(s.t) == pytest.approx(p.n_series * p.time_step)  # no gap, no repeat
    assert s.Delta == pytest.approx(p.Delta0 + p.V0 * s.t - s.x, abs=1e-9)
    assert np.abs(np.diff(s.x)).max() <= 1.5 * np.abs(s.V).max() * p.n_series * p.time_step
    restarts = list(run_file.parent.glob(f"{run_file.name}.*.restart"))
    assert [f.name for f in restarts] == [f"{run_file.name}.{p.n_steps}.restart"]


def test_kill_9_then_resume_finishes_the_run(small, md_command, wait_for_checkpoint, tmp_path):
    p = replace(small, **LONG)
    out = tmp_path / "killed.h5"
    proc = start(md_command(p, "--out", str(out), "--restart-every", "2000"))
    wait_for_checkpoint(proc, out, 3 * 2000)
    proc.kill()
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    run = load_run(out)  # the last checkpoint's run file, whole
    assert not run.complete
    stale = sorted(tmp_path.glob("killed.h5.*.restart"))  # maybe a newer, unnamed one too
    assert Checkpoint.from_json(run.attrs["checkpoint_json"]).path(out) in stale
    assert_resumes_to_the_end(md_command, out, p)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_sigint_and_sigterm_end_the_run_cleanly(
    signum, small, md_command, wait_for_checkpoint, tmp_path
):
    p = replace(small, **LONG)
    out = tmp_path / "stopped.h5"
    proc = start(md_command(p, "--out", str(out), "--restart-every", "2000"))
    wait_for_checkpoint(proc, out)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signum
    assert f"stopped by {signal.Signals(signum).name}" in err and "--resume" in err
    t_stop = assert_a_valid_partial_run(out, p)
    assert t_stop < p.t_end / 2
    assert_resumes_to_the_end(md_command, out, p)


def _rank_zero_of(run_file: Path) -> int:
    """Process id of MPI rank 0 of the run writing ``run_file`` (Linux /proc)."""
    for entry in Path("/proc").iterdir():
        try:
            cmdline = (entry / "cmdline").read_bytes().split(b"\0")
            env = (entry / "environ").read_bytes().split(b"\0")
        except (OSError, ValueError):
            continue
        if str(run_file).encode() in cmdline and b"PMI_RANK=0" in env:
            return int(entry.name)
    raise AssertionError("no MPI rank 0 found")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="finds rank 0 through /proc")
@pytest.mark.parametrize(
    "how",
    [
        "SIGTERM to the launcher",
        "SIGTERM to rank 0",
        pytest.param("Ctrl-C", marks=pytest.mark.slow),
        pytest.param("kill -9 of the launcher", marks=pytest.mark.slow),
    ],
)
def test_signals_to_a_two_rank_run_keep_its_file(
    how, small, md_command, wait_for_checkpoint, tmp_path
):
    """With --np 2 the launcher forwards SIGINT/SIGTERM to mpirun as SIGTERM, mpirun to the
    ranks, and the ranks stop at the same chunk; a launcher killed outright takes its ranks
    down the same way (they get SIGTERM when it dies). The run then resumes on one rank."""
    p = replace(small, **LONG)
    out = tmp_path / "two.h5"
    proc = start(md_command(p, "--out", str(out), "--restart-every", "2000", "--np", "2"))
    wait_for_checkpoint(proc, out)
    if how == "SIGTERM to the launcher":
        proc.send_signal(signal.SIGTERM)
    elif how == "SIGTERM to rank 0":
        os.kill(_rank_zero_of(out), signal.SIGTERM)
    elif how == "Ctrl-C":
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.kill()
    proc.communicate(timeout=60)
    expected = {"Ctrl-C": 128 + signal.SIGINT, "kill -9 of the launcher": -signal.SIGKILL}
    assert proc.returncode == expected.get(how, 128 + signal.SIGTERM)
    deadline = time.monotonic() + 60
    while subprocess.run(["pgrep", "-f", str(out)], capture_output=True).returncode == 0:
        assert time.monotonic() < deadline, "ranks still running"
        time.sleep(0.1)
    t_stop = assert_a_valid_partial_run(out, p)
    assert t_stop < p.t_end / 2
    assert_resumes_to_the_end(md_command, out, p)


INJECT = """
import sys
from stickslip.orchestrate import engine
command, chunks = engine.Engine.command, []

def faulty(self, text):
    if text.startswith("run ") and not text.startswith("run 0"):
        chunks.append(text)
        if len(chunks) == 4:  # before the 4th chunk: throw the grains down through the floor
            command(self, "velocity grains set NULL -2000 NULL units box")
    command(self, text)

engine.Engine.command = faulty
from stickslip.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_a_lammps_error_mid_run_ends_with_lammps_message(small, md_command, tmp_path):
    """LAMMPS's own error comes out as one line, without a traceback; the run file is the
    last checkpoint before the error, whole, and it resumes."""
    p = replace(small, V0=0.5, kappa=50.0, t_end=1.0)
    out = tmp_path / "broken.h5"
    command = md_command(p, "--out", str(out), "--restart-every", "2000")
    command[1:3] = ["-c", INJECT]  # python -c INJECT md ... instead of python -m stickslip.cli
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 1
    assert "stickslip md: error: LAMMPS: ERROR" in done.stderr and "Lost atoms" in done.stderr
    assert "Traceback" not in done.stderr
    assert_a_valid_partial_run(out, p)
    assert load_run(out).series.t[-1] < 3 * p.n_sample * p.time_step + 1e-9
    assert_resumes_to_the_end(md_command, out, p)
