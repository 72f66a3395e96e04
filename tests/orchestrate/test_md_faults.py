"""Faults of a running ``stickslip md`` on the small scene: kill -9, SIGINT and SIGTERM (on one
rank and on two), and a LAMMPS error in the middle of the run.

The signals are sent by the run itself, through launch's test hook
(``STICKSLIP_TEST_SIGNAL_AFTER_CHECKPOINT``): rank 0 sends one right after the run file of its
k-th checkpoint is written, so every stop lands at a known step and the tests assert on the
steps and times in the files, not on the clock. After each fault, the run file is a whole
run file (``analysis.load_run`` reads it), ends at exactly that step with its restart file
and says it is incomplete, and ``--resume`` finishes the run into one series as long as an
uninterrupted one. The runs start in a session of their own, so that a signal to their
process group reaches no one else.
"""

import signal
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from stickslip.analysis import load_run
from stickslip.orchestrate.checkpoint import Checkpoint

LONG = {"V0": 0.5, "kappa": 50.0, "t_end": 1.0}  # 12,600 steps: stopped at 3,024 or 6,048
EVERY = 2000  # --restart-every: a checkpoint every 2 contact samples (2,016 steps)


def run_stopped(command: list[str], env: dict) -> subprocess.CompletedProcess:
    """Run ``command`` to its end (its signal included) in a session of its own."""
    return subprocess.run(
        command, capture_output=True, text=True, timeout=600, env=env, start_new_session=True
    )


def assert_a_valid_partial_run(run_file: Path, p, step: int) -> float:
    """The run file after a stop: readable, incomplete, its series and its checkpoint end at
    ``step``; no temporaries left. Returns its last time."""
    run = load_run(run_file)
    assert not run.complete
    ckpt = Checkpoint.from_json(run.attrs["checkpoint_json"])
    assert ckpt.step == step and ckpt.path(run_file).is_file()
    assert len(run.series.t) == step // p.n_series + 1  # every output up to the stop
    assert run.series.t[-1] == pytest.approx(step * p.time_step, rel=1e-9)
    assert np.all(np.diff(run.series.t) > 0)
    assert len(run.profiles.t) == step // (p.n_sample * p.samples_per_profile)
    assert not [f for f in run_file.parent.iterdir() if f.name.startswith(".")]
    return float(run.series.t[-1])


def checkpoint_steps_of(run_file: Path) -> list[int]:
    """Steps of the restart files beside ``run_file``."""
    return sorted(
        int(f.name.split(".")[-2]) for f in run_file.parent.glob(f"{run_file.name}.*.restart")
    )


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


def test_kill_9_then_resume_finishes_the_run(small, md_command, stop_hook, tmp_path):
    """Killed between writing the third checkpoint's run file and removing the second's
    restart file: the run file is that checkpoint's, whole; the stale restart file stays
    until the resumed run removes it."""
    p = replace(small, **LONG)
    out = tmp_path / "killed.h5"
    command = md_command(p, "--out", str(out), "--restart-every", str(EVERY))
    done = run_stopped(command, stop_hook.env(3, "SIGKILL"))
    assert done.returncode == -signal.SIGKILL
    third = stop_hook.checkpoint_step(p, EVERY, 3)
    assert_a_valid_partial_run(out, p, third)
    assert checkpoint_steps_of(out) == [stop_hook.checkpoint_step(p, EVERY, 2), third]
    assert_resumes_to_the_end(md_command, out, p)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_sigint_and_sigterm_end_the_run_cleanly(signum, small, md_command, stop_hook, tmp_path):
    """The signal asks for a stop at the end of the chunk: the run ends one contact sample
    after the checkpoint it came after, with a checkpoint there (the older one removed)."""
    p = replace(small, **LONG)
    out = tmp_path / "stopped.h5"
    name = signal.Signals(signum).name
    command = md_command(p, "--out", str(out), "--restart-every", str(EVERY))
    done = run_stopped(command, stop_hook.env(1, name))
    assert done.returncode == 128 + signum
    step = stop_hook.stop_step(p, EVERY, 1)
    t_stop = assert_a_valid_partial_run(out, p, step)
    assert f"stopped by {name} at t = {t_stop:g}: " in done.stderr and "--resume" in done.stderr
    assert checkpoint_steps_of(out) == [step]
    assert_resumes_to_the_end(md_command, out, p)


TWO_RANK_FAULTS = {
    # how: (signal, target of the hook, exit status of the launcher, signal rank 0 caught)
    "SIGTERM to the launcher": ("SIGTERM", "launcher", 128 + signal.SIGTERM, "SIGTERM"),
    "SIGTERM to rank 0": ("SIGTERM", "self", 128 + signal.SIGTERM, "SIGTERM"),
    # Ctrl-C reaches rank 0 twice, the group's SIGINT and mpirun's SIGTERM forwarded: the
    # first to arrive is the one it reports (mostly the group's; CI once saw mpirun's first)
    "Ctrl-C": ("SIGINT", "group", 128 + signal.SIGINT, "SIGINT|SIGTERM"),
    "kill -9 of the launcher": ("SIGKILL", "launcher", -signal.SIGKILL, "SIGTERM"),
}


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG, pgrep")
@pytest.mark.parametrize("how", list(TWO_RANK_FAULTS))
def test_signals_to_a_two_rank_run_keep_its_file(how, small, md_command, stop_hook, tmp_path):
    """With --np 2 the launcher forwards SIGINT/SIGTERM to mpirun as SIGTERM, mpirun to the
    ranks, and the ranks stop at the same chunk; a launcher killed outright takes its ranks
    down the same way (they get SIGTERM when it dies). Whichever way the signal goes, the
    ranks stop one chunk after the checkpoint it came after. The run then resumes on one
    rank."""
    name, target, status, caught = TWO_RANK_FAULTS[how]
    p = replace(small, **LONG)
    out = tmp_path / "two.h5"
    command = md_command(p, "--out", str(out), "--restart-every", str(EVERY), "--np", "2")
    done = run_stopped(command, stop_hook.env(1, name, target))  # (ends when its pipes close)
    assert done.returncode == status, done.stderr
    # the ranks and mpirun held the launcher's output pipes: they have ended too
    assert subprocess.run(["pgrep", "-f", str(out)], capture_output=True).returncode == 1
    step = stop_hook.stop_step(p, EVERY, 1)
    t_stop = assert_a_valid_partial_run(out, p, step)
    assert load_run(out).attrs["mpi_ranks"] == 2
    said = [f"stopped by {name} at t = {t_stop:g}: " in done.stderr for name in caught.split("|")]
    assert any(said), done.stderr
    assert checkpoint_steps_of(out) == [step]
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


def test_a_lammps_error_mid_run_ends_with_lammps_message(small, md_command, stop_hook, tmp_path):
    """LAMMPS's own error comes out as one line, without a traceback; the run file is the
    last checkpoint before the error (after the 2nd chunk; the 4th failed), whole, and it
    resumes."""
    p = replace(small, **LONG)
    out = tmp_path / "broken.h5"
    command = md_command(p, "--out", str(out), "--restart-every", str(EVERY))
    command[1:3] = ["-c", INJECT]  # python -c INJECT md ... instead of python -m stickslip.cli
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 1
    assert "stickslip md: error: LAMMPS: ERROR" in done.stderr and "Lost atoms" in done.stderr
    assert "Traceback" not in done.stderr
    assert stop_hook.checkpoint_step(p, EVERY, 1) == 2 * p.n_sample
    assert_a_valid_partial_run(out, p, stop_hook.checkpoint_step(p, EVERY, 1))
    assert_resumes_to_the_end(md_command, out, p)
