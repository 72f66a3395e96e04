"""``stickslip analyze``, ``compare`` and ``report``: slip statistics of run files of any
model, side by side, and the HTML report of a figures folder."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from stickslip.cli.options import add_detection, detection, json_ready, print_table
from stickslip.core.validation import ParameterError


def _print_convergence(convergence: dict, running: bool) -> None:
    """The convergence table of ``stickslip analyze`` (and, if asked, the running means)."""
    print(f"\nconvergence with the number of events n\nrule: {convergence['rule']}")
    print(f"{'statistic':<20} {'n':>3} {'mean':>11} {'sem':>10} {'max dev/sem':>11}  verdict")
    for name, c in convergence["statistics"].items():
        mean, sem, dev = (
            "-" if not math.isfinite(x) else f"{x:.5g}"
            for x in (c["mean"], c["sem"], c["largest_deviation"])
        )
        print(f"{name:<20} {c['n']:>3} {mean:>11} {sem:>10} {dev:>11}  {c['verdict']}")
        if running:
            for k, m, e in zip(c["k"], c["running_mean"], c["running_sem"], strict=True):
                print(f"    first {k:>3}: {m:.5g} +- {e:.3g}")


def _print_trajectory(path: str, summary: dict) -> None:
    """The trajectory part of ``stickslip analyze --trajectory``."""
    print(
        f"\ntrajectory {path}: {summary['frames']} frames, t = {summary['t'][0]:.6g} .. "
        f"{summary['t'][1]:.6g}; plate height {summary['plate_height_start']:.6g} -> "
        f"{summary['plate_height_end']:.6g} d_p, largest rise {summary['dilation_max']:.3g} d_p "
        f"at t = {summary['dilation_max_t']:.6g}; mean plate velocity "
        f"{summary['mean_plate_velocity']:.4g} sqrt(g d_p)"
    )
    print("time averages per depth bin (y below the plate's bottom [d_p]):")
    print(f"{'y':>7} {'v_x/V':>9} {'phi':>7}")
    columns = (summary["y"], summary["mean_v_normalised"], summary["mean_phi"])
    for y, v, phi in zip(*columns, strict=True):
        print(f"{y:>7.3g} {v:>9.4f} {phi:>7.4f}")


def run_files(given: list[str]) -> list[Path]:
    """The run files to analyse as one: files as given (consecutive segments), or a folder's
    ``segment*.h5`` in order (an ensemble member's), else its ``*.h5`` in name order."""
    if len(given) == 1 and Path(given[0]).is_dir():
        folder = Path(given[0])
        found = sorted(folder.glob("segment*.h5")) or sorted(folder.glob("*.h5"))
        if not found:
            raise ParameterError([f"run = {given[0]!r} is a folder without run files (*.h5)"])
        return found
    return [Path(p) for p in given]


def cmd_analyze(args: argparse.Namespace) -> int:
    from stickslip.analysis import load_run
    from stickslip.analysis.slips import slip_statistics

    if args.profiles_out is not None:
        if args.trajectory is None:
            raise ParameterError(["--profiles-out needs --trajectory DUMP"])
        if Path(args.profiles_out).is_dir():
            raise ParameterError(
                [f"profiles_out = {args.profiles_out!r} is a folder; give a file name (.json)"]
            )
    from stickslip.analysis.ensemble import join_segments
    from stickslip.core.runformat import at_tolerance

    files = run_files(args.run)
    if args.trajectory is not None and len(files) > 1:
        raise ParameterError(["--trajectory reads one run file; give one run"])
    run = at_tolerance(join_segments([load_run(f) for f in files]), args.sliding_tolerance)
    profiles = None
    if args.trajectory is not None:  # first: it checks that the trajectory fits the run
        from stickslip.analysis.trajectory import run_layer_profiles
        from stickslip.core.progress import Progress

        progress = None if args.json else Progress("trajectory")
        profiles = run_layer_profiles(run, args.trajectory, progress)
        if progress is not None:
            progress.done()
    stats = slip_statistics(
        run, skip=args.skip, oscillation_threshold=args.oscillation_threshold, **detection(args)
    )
    if profiles is not None:
        from stickslip.analysis.trajectory import profiles_record, summary

        stats["trajectory"] = summary(profiles)
        if args.profiles_out is not None:
            from stickslip.core.atomic import write_text_atomic

            record = profiles_record(profiles, {"run": args.run[0], "trajectory": args.trajectory})
            write_text_atomic(Path(args.profiles_out), json.dumps(json_ready(record)))
    if args.json:
        print(json.dumps(json_ready(stats), indent=2))
    else:
        left_out = ("first_slip", "window", "convergence", "trajectory")
        rows = {k: v for k, v in stats.items() if k not in left_out and not k.endswith("_n")}
        rows["window"] = "{:.6g} .. {:.6g}".format(*stats["window"])
        print_table(rows)
        _print_convergence(stats["convergence"], args.running)
        if args.trajectory is not None:
            _print_trajectory(args.trajectory, stats["trajectory"])
            if args.profiles_out is not None:
                print(f"wrote the per-frame profiles to {args.profiles_out}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from stickslip.analysis import load_run
    from stickslip.analysis.compare import compare_runs, format_table

    runs = [load_run(path) for path in args.runs]
    rows = compare_runs(
        runs, skip=args.skip, oscillation_threshold=args.oscillation_threshold, **detection(args)
    )
    if args.json:
        print(json.dumps(json_ready(rows), indent=2))
    else:
        print(format_table(rows, [str(p) for p in args.runs]))
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from stickslip.analysis.report import write_report

    folder = Path(args.folder)
    captions_file = folder / "captions.json"
    if not captions_file.exists() and not (folder / "crosscheck.json").exists():
        raise ParameterError(
            [
                f"folder = {str(folder)!r} has neither figures nor a cross-check: run "
                f"stickslip figures --out {folder} or stickslip crosscheck --out {folder} first"
            ]
        )
    captions = json.loads(captions_file.read_text()) if captions_file.exists() else {}
    path = write_report(folder, captions)
    print(f"wrote {path}")
    return 0


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    """Add ``analyze``, ``compare`` and ``report``."""
    a = sub.add_parser("analyze", help="slip statistics of a run file")
    a.add_argument(
        "run",
        nargs="+",
        help="run file (HDF5); several, or a folder of segment*.h5: consecutive segments "
        "of one run (--resume, --from-state, an ensemble member), joined",
    )
    a.add_argument(
        "--sliding-tolerance",
        type=float,
        default=1e-9,
        metavar="TOL",
        help="form rho of MD profiles at this tolerance: a contact slides at |F_t| >= (1 - TOL) "
        "mu |F_n| (default 1e-9, the MD's own rule; others need runs with mobilisation counts)",
    )
    a.add_argument("--json", action="store_true", help="print one JSON object")
    a.add_argument(
        "--running",
        action="store_true",
        help="also print each statistic's mean +- sem over the first k events, k = 2..n "
        "(always in --json, under convergence)",
    )
    t = a.add_argument_group("MD trajectory (stickslip md --dump-interval TIME)")
    t.add_argument(
        "--trajectory",
        default=None,
        metavar="DUMP",
        help="the run's LAMMPS dump (RUN.lammpsdump): adds the plate's height and the "
        "time-averaged grain velocity v_x(y)/V and packing fraction phi(y) per depth bin "
        "below the plate (depth y in d_p, velocities in sqrt(g d_p))",
    )
    t.add_argument(
        "--profiles-out",
        default=None,
        metavar="FILE.json",
        help="save the per-frame profiles, plate height and velocity there (JSON, with units "
        "and provenance)",
    )
    add_detection(a)
    a.set_defaults(func=cmd_analyze)

    r2 = sub.add_parser("report", help="HTML page: figures and paper-vs-measured table")
    r2.add_argument("folder", help="folder written by stickslip figures or stickslip crosscheck")
    r2.set_defaults(func=cmd_report)

    c = sub.add_parser("compare", help="slip statistics of several runs side by side")
    c.add_argument("runs", nargs="+", help="run files (HDF5); differences are against the first")
    c.add_argument("--json", action="store_true", help="print JSON rows")
    add_detection(c)
    c.set_defaults(func=cmd_compare)
