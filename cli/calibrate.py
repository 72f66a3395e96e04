"""``stickslip calibrate`` and ``stickslip calibration-run``: the MD calibration of the
continuum constants of Eqs. 2-4.

``calibrate --out DIR [--quick] [--jobs N | --scheduler ADDR] [MD options]`` runs the
campaign of :mod:`stickslip.campaigns.calibrate` (the uniform-delta cell and the sliding
runs at controlled V, reusing complete runs in ``DIR/runs``), fits the constants at each
sliding tolerance (:mod:`stickslip.campaigns.calibration_fit`), writes
``DIR/calibration.toml`` and ``DIR/figures/`` (and ``DIR/calibration-tolTOL.toml`` for the
other tolerances), and prints each constant with its standard error and the gate.
``calibration-run SCENE.json --out RUN.h5`` runs one scene in this process (what the campaign
starts per run: LAMMPS keeps the contact history of one granular run per process).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from stickslip.cli.md import MD_OPTIONS
from stickslip.cli.options import add_backend
from stickslip.core.validation import ParameterError, in_range, raise_problems

GRAIN_AND_CONTACT_OPTIONS = (
    "--grains",
    "--Lx",
    "--polydispersity",
    "--kn",
    "--kt-ratio",
    "--gamma-n",
    "--gamma-t-ratio",
    "--mu",
    "--dt",
    "--dt-factor",
    "--seed",
)
"""The ``stickslip md`` options that the calibration takes (the grains, the contacts, the
time step and the packing's seed); the scenes set the rest."""


def cmd_calibrate(args: argparse.Namespace) -> int:
    from stickslip.campaigns.backend import check_backend
    from stickslip.campaigns.calibrate import default_runs, run_campaign
    from stickslip.campaigns.calibration_fit import fit_campaign, print_constants
    from stickslip.core.mobilisation import TOLERANCES

    settings = {
        attr: getattr(args, attr)
        for attr in (MD_OPTIONS[o][0] for o in GRAIN_AND_CONTACT_OPTIONS)
        if getattr(args, attr) is not None
    }
    problems = []  # all of them, before anything starts
    try:
        check_backend(args.jobs, args.scheduler, args.workers)
    except ParameterError as err:
        problems += err.problems
    try:
        runs = default_runs(settings, quick=args.quick)
    except ParameterError as err:
        problems += err.problems
    problems += [
        in_range("sliding tolerance", tol, TOLERANCES[0], 1.0) for tol in args.sliding_tolerance
    ]
    raise_problems(problems)

    def say(text: str) -> None:
        print(f"[calibrate] {text}", file=sys.stderr, flush=True)

    result = run_campaign(
        runs,
        Path(args.out),
        jobs=args.jobs,
        scheduler=args.scheduler,
        workers=args.workers,
        cache=args.cache,
        say=say,
    )
    for name, message in result.failed.items():
        print(f"stickslip calibrate: run {name} failed: {message}", file=sys.stderr)
    done = {name: path for name, path in result.paths.items() if name not in result.failed}
    missing = False
    for tolerance in args.sliding_tolerance:
        calibration = fit_campaign(done, Path(args.out), say=say, tolerance=tolerance)
        print_constants(calibration)
        if calibration.file is not None:
            say(f"wrote {calibration.file} and {len(calibration.figures)} figure files")
        missing = missing or bool(set(calibration.missing) - {"D", "eps"})
    return 1 if result.failed or missing else 0


def cmd_calibration_run(args: argparse.Namespace) -> int:
    from stickslip.core.progress import Progress
    from stickslip.orchestrate.calibration import run_scene_to_file, scene_from_json
    from stickslip.orchestrate.engine import LammpsError
    from stickslip.orchestrate.lammps_loader import LammpsUnavailable

    scene = scene_from_json(Path(args.scene).read_text())

    def say(text: str) -> None:
        if not args.quiet:
            print(text, file=sys.stderr, flush=True)

    progress = None if args.quiet else Progress(f"calibration {scene.kind}")
    try:
        run = run_scene_to_file(
            scene,
            Path(args.out),
            Path(args.cache) if args.cache else None,
            progress=progress,
            say=say,
            log=args.log,
        )
    except (LammpsError, LammpsUnavailable) as err:
        print(f"stickslip calibration-run: error: {err}", file=sys.stderr)
        return 1
    if progress is not None:
        progress.done()
    say(f"wrote {args.out} ({run.model}, {len(run.series.t)} samples, {run.wall_time_s:.1f} s)")
    return 0


def _tolerances(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: numbers separated by commas") from None


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    """Add ``calibrate`` and ``calibration-run`` to the ``stickslip`` command's subparsers."""
    c = sub.add_parser(
        "calibrate",
        help="run the MD calibration scenes and fit the continuum constants of Eqs. 2-4",
        description="The uniform-delta cell (steps of the stress ratio up and down) and steady "
        "sliding at controlled plate speed, with the stick-slip MD's grains and contacts; "
        "each constant of Eqs. 2-4 with its standard error into DIR/calibration.toml.",
    )
    c.add_argument("--out", required=True, metavar="DIR", help="campaign folder (runs reused)")
    c.add_argument(
        "--quick",
        action="store_true",
        help="a smoke version: 200 grains, short runs (minutes); its cell steps are too short "
        "to be steady, so it fits the law (mu_f, q) only and exits 1",
    )
    add_backend(c, "MD runs")
    c.add_argument("--cache", default=None, help="packing cache folder")
    c.add_argument(
        "--sliding-tolerance",
        type=_tolerances,
        default=(1e-9, 1e-2),
        metavar="TOL[,TOL...]",
        help="fit rho formed at these sliding tolerances, each its own calibration file: a "
        "contact slides at |F_t| >= (1 - TOL) mu |F_n| (default: 1e-9,1e-2; 1e-9 is the MD's "
        "own rule and writes DIR/calibration.toml, another DIR/calibration-tolTOL.toml)",
    )
    group = c.add_argument_group("MD grains and contacts (defaults: stickslip md's)")
    for option in GRAIN_AND_CONTACT_OPTIONS:
        attr, kind, text = MD_OPTIONS[option]
        group.add_argument(option, dest=attr, type=kind, default=None, help=text)
    c.set_defaults(func=cmd_calibrate)

    r = sub.add_parser(
        "calibration-run",
        help="run one calibration scene (its JSON) into a run file, in this process",
    )
    r.add_argument("scene", help="the scene's JSON (orchestrate.calibration.scene_to_json)")
    r.add_argument("--out", required=True, help="the run file to write")
    r.add_argument("--cache", default=None, help="packing cache folder")
    r.add_argument("--log", default=None, help="LAMMPS log file")
    r.add_argument("--quiet", action="store_true", help="no progress lines")
    r.set_defaults(func=cmd_calibration_run)
