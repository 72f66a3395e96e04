"""One MD run in its process: the parameters of a continued run, the MPI relaunch, signals,
the run file.

:func:`stickslip.orchestrate.jobs.execute` (the process of an MD job, and ``stickslip md``)
resolves the parameters (:func:`resolve`) and calls :func:`run_to_file`; a job runs in a
process of its own, since LAMMPS restores a restart file's contact history only into the
first granular pair style of a process.

``np > 1`` runs on that many MPI ranks: the process starts its job again under the
``mpirun`` of the ``mpich`` wheel, and every rank drives its part of one LAMMPS run; ``threads > 1``
uses OpenMP threads per rank. Long runs write checkpoints (restart files beside the run file,
:mod:`stickslip.orchestrate.checkpoint`) every ``restart_every`` steps; SIGINT or SIGTERM ends
a run at the next chunk with a checkpoint and exit status 128 + the signal's number; a run
is continued from its checkpoint (``resume``) in a fresh process, or a new run (another V0,
say) started from a run's final state (``from_state``).

Test hook: ``STICKSLIP_TEST_SIGNAL_AFTER_CHECKPOINT=K:SIGNAL[:TARGET]`` in the environment
makes rank 0 send SIGNAL (``SIGINT``, ``SIGTERM`` or ``SIGKILL``) right after the run file of
the K-th checkpoint this process writes (K >= 1) is written, before the older restart files
are removed (:class:`SignalHook`). TARGET is ``self`` (default: rank 0's own process),
``launcher`` (the ``stickslip md`` process that started ``mpirun``; rank 0 itself on one
rank) or ``group`` (the launcher's process group, as Ctrl-C in a terminal). Unless it killed
itself, rank 0 then waits until a stop signal has reached it (sent or forwarded), so the run
stops at the next chunk: its run file and restart file end at exactly the K-th checkpoint's
step plus one contact sample (``n_sample``). SIGKILL to ``self`` leaves the K-th
checkpoint's run file and both its restart file and the one before. The fault tests use it
to stop runs at known steps instead of racing the clock; no user sets it.
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from stickslip.core.validation import ParameterError, raise_problems
from stickslip.orchestrate.checkpoint import CheckpointError, SavedRun
from stickslip.orchestrate.parameters import MDParameters

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
TEST_SIGNAL_HOOK = "STICKSLIP_TEST_SIGNAL_AFTER_CHECKPOINT"  # the test hook (module docstring)
HOOK_SIGNALS = ("SIGINT", "SIGTERM", "SIGKILL")
HOOK_TARGETS = ("self", "launcher", "group")
LAUNCHER_PID = "STICKSLIP_LAUNCHER_PID"  # set for the ranks by a launcher when the hook is set
HOOK_WAIT_S = 120.0  # longest wait for the stop signal to come back to rank 0 [s]
RESTART_EVERY = 200_000  # steps between checkpoints: ~16 time units at the default dt
# parameters that a run from a saved state takes from it: the packing, the plate, the spring
STATE_MAY_CHANGE = ("dt", "dt_factor", "kn")
"""The packing's fields a run from a saved state may change: the time step (the deck resets the
step counter there; only the packing's preparation, which that run does not repeat, used it)
and the normal contact stiffness (the deck states the contact law again, kt = kt_ratio kn with
it, and the contacts' history, their tangential displacements, carries over; the layer then
settles to the new stiffness, which sets off slips of its own: docs/md.md, "Branched pairs")."""
KEPT_FROM_STATE = (
    *(f for f in MDParameters.PACKING_FIELDS if f not in STATE_MAY_CHANGE),
    "kappa",
    "preload",
    "Delta_start",
)


def trajectory_path(out: Path) -> Path:
    """The trajectory that ``dump_interval`` writes beside the run file: ``RUN.lammpsdump``.

    LAMMPS writes it as ``.RUN.lammpsdump.partial`` and it is renamed once the run file is
    written, so an interrupted run leaves no trajectory under that name.
    """
    return out.with_suffix(".lammpsdump")


def under_mpirun() -> bool:
    """Whether this process is one of the ranks that ``mpirun`` started."""
    return "PMI_SIZE" in os.environ or "PMI_RANK" in os.environ


def check_run_file(out: Path) -> None:
    """The run file name must suit LAMMPS's write_restart (restart files go beside it)."""
    if out.is_dir():
        raise ParameterError([f"out = {str(out)!r} is a folder; give a file name (RUN.h5)"])
    text = str(out.absolute())
    if any(c.isspace() for c in text) or "*" in text or "%" in text:
        raise ParameterError(
            [
                f"out = {str(out)!r}: restart files go beside it, and LAMMPS reads no "
                "whitespace, '*' or '%' in their path; valid: a path without them"
            ]
        )


def resolve(
    given: dict, *, resume: str | None, from_state: str | None, threads: int
) -> tuple[MDParameters, SavedRun | None]:
    """The run's parameters, and the saved run it continues or starts from (or None).

    ``resume`` takes every parameter from the run file and refuses ``given`` values that
    differ; ``from_state`` takes the packing, plate and spring from the run given (refusing
    values that differ), the spring's deflection from its last checkpoint, the rest from
    ``given`` (or, where not given, from that run).
    """
    from stickslip.orchestrate.packing import style_variant

    if resume is None and from_state is None:
        return MDParameters(**given), None
    option, path = ("resume", resume) if resume is not None else ("from_state", from_state)
    try:
        saved = SavedRun.load(path)
    except CheckpointError as err:
        raise ParameterError([f"{option} = {path!r}: {err}"]) from None
    stored = saved.parameters
    fixed = stored if option == "resume" else {k: stored[k] for k in KEPT_FROM_STATE}
    how = (
        "--resume keeps the run's parameters"
        if option == "resume"
        else "a run from a saved state keeps its packing, plate and spring"
    )
    problems = [
        f"{name} = {value!r} differs from {name} = {fixed[name]!r} in {path}; {how} "
        f"(valid: {fixed[name]!r}, or leave the option out)"
        for name, value in given.items()
        if name in fixed and fixed[name] != value
    ]
    variant = saved.run.attrs["pair_style_variant"]
    if style_variant(threads) != variant:
        needed = "above 1" if variant else "1"
        problems.append(
            f"threads = {threads}: {path} was run with the {variant or 'plain'} pair "
            f"style, whose contact history LAMMPS restores only into the same; valid: threads "
            f"{needed}"
        )
    if option == "resume" and saved.run.complete:
        problems.append(
            f"resume = {path!r}: the run is complete (t = {saved.t:g}); nothing to continue "
            "(--from-state starts a new run from its final state)"
        )
    raise_problems(problems)
    if option == "resume":
        return MDParameters(**stored), saved
    fields = {**stored, **given, "preload": 0.0}
    fields["Delta_start"] = float(saved.run.series.Delta[-1])
    return MDParameters(**fields), saved


class StopSignals:
    """SIGINT and SIGTERM, caught for the length of a command: they ask the run to stop at
    the end of its current chunk (``signals()`` is the first one's number, 0 before any).

    A launcher of MPI ranks forwards them to ``mpirun`` as SIGTERM, which passes SIGTERM on
    to every rank (a second SIGINT would make MPICH's mpirun abort the ranks at once).
    """

    def __init__(self):
        self.received = 0
        self.child: subprocess.Popen | None = None
        self._before = {s: signal.signal(s, self._catch) for s in STOP_SIGNALS}

    def _catch(self, signum: int, _frame) -> None:
        self.received = self.received or signum
        if self.child is not None and self.child.poll() is None:
            self.child.send_signal(signal.SIGTERM)

    def __call__(self) -> int:
        return self.received

    def __enter__(self) -> StopSignals:
        return self

    def __exit__(self, *exc) -> None:
        for s, handler in self._before.items():
            signal.signal(s, handler)


@dataclass(frozen=True)
class SignalHook:
    """The test hook (module docstring): send ``signal`` to ``target`` after checkpoint
    ``checkpoint``.

    Attributes
    ----------
    checkpoint : int
        Which checkpoint of this process (1: its first) sends the signal, once its run file is
        written.
    signal : signal.Signals
        SIGINT, SIGTERM or SIGKILL.
    target : str
        ``self``, ``launcher`` or ``group``.
    """

    checkpoint: int
    signal: signal.Signals
    target: str = "self"

    @classmethod
    def from_environment(cls) -> SignalHook | None:
        """The hook that ``STICKSLIP_TEST_SIGNAL_AFTER_CHECKPOINT`` asks for, or None.

        Raises
        ------
        ParameterError
            If the variable's value is not ``K:SIGNAL[:TARGET]`` with K >= 1 and SIGNAL and
            TARGET among the valid ones.
        """
        text = os.environ.get(TEST_SIGNAL_HOOK)
        if not text:
            return None
        words = text.split(":")
        valid = (
            f"valid: K:SIGNAL[:TARGET], K >= 1, SIGNAL one of {', '.join(HOOK_SIGNALS)}, "
            f"TARGET one of {', '.join(HOOK_TARGETS)}"
        )
        target = words[2] if len(words) == 3 else "self"
        if (
            len(words) not in (2, 3)
            or not words[0].isdigit()
            or int(words[0]) < 1
            or words[1] not in HOOK_SIGNALS
            or target not in HOOK_TARGETS
        ):
            raise ParameterError([f"{TEST_SIGNAL_HOOK} = {text!r}; {valid}"])
        return cls(int(words[0]), signal.Signals[words[1]], target)

    def fire(self, signals: StopSignals) -> None:
        """Send the signal; unless it ends this process, wait until ``signals`` has caught a
        stop signal (or HOOK_WAIT_S has passed, which is said on stderr)."""
        launcher = int(os.environ.get(LAUNCHER_PID, os.getpid()))
        if self.target == "self":
            os.kill(os.getpid(), self.signal)
        elif self.target == "launcher":
            os.kill(launcher, self.signal)
        else:
            os.killpg(os.getpgid(launcher), self.signal)
        end = time.monotonic() + HOOK_WAIT_S
        while not signals.received and time.monotonic() < end:
            time.sleep(0.001)
        if not signals.received:
            print(
                f"stickslip md: {TEST_SIGNAL_HOOK}: no stop signal reached rank 0 within "
                f"{HOOK_WAIT_S:g} s of sending {self.signal.name} to {self.target}",
                file=sys.stderr,
            )


def _end_with_parent() -> None:
    """In a child process: have Linux send it SIGTERM when its parent dies (a launcher
    killed outright then still stops its ranks cleanly, with a checkpoint)."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG


@dataclass(frozen=True)
class Launch:
    """How one MD process runs: everything but the physics.

    ``relaunch`` is what the MPI ranks run (``python -m`` and its arguments: the job's
    worker, :mod:`stickslip.orchestrate.jobs`); ``command`` the line the run file keeps as
    what asked for it.
    """

    out: Path
    np: int = 1
    threads: int = 1
    cache: Path | None = None
    log: str | None = None
    restart_every: int = RESTART_EVERY
    resume: bool = False
    from_state: bool = False
    quiet: bool = False
    relaunch: tuple[str, ...] = ()
    command: str = ""


def _launch_ranks(launch: Launch, signals: StopSignals) -> int:
    """Run this process's job again under mpirun on ``launch.np`` ranks; its exit status."""
    command = [str(Path(sys.executable).parent / "mpirun"), "-np", str(launch.np)]
    command += [sys.executable, "-m", *launch.relaunch]
    env = None
    if os.environ.get(TEST_SIGNAL_HOOK):  # the test hook's "launcher" target: this process
        env = {**os.environ, LAUNCHER_PID: str(os.getpid())}
    signals.child = subprocess.Popen(command, preexec_fn=_end_with_parent, env=env)
    status = signals.child.wait()
    return 128 + signals.received if signals.received else status


def run_to_file(
    p: MDParameters,
    saved: SavedRun | None,
    launch: Launch,
    say: Callable[[str], None] = lambda text: None,
) -> int:
    """Run ``p`` (from the packing, or from ``saved``) into ``launch.out``; the exit status.

    0 when the run file is complete; 128 + N when signal N stopped it (the file then holds
    the run up to its last checkpoint, marked incomplete); 1 on a LAMMPS error.
    """
    from stickslip.core.progress import Progress
    from stickslip.core.runformat import write_run
    from stickslip.orchestrate import mpi
    from stickslip.orchestrate.engine import LammpsError
    from stickslip.orchestrate.lammps_loader import LammpsUnavailable, load_lammps
    from stickslip.orchestrate.packing import ensure_packing, find_packing
    from stickslip.orchestrate.shear import RunStopped, run_md

    mpirun = Path(sys.executable).parent / "mpirun"
    if launch.np > 1 and not mpirun.exists():
        raise ParameterError([f"np = {launch.np}: no mpirun beside {sys.executable}"])
    out = launch.out
    hook = SignalHook.from_environment()
    checkpoints = 0  # written by this process (counted for the test hook)

    def tell(text: str) -> None:
        if mpi.rank() == 0:
            say(text)

    with StopSignals() as signals:
        try:
            packing = None
            if not under_mpirun():  # prepare (in its own lmp process) before any MPI relaunch
                if saved is None:
                    packing = ensure_packing(
                        p, launch.cache, np=launch.np, threads=launch.threads, announce=tell
                    )
                    tell(
                        f"packing {packing.key}: "
                        f"{'prepared' if packing.prepared_now else 'from the cache'} "
                        f"({packing.folder})"
                    )
                if signals.received:  # during the preparation: the run has not started
                    return 128 + signals.received
                if launch.np > 1:
                    return _launch_ranks(launch, signals)
            if saved is None:
                packing = find_packing(p, launch.cache, threads=launch.threads)
                if packing is None:
                    raise LammpsUnavailable(f"rank {mpi.rank()}: the packing is not in the cache")
            load_lammps()
            if mpi.size() != launch.np:
                raise ParameterError([f"np = {launch.np}, but this run has {mpi.size()} MPI ranks"])
            root = mpi.rank() == 0
            progress = None if launch.quiet or not root else Progress("md")
            command = launch.command
            trajectory = trajectory_path(out.resolve())
            partial = trajectory.with_name(f".{trajectory.name}.partial")

            def write(run) -> None:
                nonlocal checkpoints
                run.attrs["command_resumed" if launch.resume else "command"] = command
                if p.dump_steps and run.complete:
                    run.attrs["trajectory"] = trajectory.name
                write_run(out, run)
                checkpoints += 1
                if hook is not None and checkpoints == hook.checkpoint:
                    hook.fire(signals)

            run = run_md(
                p,
                packing,
                state=saved if launch.from_state else None,
                resume=saved if launch.resume else None,
                threads=launch.threads,
                progress=progress,
                log=launch.log,
                run_file=out,
                restart_every=launch.restart_every,
                on_checkpoint=write,
                stop=signals,
                trajectory=partial,
            )
        except RunStopped as stopped:  # said even when quiet: the exit status is not 0
            if mpi.rank() == 0:
                print(
                    f"stickslip md: stopped by {signal.Signals(stopped.signal).name} at t = "
                    f"{stopped.t:g}: {out} holds the run so far (complete = False) and its "
                    f"checkpoint; continue with stickslip md --resume {out}",
                    file=sys.stderr,
                )
            mpi.barrier()
            mpi.finalize()
            return 128 + stopped.signal
        except (LammpsError, LammpsUnavailable) as err:
            print(f"stickslip md: error: {err}", file=sys.stderr)
            return 1
    if run is not None:  # rank 0; the run file is written (the final checkpoint)
        if progress is not None:
            progress.done()
        if p.dump_steps:
            partial.replace(trajectory)
        tell(
            f"wrote {out} (md, {len(run.series.t)} samples, {len(run.profiles.t)} profiles, "
            f"t_end = {run.series.t[-1]:g}, {run.wall_time_s:.1f} s)"
        )
    # the other ranks wait for the file, then all end MPI before exiting (mpi.finalize)
    mpi.barrier()
    mpi.finalize()
    return 0
