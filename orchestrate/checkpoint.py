"""Checkpoints of a sheared run: LAMMPS restart files beside the run file, and the record in
the run file that ties the two together.

A checkpoint at step N is the restart file ``RUN.h5.N.restart`` (every atom, the contact
history, and the driver's ``fix move`` origin) plus the run file rewritten with everything up
to step N, ``complete`` False, and the attribute ``checkpoint_json`` describing the restart
file (:class:`Checkpoint`). They are written in this order, each atomically (a temporary name,
then a rename), and only then is the previous restart file deleted: whenever the process is
killed, the run file names a restart file that exists and holds the same step. A finished
run keeps its last checkpoint, its final state, which ``stickslip md --from-state`` starts
a new run from.

LAMMPS restores a restart file's contact history only into the first granular pair style of
a process (:mod:`stickslip.orchestrate.packing`), so a run continues (``--resume``) in a fresh
process.
What LAMMPS does not store is re-created by the shearing deck: the fixes (the rigid plate
included), and the two offsets of the spring and of x, which the checkpoint carries.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

from stickslip.core.runformat import Run, RunFileError, read_run
from stickslip.orchestrate import mpi
from stickslip.orchestrate.engine import Engine
from stickslip.orchestrate.parameters import MDParameters

ATTRIBUTE = "checkpoint_json"
FIRST_DRIVE_FIX = "drive"


class CheckpointError(ValueError):
    """A run file cannot be continued (or started from); the one-line message says why."""


@dataclass(frozen=True)
class Checkpoint:
    """What the run file records about its latest restart file.

    Attributes
    ----------
    restart : str
        File name of the restart, in the run file's folder.
    step : int
        Its time step; t = step dt is the run file's last series time.
    ft_sum : float
        LAMMPS's sum of the contacts' tangential forces at that step (``c_ft_sum``): after
        reading the file the deck's step-0 check compares it, to tell whether the contact
        history came back.
    x_start : float
        The plate's x centre of mass at t = 0 of the run (x is measured from it) [d_p].
    x_rest : float
        The spring's rest offset, driver x - plate x - Delta0 at t = 0 [d_p].
    drive_fix : str
        ID of the driver's ``fix move``, under which the restart file keeps its origin.
    profile_counts : list
        The profile being accumulated (4 rows of per-bin counts, summed over ranks, see
        :class:`stickslip.orchestrate.profiles.ProfileAccumulator`), and ``profile_times`` its
        samples.
    """

    restart: str
    step: int
    ft_sum: float
    x_start: float
    x_rest: float
    drive_fix: str = FIRST_DRIVE_FIX
    profile_counts: list = field(default_factory=list)
    profile_times: list = field(default_factory=list)

    def to_json(self) -> str:
        return json.dumps(asdict(self))

    @classmethod
    def from_json(cls, text: str) -> Checkpoint:
        return cls(**json.loads(text))

    def path(self, run_file: Path) -> Path:
        """The restart file, beside ``run_file``."""
        return Path(run_file).parent / self.restart


def restart_name(run_file: Path, step: int) -> str:
    """``RUN.h5.<step>.restart`` for the run file RUN.h5."""
    return f"{Path(run_file).name}.{step}.restart"


def write_restart(eng: Engine, run_file: Path, step: int) -> str:
    """Write the LAMMPS state to ``restart_name(run_file, step)`` beside the run file.

    Call on every rank (``write_restart`` is collective; rank 0 writes the one file, under a
    temporary name that it then renames), between runs, right after a setup (``run 0 pre
    yes``): during a run LAMMPS keeps the contact history in its neighbour lists and copies it
    into the atoms, where ``write_restart`` finds it, only at a setup or reneighbouring. The
    file is written with ``noinit``: without it ``write_restart`` first rebuilds the ghost
    atoms (and moves atoms between ranks), then copies the history out of the neighbour list
    of the last setup, whose indices may then name other atoms: those contacts are saved
    under the wrong partner and come back without history (measured: 4 % of the tangential
    force on two ranks; 0.8 % in a serial packing, docs/md.md). Returns the file name.
    """
    name = restart_name(run_file, step)
    final = Path(run_file).parent / name
    tmp = final.with_name(f".{name}.tmp")
    eng.command(f"write_restart {tmp} noinit")
    if mpi.rank() == 0:
        os.replace(tmp, final)
    return name


def remove_stale(run_file: Path, keep: str | None) -> list[Path]:
    """Delete the restart files of ``run_file`` other than ``keep``, and their temporaries
    (rank 0, once the run file names ``keep``). Returns what was deleted."""
    run_file = Path(run_file)
    folder = run_file.parent
    found = list(folder.glob(f"{run_file.name}.*.restart"))
    found += list(folder.glob(f".{run_file.name}.*.restart.tmp"))
    stale = [f for f in found if f.name != keep]
    for f in stale:
        f.unlink(missing_ok=True)
    return stale


def latest(run: Run, run_file: Path) -> Checkpoint:
    """The run's latest checkpoint, checked against the run file and the disk.

    Raises
    ------
    CheckpointError
        If the run is not an MD run, has no checkpoint, its restart file is missing, or the
        checkpoint's time is not the run file's last series time.
    """
    if run.model != "md":
        raise CheckpointError(f"{run_file}: a {run.model!r} run, not an MD run")
    text = run.attrs.get(ATTRIBUTE)
    if not text or "md_parameters_json" not in run.attrs:
        raise CheckpointError(
            f"{run_file}: the run file records no restart file (written before checkpoints "
            "existed, or stopped before its first one)"
        )
    ckpt = Checkpoint.from_json(text)
    restart = ckpt.path(run_file)
    if not restart.is_file():
        raise CheckpointError(
            f"{run_file}: its restart file {restart} is missing (copy it beside the run file)"
        )
    dt = run.parameters["dt"]
    t_ckpt = ckpt.step * dt
    t_last = float(run.series.t[-1]) if len(run.series.t) else math.nan
    if not abs(t_last - t_ckpt) <= 0.5 * dt:
        raise CheckpointError(
            f"{run_file}: its restart file {ckpt.restart} is at t = {t_ckpt:.10g} (step "
            f"{ckpt.step}), but the series end at t = {t_last:.10g}: they do not belong together"
        )
    return ckpt


@dataclass(frozen=True)
class SavedRun:
    """A run file and its latest checkpoint: a run to continue, or a state to start from."""

    path: Path
    run: Run
    checkpoint: Checkpoint

    @classmethod
    def load(cls, path: str | os.PathLike) -> SavedRun:
        """Read ``path`` and its checkpoint (raises :class:`CheckpointError`)."""
        path = Path(path)
        try:
            run = read_run(path)
        except RunFileError as err:
            raise CheckpointError(str(err)) from None
        return cls(path, run, latest(run, path))

    @property
    def restart(self) -> Path:
        return self.checkpoint.path(self.path)

    @property
    def parameters(self) -> dict:
        """The run's :class:`~stickslip.orchestrate.parameters.MDParameters` fields, as given."""
        return asdict(MDParameters(**json.loads(self.run.attrs["md_parameters_json"])))

    @property
    def t(self) -> float:
        """Time of the checkpoint, the run file's last series time [sqrt(d_p/g)]."""
        return float(self.run.series.t[-1])


def next_drive_fix(drive_fix: str) -> str:
    """A new ``fix move`` ID for a run started from a state saved under ``drive_fix``:
    "drive" -> "drive_1" -> "drive_2" ... (the old ID would bring back the old origin)."""
    stem, _, number = drive_fix.partition("_")
    return f"{stem}_{int(number or 0) + 1}"
