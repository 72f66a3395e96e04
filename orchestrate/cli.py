"""The ``stickslip deck`` and ``stickslip md`` subcommands.

``stickslip deck ... -o DIR`` writes the two plain LAMMPS decks (``in.prepare``, ``in.shear``)
for standalone use; ``stickslip md ... --out RUN.h5`` prepares (or reuses) the packing, runs
the shearing in-process and writes the run file. ``--np N`` runs on N MPI ranks: the command
starts itself again under the ``mpirun`` of the ``mpich`` wheel, and every rank drives its
part of one LAMMPS run. ``--threads N`` uses N OpenMP threads per rank.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

from orchestrate.parameters import MDParameters
from stickslip.validation import ParameterError, in_range, raise_problems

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
    "--dt": ("dt", float, "time step [sqrt(d_p/g)] (default t_c/dt-factor; > t_c/10 refused)"),
    "--dt-factor": ("dt_factor", float, "default time step t_c/dt-factor"),
    "--t-end": ("t_end", float, "length of the sheared run [sqrt(d_p/g)]"),
    "--seed": ("seed", int, "seed of the pouring"),
    "--V-tr": ("V_tr", float, "slip threshold stored for the analysis [sqrt(g d_p)]"),
    "--V-tr-off": ("V_tr_off", float, "end-of-slip threshold stored for the analysis"),
    "--series-interval": ("series_interval", float, "time between series samples"),
    "--sample-interval": ("sample_interval", float, "time between contact samples"),
    "--profile-interval": ("profile_interval", float, "time between stored profiles"),
    "--bin-width": ("bin_width", float, "profile bin height [d_p]"),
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
        group.add_argument(
            option, dest=attr, type=kind, default=default, help=f"{text} (default {shown})"
        )


def parameters_from(args: argparse.Namespace) -> MDParameters:
    """The validated parameters the options ask for (raises ParameterError)."""
    return MDParameters(**{attr: getattr(args, attr) for attr, _, _ in MD_OPTIONS.values()})


def _md_argv(args: argparse.Namespace) -> list[str]:
    """The ``stickslip md`` arguments that reproduce ``args`` (for the MPI relaunch)."""
    argv = ["md"]
    for option, (attr, _, _) in MD_OPTIONS.items():
        value = getattr(args, attr)
        if value is not None:
            argv += [option, repr(value)]
    argv += ["--np", str(args.np), "--threads", str(args.threads), "--out", args.out]
    argv += ["--checkpoint-every", repr(args.checkpoint_every)]
    if args.cache is not None:
        argv += ["--cache", args.cache]
    if args.log is not None:
        argv += ["--log", args.log]
    if args.quiet:
        argv.append("--quiet")
    return argv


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
    raise_problems(
        [in_range("np", args.np, 1, 256), in_range("threads", args.threads, 1, 256)]
        + [in_range("checkpoint_every", args.checkpoint_every, 1.0, 1e9)]
    )
    p = parameters_from(args)
    out = Path(args.out)
    if out.is_dir():
        raise ParameterError([f"out = {str(out)!r} is a folder; give a file name (RUN.h5)"])
    mpirun = Path(sys.executable).parent / "mpirun"
    if args.np > 1 and not mpirun.exists():
        raise ParameterError([f"np = {args.np}: no mpirun beside {sys.executable}"])
    return _run_md(args, p, out)


def _run_md(args: argparse.Namespace, p: MDParameters, out: Path) -> int:
    from orchestrate import mpi
    from orchestrate.engine import LammpsError
    from orchestrate.lammps_loader import LammpsUnavailable, load_lammps
    from orchestrate.packing import ensure_packing, find_packing
    from orchestrate.shear import run_md
    from stickslip.progress import Progress
    from stickslip.runformat import write_run

    def say(text: str) -> None:
        if not args.quiet and mpi.rank() == 0:
            print(text, file=sys.stderr, flush=True)

    cache = Path(args.cache) if args.cache else None
    try:
        if not _under_mpirun():  # prepare (in its own lmp process) before any MPI relaunch
            packing = ensure_packing(p, cache, np=args.np, threads=args.threads, announce=say)
            say(
                f"packing {packing.key}: "
                f"{'prepared' if packing.prepared_now else 'from the cache'} ({packing.folder})"
            )
            if args.np > 1:
                command = [str(Path(sys.executable).parent / "mpirun"), "-np", str(args.np)]
                command += [sys.executable, "-m", "stickslip.cli", *_md_argv(args)]
                return subprocess.call(command)
        packing = find_packing(p, cache, threads=args.threads)
        if packing is None:
            raise LammpsUnavailable(f"rank {mpi.rank()}: the packing is not in the cache")
        load_lammps()
        if mpi.size() != args.np:
            raise ParameterError([f"np = {args.np}, but this run has {mpi.size()} MPI ranks"])
        root = mpi.rank() == 0
        progress = None if args.quiet or not root else Progress("md")
        command = " ".join(["stickslip", *_md_argv(args)])

        def checkpoint(partial) -> None:
            partial.attrs["command"] = command
            write_run(out, partial)

        run = run_md(
            p,
            packing,
            threads=args.threads,
            progress=progress,
            log=args.log,
            checkpoint=checkpoint,
            checkpoint_every_s=args.checkpoint_every,
        )
    except (LammpsError, LammpsUnavailable) as err:
        print(f"stickslip md: error: {err}", file=sys.stderr)
        return 1
    if run is not None:  # rank 0
        if progress is not None:
            progress.done()
        run.attrs["command"] = command
        write_run(out, run)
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
    r.add_argument("--out", required=True, help="run file to write (HDF5)")
    r.add_argument("--cache", default=None, help="packing cache (default ~/.cache/stickslip)")
    r.add_argument("--log", default=None, help="LAMMPS log file of the sheared run")
    r.add_argument(
        "--checkpoint-every",
        type=float,
        default=600.0,
        help="write the run so far to --out every this many seconds (default 600)",
    )
    r.add_argument("--quiet", action="store_true", help="no progress or summary line")
    r.set_defaults(func=cmd_md)
