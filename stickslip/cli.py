"""The ``stickslip`` command: one entry point for every model and analysis.

Subcommands: ``constants``, ``continuum``, ``sliding``, ``analyze``. Every parameter is checked
before any work starts; a bad one ends the command with exit status 2 and a one-line message
per problem naming the parameter, its value and its valid range.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

from stickslip.validation import ParameterError

PHYSICS = {
    # option: (attribute, help)
    "--m": ("m", "plate mass per unit length m = M/Lx, Eq. 1 [m_p/d_p]"),
    "--kappa": ("kappa", "spring constant per unit length kappa = K/Lx, Eq. 1 [m_p g/d_p^2]"),
    "--V0": ("V0", "pulling speed, Eq. 1 [sqrt(g d_p)]"),
    "--eps": ("eps", "relaxation time epsilon of Eq. 2 [sqrt(d_p/g)]"),
    "--D": ("D", "diffusion constant D of Eq. 2 [d_p^2]"),
    "--A": ("A", "A of Eq. 2"),
    "--rho-star": ("rho_star", "rho_* of Eq. 2"),
    "--delta-star": ("delta_star", "delta_* of Eq. 2"),
    "--mu-f": ("mu_f", "viscosity coefficient mu_f of Eq. 3 [m_p sqrt(g/d_p)]"),
    "--q": ("q", "exponent q of Eq. 3"),
    "--V-tr": ("V_tr", "stick/slip switch velocity V_tr [sqrt(g d_p)]"),
    "--Ly": ("Ly", "depth of the modelled layer, y in [-Ly, 0] [d_p]"),
}


def _add_physics(parser: argparse.ArgumentParser, leave_out: tuple[str, ...] = ()) -> None:
    from continuum.parameters import ContinuumParameters

    defaults = ContinuumParameters()
    group = parser.add_argument_group("physics (defaults: the paper's)")
    for option, (attr, text) in PHYSICS.items():
        if attr in leave_out:
            continue
        group.add_argument(
            option,
            dest=attr,
            type=float,
            default=getattr(defaults, attr),
            help=f"{text} (default {getattr(defaults, attr):g})",
        )


def _physics(args: argparse.Namespace):
    from continuum.parameters import ContinuumParameters

    return ContinuumParameters(**{attr: getattr(args, attr) for attr, _ in PHYSICS.values()})


def cmd_sweep(args: argparse.Namespace) -> int:
    from orchestrate.sweep import SweepSpec, parse_range, run_sweep

    physics = {
        attr: getattr(args, attr) for attr, _ in PHYSICS.values() if attr not in ("V0", "kappa")
    }
    spec = SweepSpec(
        model=args.model,
        V0=tuple(parse_range(args.V0, args.log)),
        kappas=tuple(args.kappa),
        direction=args.direction,
        noise_rate=args.noise_rate,
        physics=physics,
        t_point=args.t_point,
        cycles=args.cycles,
        t_min=args.t_min,
        md=_md_options(args.md),
        md_cache=args.md_cache,
    )
    rows = run_sweep(
        spec,
        args.out,
        jobs=args.jobs,
        progress=not args.quiet,
        scheduler=args.scheduler,
        workers=args.workers,
    )
    if not args.quiet:
        print(f"wrote {args.out}/sweep.csv ({len(rows)} points)")
    return 0


def _md_options(pairs: list[str]) -> dict:
    """``["grains=500", "Lx=50"]`` as ``{"grains": 500.0, "Lx": 50.0}`` (``--md`` of sweep;
    :meth:`orchestrate.sweep.SweepSpec.md_parameters` checks the names and types)."""
    options, problems = {}, []
    for pair in pairs:
        name, _, value = pair.partition("=")
        try:
            number = float(value)
        except ValueError:
            problems.append(f"md = {pair!r} is not NAME=NUMBER")
            continue
        options[name] = number
    if problems:
        raise ParameterError(problems)
    return options


def cmd_figures(args: argparse.Namespace) -> int:
    from analysis.figures import render_all
    from orchestrate.figure_runs import ensure_figure_runs

    md_runs = {}
    for V0, path in ((0.01, args.md_run_slow), (0.1, args.md_run_fast)):
        if path is not None:
            if not Path(path).is_file():
                raise ParameterError([f"md run = {path!r} is not a file"])
            md_runs[V0] = Path(path)
    out = Path(args.out)
    say = (lambda text: None) if args.quiet else (lambda text: print(text, file=sys.stderr))
    ensure_figure_runs(out, md_runs, jobs=args.jobs, say=say)
    captions = render_all(out)
    (out / "captions.json").write_text(json.dumps(captions, indent=2))
    if not args.quiet:
        print(f"wrote {', '.join(sorted(captions))} (PNG and PDF) in {out}")
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from analysis.report import write_report

    folder = Path(args.folder)
    captions_file = folder / "captions.json"
    if not captions_file.exists():
        raise ParameterError(
            [f"folder = {str(folder)!r} has no figures: run stickslip figures --out {folder} first"]
        )
    path = write_report(folder, json.loads(captions_file.read_text()))
    print(f"wrote {path}")
    return 0


def _print_table(rows: dict) -> None:
    width = max(len(k) for k in rows)
    for key, value in rows.items():
        if isinstance(value, float):
            value = f"{value:.6g}"
        print(f"{key:<{width}}  {value}")


def _json_ready(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _json_ready(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_json_ready(v) for v in obj]
    return obj


# ---------------------------------------------------------------- constants
def cmd_constants(args: argparse.Namespace) -> int:
    from continuum.analytic import summary
    from continuum.stuck_state import stuck_threshold

    p = _physics(args)
    rows = summary(p)
    rows["delta_stuck_threshold"] = stuck_threshold(p)
    if args.json:
        print(json.dumps(_json_ready(rows), indent=2))
    else:
        _print_table(rows)
    return 0


# ---------------------------------------------------------------- continuum
def _noise_and_control(args: argparse.Namespace):
    """The noise rate and the step control the noise options ask for (see README)."""
    from continuum.parameters import NOISE_REFERENCE_DT, PAPER_NOISE, Noise
    from continuum.stepping import StepControl

    if args.noise is not None and args.noise_rate is not None:
        raise ParameterError(["give --noise or --noise-rate, not both"])
    if args.noise is not None:
        dt = args.dt if args.dt is not None else NOISE_REFERENCE_DT
        noise = Noise.from_per_step(args.noise, dt)
        fixed = dt if args.model == "pde" or args.dt is not None else None
    else:
        if args.noise_rate is not None:
            noise = Noise(rate=args.noise_rate)
        else:
            noise = Noise.from_per_step(PAPER_NOISE, NOISE_REFERENCE_DT)
        fixed = args.dt
    if fixed is not None:
        return noise, StepControl(dt=fixed)
    if args.model == "pde":
        from continuum.pde import DEFAULT_CONTROL
    else:
        from continuum.reduced import DEFAULT_CONTROL
    rtol = DEFAULT_CONTROL.rtol if args.rtol is None else args.rtol
    return noise, dataclasses.replace(DEFAULT_CONTROL, rtol=rtol)


def cmd_continuum(args: argparse.Namespace) -> int:
    from stickslip.progress import Progress
    from stickslip.runformat import write_run
    from stickslip.validation import in_range, one_of, positive, raise_problems

    raise_problems(
        [
            one_of("model", args.model, ("pde", "reduced")),
            positive("t_end", args.t_end),
            in_range("seed", args.seed, 0, 2**63),
        ]
    )
    p = _physics(args)
    noise, control = _noise_and_control(args)
    out = Path(args.out)
    if out.is_dir():
        raise ParameterError([f"out = {str(out)!r} is a folder; give a file name (RUN.h5)"])
    progress = None if args.quiet else Progress(args.model)
    if args.model == "pde":
        from continuum.pde import DEFAULT_DY, run_pde

        dy = DEFAULT_DY if args.dy is None else args.dy
        run = run_pde(
            p,
            noise,
            t_end=args.t_end,
            dy=dy,
            control=control,
            seed=args.seed,
            profile_interval=args.profile_interval,
            progress=progress,
        )
    else:
        from continuum.reduced import DEFAULT_XI_C, run_reduced

        xi_c = DEFAULT_XI_C if args.xi_c is None else args.xi_c
        run = run_reduced(
            p,
            noise,
            t_end=args.t_end,
            xi_c=xi_c,
            control=control,
            seed=args.seed,
            progress=progress,
        )
    if progress is not None:
        progress.done()
    run.attrs["command"] = " ".join(["stickslip", *sys.argv[1:]])
    write_run(out, run)
    if not args.quiet:
        print(
            f"wrote {out} ({run.model}, {len(run.series.t)} samples, t_end = {args.t_end:g}, "
            f"{run.wall_time_s:.2f} s)"
        )
    return 0


# ---------------------------------------------------------------- sliding
def cmd_sliding(args: argparse.Namespace) -> int:
    from continuum.sliding import leading_eigenvalue, stability_threshold, steady_sliding

    p = _physics(args)
    state = steady_sliding(p, args.dy)
    lam = leading_eigenvalue(p, state)
    rows = {
        "V0": p.V0,
        "stress_ratio": state.stress_ratio,
        "sigma": state.sigma,
        "rho_surface": float(state.rho[0]),
        "leading_eigenvalue_real": lam.real,
        "leading_eigenvalue_imag": lam.imag,
        "stable": bool(lam.real < 0),
    }
    if args.threshold:
        rows["V0_stable_above"] = stability_threshold(p, dy=args.dy)
    if args.json:
        print(json.dumps(_json_ready(rows), indent=2))
    else:
        _print_table(rows)
    return 0


# ---------------------------------------------------------------- analyze
def _detection(args: argparse.Namespace) -> dict:
    return {
        "method": args.method,
        "v_on": args.v_on,
        "v_off": args.v_off,
        "min_duration": args.min_duration,
        "smooth_window": args.smooth,
        "force_drop": args.force_drop,
        "precursor_drop": args.precursor_drop,
    }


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


def cmd_analyze(args: argparse.Namespace) -> int:
    from analysis import load_run
    from analysis.slips import slip_statistics

    if args.profiles_out is not None:
        if args.trajectory is None:
            raise ParameterError(["--profiles-out needs --trajectory DUMP"])
        if Path(args.profiles_out).is_dir():
            raise ParameterError(
                [f"profiles_out = {args.profiles_out!r} is a folder; give a file name (.json)"]
            )
    run = load_run(args.run)
    profiles = None
    if args.trajectory is not None:  # first: it checks that the trajectory fits the run
        from analysis.trajectory import run_layer_profiles
        from stickslip.progress import Progress

        progress = None if args.json else Progress("trajectory")
        profiles = run_layer_profiles(run, args.trajectory, progress)
        if progress is not None:
            progress.done()
    stats = slip_statistics(run, skip=args.skip, **_detection(args))
    if profiles is not None:
        from analysis.trajectory import profiles_record, summary

        stats["trajectory"] = summary(profiles)
        if args.profiles_out is not None:
            from orchestrate.decks import write_text_atomic

            record = profiles_record(profiles, {"run": args.run, "trajectory": args.trajectory})
            write_text_atomic(Path(args.profiles_out), json.dumps(_json_ready(record)))
    if args.json:
        print(json.dumps(_json_ready(stats), indent=2))
    else:
        left_out = ("first_slip", "window", "convergence", "trajectory")
        rows = {k: v for k, v in stats.items() if k not in left_out and not k.endswith("_n")}
        rows["window"] = "{:.6g} .. {:.6g}".format(*stats["window"])
        _print_table(rows)
        _print_convergence(stats["convergence"], args.running)
        if args.trajectory is not None:
            _print_trajectory(args.trajectory, stats["trajectory"])
            if args.profiles_out is not None:
                print(f"wrote the per-frame profiles to {args.profiles_out}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from analysis import load_run
    from analysis.compare import compare_runs, format_table

    runs = [load_run(path) for path in args.runs]
    rows = compare_runs(runs, skip=args.skip, **_detection(args))
    if args.json:
        print(json.dumps(_json_ready(rows), indent=2))
    else:
        print(format_table(rows, [str(p) for p in args.runs]))
    return 0


def _add_detection(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("slip detection (see analysis/slips.py)")
    g.add_argument("--method", default="velocity", help="velocity (default), force or kinetic")
    g.add_argument(
        "--v-on",
        type=float,
        default=None,
        help="slip starts at V >= v_on (default: the run's V_tr)",
    )
    g.add_argument(
        "--v-off",
        type=float,
        default=None,
        help="slip ends at V < v_off (default: the run's V_tr_off, else v_on)",
    )
    g.add_argument("--min-duration", type=float, default=0.0, help="drop slips shorter than this")
    g.add_argument(
        "--smooth",
        type=float,
        default=0.0,
        help="running-mean window applied before detection (time units)",
    )
    g.add_argument(
        "--force-drop",
        type=float,
        default=None,
        help="method force: least drop of the spring force (default 0.01 m)",
    )
    g.add_argument(
        "--precursor-drop",
        type=float,
        default=0.01,
        help="rho at the plate leaving its stuck value by this marks the precursor",
    )
    g.add_argument("--skip", type=int, default=1, help="slips left out at the start (default 1)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="stickslip",
        description="Stick-slip friction of a sheared granular layer under a spring-pulled "
        "plate: continuum theory, reduced model, MD, and their comparison.",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    c = sub.add_parser("constants", help="the theory's constants (C0, C1, sigma_slip, thresholds)")
    _add_physics(c)
    c.add_argument("--json", action="store_true", help="print JSON")
    c.set_defaults(func=cmd_constants)

    r = sub.add_parser("continuum", help="run the continuum PDE (Eqs. 1-6) or the reduced model")
    r.add_argument("--model", default="pde", help="pde (Eqs. 1-6) or reduced (Eqs. 1, 9)")
    _add_physics(r)
    noise = r.add_argument_group("noise (default: the paper's xi = 1e-6 per step of dt = 0.01)")
    noise.add_argument(
        "--noise",
        type=float,
        default=None,
        help="xi: the most subtracted from rho per node and step; fixed steps of --dt",
    )
    noise.add_argument(
        "--noise-rate",
        type=float,
        default=None,
        help="xi/dt per unit time [1/sqrt(d_p/g)]; adaptive steps unless --dt",
    )
    num = r.add_argument_group("numerics")
    num.add_argument(
        "--t-end", type=float, default=500.0, help="end time [sqrt(d_p/g)] (default 500)"
    )
    num.add_argument("--dt", type=float, default=None, help="fixed time step (default: adaptive)")
    num.add_argument(
        "--rtol", type=float, default=None, help="adaptive steps: relative local error"
    )
    num.add_argument("--dy", type=float, default=None, help="PDE grid spacing [d_p] (default 0.1)")
    num.add_argument(
        "--xi-c",
        type=float,
        default=None,
        help="reduced model: linear-growth/front cut-off [d_p] (default 0.01)",
    )
    num.add_argument(
        "--profile-interval",
        type=float,
        default=0.5,
        help="PDE: time between stored profiles (default 0.5)",
    )
    r.add_argument("--seed", type=int, default=0, help="seed of the noise (default 0)")
    r.add_argument("--out", required=True, help="run file to write (HDF5)")
    r.add_argument("--quiet", action="store_true", help="no progress or summary line")
    r.set_defaults(func=cmd_continuum)

    s = sub.add_parser("sliding", help="steady sliding state at V0 and its linear stability")
    _add_physics(s)
    s.add_argument("--dy", type=float, default=0.1, help="grid spacing [d_p]")
    s.add_argument(
        "--threshold", action="store_true", help="also find the V0 where sliding turns stable"
    )
    s.add_argument("--json", action="store_true", help="print JSON")
    s.set_defaults(func=cmd_sliding)

    a = sub.add_parser("analyze", help="slip statistics of a run file")
    a.add_argument("run", help="run file (HDF5)")
    a.add_argument("--json", action="store_true", help="print one JSON object")
    a.add_argument(
        "--running",
        action="store_true",
        help="also print each statistic's mean +- sem over the first k events, k = 2..n "
        "(always in --json, under convergence)",
    )
    t = a.add_argument_group("MD trajectory (stickslip md --dump-every N)")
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
    _add_detection(a)
    a.set_defaults(func=cmd_analyze)

    w = sub.add_parser("sweep", help="V0 sweep with continuation, both directions, resumable")
    w.add_argument("--model", default="reduced", help="reduced (default), pde or md")
    w.add_argument("--V0", required=True, help="START:STOP:N pulling speeds")
    w.add_argument("--log", action="store_true", help="geometric spacing of V0")
    w.add_argument("--direction", default="both", help="up, down or both (default)")
    w.add_argument("--kappa", type=float, nargs="+", default=[2.7], help="one chain per kappa")
    _add_physics(w, leave_out=("V0", "kappa"))
    w.add_argument("--noise-rate", type=float, default=1e-4, help="noise rate (default 1e-4)")
    w.add_argument(
        "--t-point",
        type=float,
        default=None,
        help="run length per point (default: first loading + --cycles cycles)",
    )
    w.add_argument("--cycles", type=int, default=3, help="slip cycles per point (default 3)")
    w.add_argument("--t-min", type=float, default=0.0, help="least run length per point")
    backend = w.add_argument_group(
        "where the points run (default: a local process pool, which needs no extra "
        "package and starts at once; a Dask cluster spreads the points over many machines)"
    )
    backend.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="process pool: chains run side by side (default: the cores)",
    )
    backend.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run each point as a task on a Dask cluster (pip install 'stickslip[cluster]'): "
        "'local' starts one on this machine, else the scheduler's address (tcp://HOST:8786) "
        "of a cluster started with dask scheduler / dask worker whose workers see --out at "
        "the same path (default: none, the process pool)",
    )
    backend.add_argument(
        "--workers",
        type=int,
        default=None,
        help="--scheduler local: worker processes (default: the cores)",
    )
    w.add_argument(
        "--md",
        nargs="+",
        default=[],
        metavar="NAME=VALUE",
        help="model md: further stickslip md parameters, e.g. grains=500 Lx=50 preload=0.25",
    )
    w.add_argument("--md-cache", default=None, help="model md: the packing cache folder")
    w.add_argument("--out", required=True, help="folder of the sweep (resumed if it exists)")
    w.add_argument("--quiet", action="store_true", help="no progress")
    w.set_defaults(func=cmd_sweep)

    f = sub.add_parser("figures", help="the paper's Figs. 1-4 (PNG, PDF), making the runs")
    f.add_argument("--out", required=True, help="folder (its runs/ are reused)")
    f.add_argument(
        "--md-run-slow",
        default=None,
        help="MD run file at V0 = 0.01 to use (default: a small run is made)",
    )
    f.add_argument("--md-run-fast", default=None, help="MD run file at V0 = 0.1 to use")
    f.add_argument("--jobs", type=int, default=None, help="parallel sweep chains")
    f.add_argument("--quiet", action="store_true", help="no progress")
    f.set_defaults(func=cmd_figures)

    r2 = sub.add_parser("report", help="HTML page: figures and paper-vs-measured table")
    r2.add_argument("folder", help="folder written by stickslip figures")
    r2.set_defaults(func=cmd_report)

    c = sub.add_parser("compare", help="slip statistics of several runs side by side")
    c.add_argument("runs", nargs="+", help="run files (HDF5); differences are against the first")
    c.add_argument("--json", action="store_true", help="print JSON rows")
    _add_detection(c)
    c.set_defaults(func=cmd_compare)

    from orchestrate import cli as md_cli
    from orchestrate import study_cli

    md_cli.add_subcommands(sub)
    study_cli.add_subcommands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    from stickslip.runformat import RunFileError, RunWriteError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ParameterError, RunFileError) as err:
        for line in str(err).splitlines():
            print(f"stickslip {args.command}: error: {line}", file=sys.stderr)
        return 2
    except RunWriteError as err:
        print(f"stickslip {args.command}: error: {err.strerror or err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"stickslip {args.command}: interrupted; no file written", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
