"""One MD job, described by a parameter object and run in a process of its own.

LAMMPS restores a restart file's contact history only into the first granular pair style of
a process, so every MD run (and every calibration scene) needs a fresh process. A job is a
small frozen object, serialised to JSON and handed to the private worker module
(``python -m stickslip.orchestrate._worker KIND JSON``), which runs it with
:func:`execute` (the MD) or :func:`stickslip.orchestrate.calibration.run_scene_to_file`
(a calibration scene). Campaigns call :func:`run_job` (or :func:`start`, to read the
process's lines as they come); ``stickslip md`` calls :func:`execute` in its own process.

* :class:`MDJob`: a stick-slip run into ``out``, new (its parameters), continued from its own
  checkpoint (``resume``) or started from another run's final state (``from_state``), on
  ``np`` MPI ranks (the worker starts itself again under the ``mpich`` wheel's ``mpirun``)
  with ``threads`` OpenMP threads, its packing from ``cache``;
* :class:`SceneJob`: one calibration scene (its JSON) into ``out``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from stickslip.core.runformat import Run, RunFileError, read_run
from stickslip.core.validation import ParameterError, in_range, raise_problems
from stickslip.orchestrate.launch import RESTART_EVERY, Launch, check_run_file, resolve, run_to_file
from stickslip.orchestrate.parameters import MDParameters

WORKER = "stickslip.orchestrate._worker"
"""The module a job's process runs (``python -m``), with the job's kind and JSON."""


class JobFailed(RuntimeError):
    """A job's process ended with a non-zero status; the message holds the end of what it
    said on standard error."""

    def __init__(self, what: str, status: int, said: str):
        self.status = status
        tail = " ".join(said.strip().splitlines()[-3:])
        super().__init__(f"{what} failed (exit status {status}): {tail}")


@dataclass(frozen=True)
class MDJob:
    """One MD run (module docstring).

    Attributes
    ----------
    out : str
        The run file (restart files go beside it). With ``resume``, the run to continue.
    parameters : mapping
        :class:`~stickslip.orchestrate.parameters.MDParameters` fields: a new run's (the
        rest at their defaults); those a continued run changes (``resume`` refuses any that
        differ from the run's, ``from_state`` keeps the packing, plate and spring).
    np, threads : int
        MPI ranks and OpenMP threads per rank.
    cache : str or None
        The packing cache folder (default: the package's).
    resume : bool
        Continue ``out`` from its last checkpoint.
    from_state : str or None
        Start a new run from this run's final state.
    log : str or None
        LAMMPS's log file.
    restart_every : int
        Steps between checkpoints.
    quiet : bool
        No progress lines.
    command : str
        The command line that asked for it, kept in the run file (``stickslip md``'s);
        empty for a job of the library (the run file keeps the job's JSON then).
    """

    out: str
    parameters: Mapping = field(default_factory=dict)
    np: int = 1
    threads: int = 1
    cache: str | None = None
    resume: bool = False
    from_state: str | None = None
    log: str | None = None
    restart_every: int = RESTART_EVERY
    quiet: bool = True
    command: str = ""

    kind = "md"

    def problems(self) -> list[str | None]:
        """Every bad setting, one line each (the parameters' own with them)."""
        found = [
            in_range("np", self.np, 1, 256),
            in_range("threads", self.threads, 1, 256),
            in_range("restart_every", self.restart_every, 1, 1e12),
        ]
        if self.resume and self.from_state is not None:
            found.append(
                f"from_state = {self.from_state!r} with resume = {self.out!r}: give one of them"
            )
        if not self.resume and self.from_state is None:
            try:
                MDParameters(**self.parameters)
            except ParameterError as err:
                found += err.problems
        return found

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)


@dataclass(frozen=True)
class SceneJob:
    """One calibration scene (:mod:`stickslip.orchestrate.calibration`): its JSON
    (``scene_to_json``), the run file, the packing cache and LAMMPS's log."""

    scene: str
    out: str
    cache: str | None = None
    log: str | None = None

    kind = "scene"

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)


KINDS = {"md": MDJob, "scene": SceneJob}


def from_json(kind: str, text: str) -> MDJob | SceneJob:
    """The job a worker was given."""
    if kind not in KINDS:
        raise ParameterError([f"job kind = {kind!r} is not one of {', '.join(KINDS)}"])
    return KINDS[kind](**json.loads(text))


def command(job: MDJob | SceneJob) -> list[str]:
    """The process that runs ``job``: this Python on the worker module."""
    return [sys.executable, "-m", WORKER, job.kind, job.to_json()]


def start(job: MDJob | SceneJob, **popen) -> subprocess.Popen:
    """Start ``job`` in a process of its own (``popen``: :class:`subprocess.Popen`'s
    keywords, e.g. ``stderr=subprocess.PIPE``)."""
    raise_problems(job.problems() if isinstance(job, MDJob) else [])
    return subprocess.Popen(command(job), **popen)


def run_job(job: MDJob | SceneJob, what: str = "") -> Run:
    """Run ``job`` in a process of its own and read its run file.

    Raises
    ------
    ParameterError
        Bad settings, before anything starts.
    JobFailed
        The process failed (LAMMPS's error, a stop signal: its status and last lines).
    """
    with start(job, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True) as proc:
        _, said = proc.communicate()
    if proc.returncode != 0:
        raise JobFailed(f"MD job {what or job.out}", proc.returncode, said)
    return read_run(job.out)


def saved_run(path: str | Path) -> Run | None:
    """The run file at ``path`` if it is there and readable (complete, or stopped at a
    checkpoint), else None."""
    if not Path(path).exists():
        return None
    try:
        return read_run(path)
    except RunFileError:
        return None


def complete_run(path: str | Path) -> Run | None:
    """The run file at ``path`` if it is there, readable and complete, else None."""
    found = saved_run(path)
    return found if found is not None and found.complete else None


def complete_runs(paths: Iterable[str | Path]) -> list[Run]:
    """The complete runs among ``paths``, in order, up to the first that is not."""
    runs = []
    for path in paths:
        found = complete_run(path)
        if found is None:
            break
        runs.append(found)
    return runs


def run_or_resume(job: MDJob, what: str = "") -> Run:
    """``job``'s run file: read when complete, resumed from its last checkpoint when stopped
    (so the same call again goes on where it stopped), else run (:func:`run_job`)."""
    return go_on(job, saved_run(job.out), what)


def go_on(job: MDJob, found: Run | None, what: str = "") -> Run:
    """:func:`run_or_resume` for a caller that has read ``job``'s run file already
    (``found``, :func:`saved_run`'s)."""
    if found is not None and found.complete:
        return found
    Path(job.out).parent.mkdir(parents=True, exist_ok=True)
    if found is not None:
        job = replace(job, parameters={}, from_state=None, resume=True)
    return run_job(job, what)


def execute(job: MDJob, say: Callable[[str], None] = lambda text: None) -> int:
    """Run an MD job in this process (the worker's, or ``stickslip md``'s); its exit status
    (:func:`stickslip.orchestrate.launch.run_to_file`: 0, 128 + a stop signal, 1 on a
    LAMMPS error). On several ranks the process starts the worker again under ``mpirun``.

    Raises
    ------
    ParameterError
        Bad settings or a run file LAMMPS cannot write beside, before anything starts.
    """
    raise_problems(job.problems())
    out = Path(job.out)
    check_run_file(out)
    if job.from_state is not None and Path(job.from_state).resolve() == out.resolve():
        raise ParameterError(
            [f"out = {job.out!r} is the run given to from_state; give a new file name"]
        )
    p, saved = resolve(
        dict(job.parameters),
        resume=job.out if job.resume else None,
        from_state=job.from_state,
        threads=job.threads,
    )
    launch = Launch(
        out=out,
        np=job.np,
        threads=job.threads,
        cache=Path(job.cache) if job.cache else None,
        log=job.log,
        restart_every=job.restart_every,
        resume=job.resume,
        from_state=job.from_state is not None,
        quiet=job.quiet,
        relaunch=(WORKER, job.kind, job.to_json()),
        command=job.command or f"job {job.to_json()}",
    )
    return run_to_file(p, saved, launch, say)
