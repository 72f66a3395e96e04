"""The ``stickslip deck`` and ``stickslip md`` subcommands.

``stickslip deck ... -o DIR`` writes the two plain LAMMPS decks (``in.prepare``, ``in.shear``)
for standalone use; ``stickslip md ... --out RUN.h5`` prepares (or reuses) the packing, runs
the shearing in-process and writes the run file. ``--np N`` runs on N MPI ranks: the command
starts itself again under the ``mpirun`` of the ``mpich`` wheel, and every rank drives its
part of one LAMMPS run. ``--threads N`` uses N OpenMP threads per rank.

Long runs write checkpoints (restart files beside the run file, :mod:`orchestrate.checkpoint`)
every ``--restart-every`` steps; SIGINT or SIGTERM ends a run at the next chunk with a
checkpoint and exit status 128 + the signal's number; ``--resume RUN.h5`` continues it in a
fresh process, and ``--from-state RUN.h5`` starts a new run (another V0, say) from a run's
final state.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from orchestrate.parameters import MDParameters

if TYPE_CHECKING:
    from orchestrate.checkpoint import SavedRun
from stickslip.validation import ParameterError, in_range, raise_problems

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
RESTART_EVERY = 200_000  # steps between checkpoints: ~16 time units, 1.5 min at 3000 grains
# parameters that a run from a saved state takes from it: the packing, the plate, the spring
KEPT_FROM_STATE = (*MDParameters.PACKING_FIELDS, "kappa", "preload", "Delta_start")

MD_OPTIONS = {
    # option: (attribute, type, help)
    "--V0": ("V0", float, "pulling speed [sqrt(g d_p)]"),
    "--m": ("m", float, "plate mass per unit length M/Lx [m_p/d_p]"),
    "--kappa": ("kappa", float, "spring stiffness per unit length K/Lx [m_p g/d_p^2]"),
    "--preload": ("preload", float, "initial spring force, fraction of the plate weight"),
    "--grains": ("grains", int, "number of grains"),
    "--Lx": ("Lx", float, "box length, periodic in x [d_p]"),
    "--polydispersity": ("polydispersity", float, "diameters uniform in [1-w, 1+w]"),
    "--kn": ("kn", float, "normal contact stiffness [m_p g/d_p]"),
    "--kt-ratio": ("kt_ratio", float, "kt/kn"),
    "--gamma-n": ("gamma_n", float, "normal damping [sqrt(g/d_p)]"),
    "--gamma-t-ratio": ("gamma_t_ratio", float, "gamma_t/gamma_n"),
    "--mu": ("mu", float, "Coulomb friction coefficient"),
    "--dt": ("dt", float, "time step [sqrt(d_p/g)]; above t_c/25 (the energy bound) refused"),
    "--dt-factor": ("dt_factor", float, "default time step t_c/dt-factor, dt-factor >= 25"),
    "--t-end": ("t_end", float, "length of the sheared run [sqrt(d_p/g)]"),
    "--seed": ("seed", int, "seed of the pouring"),
    "--V-tr": ("V_tr", float, "slip threshold stored for the analysis [sqrt(g d_p)]"),
    "--V-tr-off": ("V_tr_off", float, "end-of-slip threshold stored for the analysis"),
    "--series-interval": ("series_interval", float, "time between series samples"),
    "--sample-interval": ("sample_interval", float, "time between contact samples"),
    "--profile-interval": ("profile_interval", float, "time between stored profiles"),
    "--bin-width": ("bin_width", float, "profile bin height [d_p]"),
    "--dump-every": (
        "dump_every",
        int,
        "write the atoms to a LAMMPS dump trajectory every N contact samples, i.e. every "
        "N x sample-interval (md: RUN.lammpsdump beside --out; deck: trajectory.lammpsdump; "
        "read with stickslip analyze RUN.h5 --trajectory); 0: none",
    ),
    "--pour-fraction": ("pour_fraction", float, "area fraction of the poured cloud"),
    "--ke-tol": ("ke_tol", float, "settled below this kinetic energy per grain [m_p g d_p]"),
    "--settle-chunk": ("settle_chunk", float, "time between settling checks"),
    "--settle-chunks": ("settle_chunks", int, "most settling checks per stage"),
}


def _add_md_options(parser: argparse.ArgumentParser) -> None:
    defaults = MDParameters()
    group = parser.add_argument_group("MD parameters (units: d_p, m_p, g)")
    for option, (attr, kind, text) in MD_OPTIONS.items():
        default = getattr(defaults, attr)
        shown = "t_c/dt-factor" if default is None else f"{default:g}"
        group.add_argument(option, dest=attr, type=kind, help=f"{text} (default {shown})")


def given_parameters(args: argparse.Namespace) -> dict:
    """The MD parameters given on the command line (the others keep their defaults)."""
    found = {attr: getattr(args, attr) for attr, _, _ in MD_OPTIONS.values()}
    return {attr: value for attr, value in found.items() if value is not None}


def parameters_from(args: argparse.Namespace) -> MDParameters:
    """The validated parameters the options ask for (raises ParameterError)."""
    return MDParameters(**given_parameters(args))


def options_for(p: MDParameters) -> list[str]:
    """The ``stickslip md`` (or ``deck``) options that give the parameters ``p``."""
    argv = []
    for option, (attr, _, _) in MD_OPTIONS.items():
        if getattr(p, attr) is not None:
            argv += [option, repr(getattr(p, attr))]
    return argv


def _md_argv(args: argparse.Namespace) -> list[str]:
    """The ``stickslip md`` arguments that reproduce ``args`` (for the MPI relaunch)."""
    argv = ["md"]
    for option, (attr, _, _) in MD_OPTIONS.items():
        value = getattr(args, attr)
        if value is not None:
            argv += [option, repr(value)]
    argv += ["--np", str(args.np), "--threads", str(args.threads), "--out", str(args.out)]
    argv += ["--restart-every", str(args.restart_every)]
    for option in ("resume", "from_state"):
        if getattr(args, option) is not None:
            argv += [f"--{option.replace('_', '-')}", getattr(args, option)]
    if args.cache is not None:
        argv += ["--cache", args.cache]
    if args.log is not None:
        argv += ["--log", args.log]
    if args.quiet:
        argv.append("--quiet")
    return argv


def trajectory_path(out: Path) -> Path:
    """The trajectory that ``--dump-every`` writes beside the run file: ``RUN.lammpsdump``.

    LAMMPS writes it as ``.RUN.lammpsdump.partial`` and it is renamed once the run file is
    written, so an interrupted run leaves no trajectory under that name.
    """
    return out.with_suffix(".lammpsdump")


def _under_mpirun() -> bool:
    return "PMI_SIZE" in os.environ or "PMI_RANK" in os.environ


def cmd_deck(args: argparse.Namespace) -> int:
    from orchestrate.decks import OUTPUT_MODES, write_decks
    from stickslip.validation import one_of

    raise_problems([one_of("outputs", args.outputs, OUTPUT_MODES)])
    p = parameters_from(args)
    for path in write_decks(p, Path(args.o), outputs=args.outputs):
        print(path)
    return 0


def cmd_md(args: argparse.Namespace) -> int:
    problems = [in_range("np", args.np, 1, 256), in_range("threads", args.threads, 1, 256)]
    problems.append(in_range("restart_every", args.restart_every, 1, 1e12))
    if args.resume is not None and args.from_state is not None:
        problems.append(
            f"from_state = {args.from_state!r} with resume = {args.resume!r}: give one of them"
        )
    if args.resume is not None and args.out not in (None, args.resume):
        problems.append(
            f"out = {args.out!r} with resume = {args.resume!r}: a continued run stays in its "
            "run file (leave --out out)"
        )
    if args.resume is None and args.out is None:
        problems.append("out is missing: give --out RUN.h5 (or --resume RUN.h5)")
    if args.resume is None and args.from_state is None:
        try:  # report the parameters' problems with these, before anything starts
            parameters_from(args)
        except ParameterError as err:
            problems += err.problems
    raise_problems(problems)
    args.out = args.out or args.resume
    out = Path(args.out)
    _check_run_file(out)
    if args.from_state is not None and Path(args.from_state).resolve() == out.resolve():
        raise ParameterError(
            [f"out = {args.out!r} is the run given to --from-state; give a new file name"]
        )
    p, saved = _resolve(args)
    mpirun = Path(sys.executable).parent / "mpirun"
    if args.np > 1 and not mpirun.exists():
        raise ParameterError([f"np = {args.np}: no mpirun beside {sys.executable}"])
    return _run_md(args, p, out, saved)


def _check_run_file(out: Path) -> None:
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


def _resolve(args: argparse.Namespace) -> tuple[MDParameters, SavedRun | None]:
    """The run's parameters, and the saved run it continues or starts from (or None).

    ``--resume`` takes every parameter from the run file and refuses options that differ;
    ``--from-state`` takes the packing, plate and spring from the run given (refusing options
    that differ), the spring's deflection from its last checkpoint, the rest from the options
    (or, where not given, from that run).
    """
    from orchestrate.checkpoint import CheckpointError, SavedRun
    from orchestrate.packing import style_variant

    given = given_parameters(args)
    if args.resume is None and args.from_state is None:
        return MDParameters(**given), None
    option = "resume" if args.resume is not None else "from_state"
    path = getattr(args, option)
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
    if style_variant(args.threads) != variant:
        needed = "above 1" if variant else "1"
        problems.append(
            f"threads = {args.threads}: {path} was run with the {variant or 'plain'} pair "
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


def _end_with_parent() -> None:
    """In a child process: have Linux send it SIGTERM when its parent dies (a launcher
    killed outright then still stops its ranks cleanly, with a checkpoint)."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG


def _launch_ranks(args: argparse.Namespace, signals: StopSignals) -> int:
    """Run this command again under mpirun on ``args.np`` ranks; its exit status."""
    command = [str(Path(sys.executable).parent / "mpirun"), "-np", str(args.np)]
    command += [sys.executable, "-m", "stickslip.cli", *_md_argv(args)]
    signals.child = subprocess.Popen(command, preexec_fn=_end_with_parent)
    status = signals.child.wait()
    return 128 + signals.received if signals.received else status


def _run_md(args: argparse.Namespace, p: MDParameters, out: Path, saved: SavedRun | None) -> int:
    from orchestrate import mpi
    from orchestrate.engine import LammpsError
    from orchestrate.lammps_loader import LammpsUnavailable, load_lammps
    from orchestrate.packing import ensure_packing, find_packing
    from orchestrate.shear import RunStopped, run_md
    from stickslip.progress import Progress
    from stickslip.runformat import write_run

    def say(text: str) -> None:
        if not args.quiet and mpi.rank() == 0:
            print(text, file=sys.stderr, flush=True)

    cache = Path(args.cache) if args.cache else None
    with StopSignals() as signals:
        try:
            packing = None
            if not _under_mpirun():  # prepare (in its own lmp process) before any MPI relaunch
                if saved is None:
                    packing = ensure_packing(
                        p, cache, np=args.np, threads=args.threads, announce=say
                    )
                    say(
                        f"packing {packing.key}: "
                        f"{'prepared' if packing.prepared_now else 'from the cache'} "
                        f"({packing.folder})"
                    )
                if signals.received:  # during the preparation: the run has not started
                    return 128 + signals.received
                if args.np > 1:
                    return _launch_ranks(args, signals)
            if saved is None:
                packing = find_packing(p, cache, threads=args.threads)
                if packing is None:
                    raise LammpsUnavailable(f"rank {mpi.rank()}: the packing is not in the cache")
            load_lammps()
            if mpi.size() != args.np:
                raise ParameterError([f"np = {args.np}, but this run has {mpi.size()} MPI ranks"])
            root = mpi.rank() == 0
            progress = None if args.quiet or not root else Progress("md")
            command = " ".join(["stickslip", *_md_argv(args)])
            trajectory = trajectory_path(out.resolve())
            partial = trajectory.with_name(f".{trajectory.name}.partial")

            def write(run) -> None:
                run.attrs["command_resumed" if args.resume else "command"] = command
                if p.dump_every and run.complete:
                    run.attrs["trajectory"] = trajectory.name
                write_run(out, run)

            run = run_md(
                p,
                packing,
                state=saved if args.from_state else None,
                resume=saved if args.resume else None,
                threads=args.threads,
                progress=progress,
                log=args.log,
                run_file=out,
                restart_every=args.restart_every,
                on_checkpoint=write,
                stop=signals,
                trajectory=partial,
            )
        except RunStopped as stopped:  # said even with --quiet: the exit status is not 0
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
        if p.dump_every:
            partial.replace(trajectory)
        say(
            f"wrote {out} (md, {len(run.series.t)} samples, {len(run.profiles.t)} profiles, "
            f"t_end = {run.series.t[-1]:g}, {run.wall_time_s:.1f} s)"
        )
    # the other ranks wait for the file, then all end MPI before exiting (mpi.finalize)
    mpi.barrier()
    mpi.finalize()
    return 0


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    """Add ``deck`` and ``md`` to the ``stickslip`` command's subparsers."""
    d = sub.add_parser("deck", help="write the plain LAMMPS decks (in.prepare, in.shear)")
    _add_md_options(d)
    d.add_argument("-o", required=True, metavar="DIR", help="folder to write the decks into")
    d.add_argument(
        "--outputs",
        default="files",
        help="shearing deck outputs: files (series, contacts), none (timing), python",
    )
    d.set_defaults(func=cmd_deck)

    r = sub.add_parser("md", help="run the LAMMPS MD of the spring-pulled plate")
    _add_md_options(r)
    r.add_argument("--np", type=int, default=1, help="MPI ranks (default 1)")
    r.add_argument("--threads", type=int, default=1, help="OpenMP threads per rank (default 1)")
    r.add_argument(
        "--out",
        default=None,
        help="run file to write (HDF5); restart files RUN.h5.STEP.restart go beside it",
    )
    r.add_argument("--cache", default=None, help="packing cache (default ~/.cache/stickslip)")
    r.add_argument("--log", default=None, help="LAMMPS log file of the sheared run")
    r.add_argument(
        "--restart-every",
        type=int,
        default=RESTART_EVERY,
        metavar="N",
        help="write a checkpoint (a LAMMPS restart file and the run file so far) every N time "
        "steps, rounded up to whole contact samples; also at the end and on SIGINT/SIGTERM "
        f"(default {RESTART_EVERY}, ~16 time units at the default dt)",
    )
    r.add_argument(
        "--resume",
        default=None,
        metavar="RUN.h5",
        help="continue the interrupted run in RUN.h5 from its last checkpoint, with its "
        "parameters (options that differ are refused); --np may differ",
    )
    r.add_argument(
        "--from-state",
        default=None,
        metavar="RUN.h5",
        help="start a new run (t = 0, into --out) from the last checkpoint of RUN.h5 (its final "
        "state if complete): same packing, plate and spring, the spring's deflection carried "
        "over; other options (V0, t-end, ...) default to RUN.h5's",
    )
    r.add_argument("--quiet", action="store_true", help="no progress or summary line")
    r.set_defaults(func=cmd_md)
