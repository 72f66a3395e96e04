"""``stickslip deck``, ``stickslip md`` and ``stickslip at-rest``: the LAMMPS MD.

``deck ... -o DIR`` writes the two plain LAMMPS decks (``in.prepare``, ``in.shear``) for
standalone use; ``md ... --out RUN.h5`` prepares (or reuses) the packing, runs the shearing
in-process and writes the run file (:mod:`stickslip.orchestrate.jobs`: MPI ranks, OpenMP
threads, checkpoints, ``--resume``, ``--from-state``, signals); ``at-rest`` runs the at-rest
acceptance check (V0 = 0) and prints its verdicts as JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from stickslip.cli.options import add_backend
from stickslip.core.validation import in_range, one_of, raise_problems
from stickslip.orchestrate.launch import RESTART_EVERY
from stickslip.orchestrate.parameters import MDParameters, settable_fields


def option_name(attr: str) -> str:
    """The command line's option of an MDParameters field: ``--kt-ratio`` for kt_ratio."""
    return "--" + attr.replace("_", "-")


MD_OPTIONS = {option_name(name): (name, kind, text) for name, kind, text in settable_fields()}
"""The options of one MD run, one per settable :class:`MDParameters` field (its help text
from the field's metadata)."""


def options_for(p: MDParameters) -> list[str]:
    """The ``stickslip md`` (or ``deck``) options that give the parameters ``p``."""
    argv = []
    for option, (attr, _, _) in MD_OPTIONS.items():
        if getattr(p, attr) is not None:
            argv += [option, repr(getattr(p, attr))]
    return argv


def add_md_options(parser: argparse.ArgumentParser) -> None:
    """The MD parameters as options (every default shown)."""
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


def cmd_deck(args: argparse.Namespace) -> int:
    from stickslip.orchestrate.decks import OUTPUT_MODES, write_decks

    raise_problems([one_of("outputs", args.outputs, OUTPUT_MODES)])
    p = MDParameters(**given_parameters(args))
    for path in write_decks(p, Path(args.o), outputs=args.outputs):
        print(path)
    return 0


def _command_line(args: argparse.Namespace, given: dict) -> str:
    """The ``stickslip md`` line that asks for this run (the run file keeps it)."""
    words = ["stickslip", "md"]
    for option, (attr, _, _) in MD_OPTIONS.items():
        if attr in given:
            words += [option, repr(given[attr])]
    words += ["--np", str(args.np), "--threads", str(args.threads)]
    for option in ("out", "resume", "from_state", "cache", "log"):
        if getattr(args, option) is not None:
            words += [f"--{option.replace('_', '-')}", str(getattr(args, option))]
    return " ".join(words)


def cmd_md(args: argparse.Namespace) -> int:
    from stickslip.orchestrate.jobs import MDJob, execute

    if args.seeds is not None:
        return _ensemble(args)

    problems = []
    if args.resume is not None and args.out not in (None, args.resume):
        problems.append(
            f"out = {args.out!r} with resume = {args.resume!r}: a continued run stays in its "
            "run file (leave --out out)"
        )
    if args.resume is None and args.out is None:
        problems.append("out is missing: give --out RUN.h5 (or --resume RUN.h5)")
    given = given_parameters(args)
    job = MDJob(
        out=str(args.out or args.resume),
        parameters=given,
        np=args.np,
        threads=args.threads,
        cache=args.cache,
        resume=args.resume is not None,
        from_state=args.from_state,
        log=args.log,
        restart_every=args.restart_every,
        quiet=args.quiet,
        command=_command_line(args, given),
    )
    raise_problems([*problems, *job.problems()])

    def say(text: str) -> None:
        if not args.quiet:
            print(text, file=sys.stderr, flush=True)

    return execute(job, say)


def _ensemble(args: argparse.Namespace) -> int:
    """``stickslip md --seeds N``: N packings (seeds seed .. seed + N - 1) run side by side
    into the folder ``--out``, and their slips pooled."""
    from stickslip.analysis.ensemble import pooled_statistics
    from stickslip.campaigns.ensemble import EnsembleSpec, run_ensemble

    problems = [in_range("seeds", args.seeds, 1, 10_000)]
    for option in ("resume", "from_state"):
        if getattr(args, option) is not None:
            problems.append(
                f"{option} with seeds = {args.seeds}: an ensemble resumes itself "
                "(run the same command again)"
            )
    if args.out is None:
        problems.append("out is missing: with --seeds, --out names the ensemble's folder")
    raise_problems(problems)
    given = given_parameters(args)
    first = given.pop("seed", MDParameters().seed)
    t_end = given.pop("t_end", MDParameters().t_end)
    spec = EnsembleSpec(given, tuple(range(first, first + args.seeds)), t_end, cache=args.cache)
    say = (lambda text: None) if args.quiet else (lambda text: print(text, file=sys.stderr))
    members = run_ensemble(spec, Path(args.out), 1, jobs=args.jobs, say=say)
    runs = [segments[0] for segments in members.values()]
    pooled = pooled_statistics(runs)
    record = {"seeds": list(spec.seeds), "t_end": t_end, "statistics": pooled}
    from stickslip.core.atomic import write_text_atomic

    write_text_atomic(Path(args.out) / "statistics.json", json.dumps(record, indent=1))
    print(f"{'statistic':<20} {'mean':>11} {'sem':>10} {'n':>4}  per seed")
    for name, s in pooled.items():
        print(f"{name:<20} {s['mean']:>11.5g} {s['sem']:>10.3g} {s['n']:>4}  {s['n_per_run']}")
    return 0


def cmd_at_rest(args: argparse.Namespace) -> int:
    from stickslip.core.runformat import write_run
    from stickslip.orchestrate.at_rest import at_rest_check
    from stickslip.orchestrate.engine import LammpsError
    from stickslip.orchestrate.packing import ensure_packing

    p = MDParameters(V0=0.0, grains=args.grains, Lx=args.Lx, t_end=args.t_end, seed=args.seed)
    try:
        cache = Path(args.cache) if args.cache else None
        packing = ensure_packing(p, cache, threads=args.threads)
        report, run = at_rest_check(p, packing, threads=args.threads)
    except LammpsError as err:
        print(f"stickslip at-rest: error: {err}", file=sys.stderr)
        return 1
    if run is None:
        return 0
    report["packing"] = {"key": packing.key, **packing.summary}
    if args.out:
        write_run(args.out, run)
    print(json.dumps(report, indent=2))
    return 0 if report["hydrostatic_ok"] and report["plate_ok"] and report["stuck_ok"] else 1


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    """Add ``deck``, ``md`` and ``at-rest`` to the ``stickslip`` command's subparsers."""
    d = sub.add_parser("deck", help="write the plain LAMMPS decks (in.prepare, in.shear)")
    add_md_options(d)
    d.add_argument("-o", required=True, metavar="DIR", help="folder to write the decks into")
    d.add_argument(
        "--outputs",
        default="files",
        help="shearing deck outputs: files (series, contacts), series (the plate's only), "
        "none (timing), python (for stickslip md)",
    )
    d.set_defaults(func=cmd_deck)

    r = sub.add_parser("md", help="run the LAMMPS MD of the spring-pulled plate")
    add_md_options(r)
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
        "over, the time step and kn free to change; other options (V0, t-end, ...) default "
        "to RUN.h5's",
    )
    r.add_argument(
        "--seeds",
        type=int,
        default=None,
        metavar="N",
        help="run N packings (seeds --seed .. --seed + N - 1) side by side, --out their folder, "
        "and print their slips' pooled statistics (run again, it reuses and resumes them)",
    )
    add_backend(r, "--seeds: MD runs", cluster=False)
    r.add_argument("--quiet", action="store_true", help="no progress or summary line")
    r.set_defaults(func=cmd_md)

    a = sub.add_parser(
        "at-rest",
        help="the at-rest check (V0 = 0): the plate stays, the stress is hydrostatic, the "
        "layer stuck; prints JSON, exit status 1 if a criterion fails",
    )
    a.add_argument("--grains", type=int, default=1000, help="number of grains (default 1000)")
    a.add_argument("--Lx", type=float, default=100.0, help="box length [d_p] (default 100)")
    a.add_argument("--t-end", type=float, default=20.0, help="length of the run (default 20)")
    a.add_argument("--seed", type=int, default=1, help="seed of the pouring (default 1)")
    a.add_argument("--threads", type=int, default=1, help="OpenMP threads (default 1)")
    a.add_argument("--cache", default=None, help="packing cache (default ~/.cache/stickslip)")
    a.add_argument("--out", default=None, help="also write the run file here")
    a.set_defaults(func=cmd_at_rest)
