"""``stickslip sweep``, ``figures``, ``tradeoff`` and ``scene``: work over many runs
(:mod:`stickslip.campaigns`), any registered model by name."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
from pathlib import Path

from stickslip.analysis.observables import STICK_SLIP
from stickslip.campaigns import registry
from stickslip.campaigns.crosscheck import CALIBRATED_MODELS, PAPER_MODELS
from stickslip.cli.options import (
    add_backend,
    add_model_options,
    add_params,
    add_physics,
    calibrated,
    model_settings,
    physics,
)
from stickslip.core.paper import NOISE_RATE
from stickslip.core.resources import TRADE_FOLDER
from stickslip.core.validation import ParameterError, in_range, one_of, raise_problems

SWEPT_MODELS = registry.names(time_run=True)


def cmd_sweep(args: argparse.Namespace) -> int:
    from stickslip.campaigns.sweep import SweepSpec, parse_range, run_sweep

    raise_problems([one_of("model", args.model, SWEPT_MODELS)])
    settings = model_settings(args, args.model)
    if args.md or args.md_cache:
        if not registry.get(args.model).separate_process:
            raise ParameterError(
                [f"md = {args.md!r}: MD options apply only to model = 'md' (not {args.model!r})"]
            )
        settings.update(_md_options(args.md))
        if args.md_cache:
            settings["cache"] = args.md_cache
    spec = SweepSpec(
        model=args.model,
        V0=tuple(parse_range(args.V0, args.log)),
        kappas=tuple(args.kappa),
        direction=args.direction,
        noise_rate=args.noise_rate,
        physics=physics(args, leave_out=("V0", "kappa")),
        t_point=args.t_point,
        cycles=args.cycles,
        t_min=args.t_min,
        settings=settings,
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
    """``["grains=500", "Lx=50"]`` as ``{"grains": 500, "Lx": 50.0}`` (``--md`` of sweep):
    each a setting of the md model (:func:`stickslip.campaigns.registry.get`), of its type."""
    options = registry.get("md").options
    kinds = {o.name: o.type for o in options}
    found, problems = {}, []
    for pair in pairs:
        name, _, value = pair.partition("=")
        if name not in kinds:
            valid = ", ".join(sorted(kinds))
            problems.append(f"md option {name!r} is unknown (valid: {valid})")
            continue
        try:
            number = float(value)
            found[name] = int(number) if kinds[name] is int and number.is_integer() else number
        except ValueError:
            problems.append(f"md = {pair!r} is not NAME=NUMBER")
    if problems:
        raise ParameterError(problems)
    return found


def cmd_figures(args: argparse.Namespace) -> int:
    from stickslip.analysis.figures import render_all
    from stickslip.campaigns.figure_runs import ensure_figure_runs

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


def cmd_tradeoff(args: argparse.Namespace) -> int:
    from stickslip.analysis.tradeoff_plots import pareto_front, plot_all
    from stickslip.campaigns.tradeoff import QUICK, Study, continuum_tradeoff
    from stickslip.core.tradetable import write_table

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    say = (lambda text: None) if args.quiet else (lambda text: print(text, file=sys.stderr))
    rows = continuum_tradeoff(QUICK if args.quick else Study(), announce=say, jobs=args.jobs)
    write_table(rows, out / "tradeoff.csv")
    plots = plot_all(rows, out)
    print(f"wrote {out / 'tradeoff.csv'} ({len(rows)} rows) and {len(plots)} Pareto plots")
    main_scenes = sorted({r["scene"] for r in rows if r["knob"] != "seed"})
    for scene in main_scenes:
        for name in sorted({r["observable"] for r in rows if r["scene"] == scene}):
            mine = [r for r in rows if r["scene"] == scene and r["observable"] == name]
            print(f"\n{name} ({scene}), reference {mine[0]['reference']:.6g}; Pareto front:")
            for r in pareto_front([r for r in mine if r["knob"] != "seed"]):
                print(
                    f"  {r['model']:<8} {r['settings']:<24} error {r['rel_error']:.2e}  "
                    f"cost {r['cost']:.2e}"
                )
    return 0


def cmd_scene(args: argparse.Namespace) -> int:
    from stickslip.campaigns.scenes import answer, asks_md, choose, load_table, read_scene

    raise_problems([None if args.model is None else one_of("model", args.model, registry.names())])
    scene = read_scene(args.file)
    if args.params is not None:
        scene = dataclasses.replace(scene, constants=calibrated(args))
        scene.physics()  # the constants' own ranges
    if args.seeds is not None:
        raise_problems([in_range("seeds", args.seeds, 1, 10_000)])
        scene = dataclasses.replace(scene, md={**scene.md, "seeds": args.seeds})
    rows = [] if asks_md(scene, args.model) else load_table(args.table)
    choice = choose(scene, rows, args.model)
    report = {
        "scene": scene.name,
        "question": scene.question,
        "tolerance": scene.tolerance,
        "model": choice.model,
        "settings": choice.settings,
        "why": choice.reason,
        "table_error_relative": choice.table_error,
        "error_bound_relative": choice.bound,
        "estimated_cost": choice.cost,
    }
    if not args.dry_run:
        say = (lambda text: None) if args.json else (lambda text: print(text, file=sys.stderr))
        result = answer(
            scene,
            choice,
            md_out=Path(args.out) if args.out else None,
            jobs=args.jobs,
            scheduler=args.scheduler,
            workers=args.workers,
            say=say,
        )
        report.update(answer=result.pop("value"), error=result.pop("error"))
        report.update(result)
    if args.json:
        print(json.dumps(report, indent=2, default=lambda x: None if x != x else x))
        return 0
    for key, value in report.items():
        shown = f"{value:.6g}" if isinstance(value, float) and math.isfinite(value) else value
        print(f"{key:<22} {shown}")
    return 0


def _md_folders(pairs: list[str]) -> dict:
    """``["0.01,2.7=DIR", ...]`` as ``{(0.01, 2.7): Path(DIR)}``."""
    found, problems = {}, []
    for pair in pairs:
        scene, _, folder = pair.partition("=")
        try:
            V0, kappa = (float(x) for x in scene.split(","))
        except ValueError:
            problems.append(f"md = {pair!r} is not V0,KAPPA=FOLDER")
            continue
        if not Path(folder).is_dir():
            problems.append(f"md = {pair!r}: {folder!r} is not a folder")
        found[(V0, kappa)] = Path(folder)
    raise_problems(problems)
    return found


def _variant_files(specs: list[str]) -> dict[str, str]:
    """``LABEL=FILE`` specs as label -> file, every bad one named before anything runs."""
    found, problems = {}, []
    for spec in specs:
        label, sep, path = spec.partition("=")
        if not sep or not label or label in ("paper", "calibrated"):
            problems.append(f"variant = {spec!r}; valid: LABEL=FILE, LABEL not paper or calibrated")
        elif not Path(path).is_file():
            problems.append(f"variant = {spec!r}: no such calibration file")
        else:
            found[label] = path
    if problems:
        raise ParameterError(problems)
    return found


def _continuum_stick_slip(model: str) -> str | None:
    """None where ``model`` is a continuum model that stick-slips, else what is wrong."""
    names = registry.names(answering=STICK_SLIP)
    usable = [n for n in names if not registry.get(n).separate_process]
    if model in usable:
        return None
    return f"models = {model!r} is not a continuum stick-slip model; valid: {', '.join(usable)}"


def cmd_crosscheck(args: argparse.Namespace) -> int:
    from stickslip.analysis.crosscheck import markdown_table
    from stickslip.analysis.figures.crosscheck import crosscheck_figure
    from stickslip.campaigns import crosscheck
    from stickslip.core.atomic import write_text_atomic
    from stickslip.core.calibration_file import at_sliding_tolerance, read_calibration
    from stickslip.core.runformat import git_commit

    folders = _md_folders(args.md)
    problems = [in_range("draws", args.draws, 0, 10_000), in_range("slips", args.slips, 1, 1000)]
    problems.append(in_range("max_t_end", args.max_t_end, 1.0, 1e7))
    problems += [_continuum_stick_slip(model) for model in args.models]
    if args.md_sweep is not None and not (Path(args.md_sweep) / "sweep.csv").is_file():
        problems.append(f"md_sweep = {args.md_sweep!r} holds no sweep.csv")
    raise_problems(problems)
    files = ({"calibrated": args.params} if args.params else {}) | _variant_files(args.variant)
    for tolerance in args.sliding_tolerance or ():
        files[f"tol{tolerance:g}"] = str(at_sliding_tolerance(args.calibrations, tolerance))
    calibrations, sources = {}, {}
    for label, path in files.items():
        calibrations[label], sources[label] = read_calibration(path), path
    say = (lambda text: None) if args.quiet else (lambda text: print(text, file=sys.stderr))
    jobs = args.jobs or os.cpu_count() or 1
    store = Path(args.out) / "models"
    rows, joint = crosscheck.crosscheck(
        folders,
        calibrations,
        slips=args.slips,
        draws=args.draws,
        models=args.models,
        fitted_noise=args.fitted_noise,
        max_t_end=args.max_t_end,
        jobs=jobs,
        store=store,
        say=say,
    )
    kappas = sorted({kappa for _, kappa in folders})
    sweep = Path(args.md_sweep) if args.md_sweep else None
    record = {
        "rows": rows,
        "thresholds": {
            f"{k:g}": crosscheck.thresholds(sweep, calibrations, k, args.models) for k in kappas
        },
        "md_parameters": {
            f"V0={v:g} kappa={k:g}": crosscheck.md_parameters_of(f) for (v, k), f in folders.items()
        },
        "md_runs": crosscheck.source_runs(folders),
        "joint": joint,
        "draws": args.draws,
        "noise": "fitted" if args.fitted_noise else "paper",
        "calibrations": {
            label: {
                "file": sources[label],
                "constants": crosscheck.constants_of(c),
                "sliding_tolerance": c.sliding_tolerance,
                "gates": {m: {"passed": g.passed, "rms": g.rms} for m, g in c.gates.items()},
            }
            for label, c in calibrations.items()
        },
        "command": " ".join(["stickslip", *sys.argv[1:]]),
        "git_commit": git_commit(),
    }
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "crosscheck.json", json.dumps(record, indent=1, default=float))
    table = markdown_table(record)
    write_text_atomic(out / "crosscheck.md", table + "\n")
    crosscheck_figure(record, out / "crosscheck")
    print(table)
    return 0


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    """Add ``sweep``, ``figures``, ``tradeoff``, ``scene`` and ``crosscheck``."""
    w = sub.add_parser("sweep", help="V0 sweep with continuation, both directions, resumable")
    w.add_argument(
        "--model", default="reduced", help=f"{', '.join(SWEPT_MODELS)} (default reduced)"
    )
    w.add_argument("--V0", required=True, help="START:STOP:N pulling speeds")
    w.add_argument("--log", action="store_true", help="geometric spacing of V0")
    w.add_argument("--direction", default="both", help="up, down or both (default)")
    w.add_argument("--kappa", type=float, nargs="+", default=[2.7], help="one chain per kappa")
    add_physics(w, leave_out=("V0", "kappa"))
    w.add_argument(
        "--noise-rate", type=float, default=NOISE_RATE, help=f"noise rate (default {NOISE_RATE:g})"
    )
    add_model_options(w, tuple(m for m in SWEPT_MODELS if not registry.get(m).separate_process))
    w.add_argument(
        "--t-point",
        type=float,
        default=None,
        help="run length per point (default: first loading + --cycles cycles)",
    )
    w.add_argument("--cycles", type=int, default=3, help="slip cycles per point (default 3)")
    w.add_argument("--t-min", type=float, default=0.0, help="least run length per point")
    add_backend(w, "chains (each point a task on a cluster)")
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
    add_backend(f, "sweep chains", cluster=False)
    f.add_argument("--quiet", action="store_true", help="no progress")
    f.set_defaults(func=cmd_figures)

    t = sub.add_parser(
        "tradeoff", help="measure error against cost for each resolution knob (trade table)"
    )
    t.add_argument(
        "--out",
        default=str(TRADE_FOLDER),
        help="folder for tradeoff.csv and the Pareto plots (default: data/tradeoff of the "
        "current folder, the repository's when run from its root)",
    )
    t.add_argument("--quick", action="store_true", help="a small study (seconds), for a first look")
    add_backend(t, "timed runs", cluster=False, jobs=1)
    t.add_argument("--quiet", action="store_true", help="no line per run")
    t.set_defaults(func=cmd_tradeoff)

    s = sub.add_parser("scene", help="answer a scene file's question with the cheapest model")
    s.add_argument(
        "file", help="scene file (TOML), or the name of a shipped scene (fig2_period, ...)"
    )
    s.add_argument("--model", default=None, help=f"use this model ({', '.join(registry.names())})")
    s.add_argument(
        "--table", default=None, help="trade table (default: the shipped data/tradeoff one)"
    )
    s.add_argument(
        "--dry-run", action="store_true", help="say what would run, and why; run nothing"
    )
    s.add_argument(
        "--out",
        default=None,
        help="MD: the folder of its runs (asked again, the answer reuses them; default "
        "runs/scenes/NAME-KEY of the current folder)",
    )
    s.add_argument("--seeds", type=int, default=None, help="MD: independent packings (default 2)")
    add_backend(s, "MD seeds")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    add_params(s)
    s.set_defaults(func=cmd_scene)

    x = sub.add_parser(
        "crosscheck",
        help="the MD's slip statistics against the PDE (paper's and calibrated constants) and "
        "the reduced model, in standard errors",
    )
    x.add_argument(
        "--md",
        nargs="+",
        required=True,
        metavar="V0,KAPPA=FOLDER",
        help="an MD ensemble folder per scene (stickslip md --seeds, or an MD scene's --out)",
    )
    x.add_argument("--md-sweep", default=None, help="an MD V0 sweep folder (the MD's threshold)")
    x.add_argument("--slips", type=int, default=8, help="continuum slips per scene (default 8)")
    x.add_argument(
        "--draws",
        type=int,
        default=30,
        help="continuum runs per model column, each with its own noise seed and its own draw "
        "of the constants from the calibration's covariance (default 30; 0: one run at the "
        "constants)",
    )
    x.add_argument(
        "--models",
        nargs="+",
        default=list(CALIBRATED_MODELS),
        metavar="MODEL",
        help="the continuum models of the columns: each with every calibration (where it "
        "holds the model's settings, or its constants are Eq. 2's), those of "
        f"{', '.join(PAPER_MODELS)} also at the paper's constants "
        f"(default: {' '.join(CALIBRATED_MODELS)})",
    )
    x.add_argument(
        "--fitted-noise",
        action="store_true",
        help="run each calibration at its fitted noise rate (its file's noise_rate), drawn "
        "from its error (default: the paper's rate, 1e-4, for every column)",
    )
    x.add_argument(
        "--max-t-end",
        type=float,
        default=20000.0,
        help="the longest continuum run, for a model slow to slip [sqrt(d_p/g)] (default 20000)",
    )
    add_backend(x, "continuum runs", cluster=False)
    x.add_argument("--out", required=True, help="folder for crosscheck.json, .md and the figure")
    x.add_argument("--quiet", action="store_true", help="no progress")
    add_params(x)
    x.add_argument(
        "--variant",
        nargs="+",
        default=[],
        metavar="LABEL=FILE",
        help="further calibration files, each with columns 'pde (LABEL)' and 'reduced (LABEL)' "
        "(--params FILE's are labelled 'calibrated')",
    )
    x.add_argument(
        "--sliding-tolerance",
        type=float,
        nargs="+",
        default=None,
        metavar="TOL",
        help="also the calibrations of --calibrations fitted at these sliding tolerances (the "
        "file whose sliding_tolerance is TOL), labelled 'tolTOL'",
    )
    x.add_argument(
        "--calibrations",
        default=str(Path("data") / "calibration"),
        help="the folder of calibration files for --sliding-tolerance (default data/calibration)",
    )
    x.set_defaults(func=cmd_crosscheck)
