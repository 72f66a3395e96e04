"""The ``tradeoff`` and ``scene`` subcommands of ``stickslip`` (see :mod:`orchestrate.tradeoff`
and :mod:`orchestrate.scenes`)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from stickslip.tradetable import FOLDER
from stickslip.validation import one_of, raise_problems


def cmd_tradeoff(args: argparse.Namespace) -> int:
    from analysis.tradeoff_plots import pareto_front, plot_all
    from orchestrate.tradeoff import QUICK, Study, continuum_tradeoff
    from stickslip.tradetable import write_table

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    say = (lambda text: None) if args.quiet else (lambda text: print(text, file=sys.stderr))
    rows = continuum_tradeoff(QUICK if args.quick else Study(), announce=say)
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
    from orchestrate.scenes import MD_QUESTIONS, MODELS, answer, choose, load_table, read_scene

    raise_problems([None if args.model is None else one_of("model", args.model, MODELS)])
    scene = read_scene(args.file)
    rows = [] if scene.question in MD_QUESTIONS else load_table(args.table)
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
        result = answer(scene, choice, md_out=Path(args.out) if args.out else None)
        report.update(answer=result["value"], error=result["error"], wall_s=result["wall_s"])
    if args.json:
        print(json.dumps(report, indent=2, default=lambda x: None if x != x else x))
        return 0
    for key, value in report.items():
        shown = f"{value:.6g}" if isinstance(value, float) and math.isfinite(value) else value
        print(f"{key:<22} {shown}")
    return 0


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    """Add ``tradeoff`` and ``scene`` to the ``stickslip`` command's subparsers."""
    t = sub.add_parser(
        "tradeoff", help="measure error against cost for each resolution knob (trade table)"
    )
    t.add_argument(
        "--out",
        default=str(FOLDER),
        help="folder for tradeoff.csv and the Pareto plots (default: data/tradeoff here)",
    )
    t.add_argument("--quick", action="store_true", help="a small study (seconds), for a first look")
    t.add_argument("--quiet", action="store_true", help="no line per run")
    t.set_defaults(func=cmd_tradeoff)

    s = sub.add_parser("scene", help="answer a scene file's question with the cheapest model")
    s.add_argument("file", help="scene file (TOML; see scenes/)")
    s.add_argument("--model", default=None, help="use this model (reduced, pde, sliding, md)")
    s.add_argument(
        "--table", default=None, help="trade table (default: data/tradeoff/tradeoff.csv)"
    )
    s.add_argument(
        "--dry-run", action="store_true", help="say what would run, and why; run nothing"
    )
    s.add_argument("--out", default=None, help="MD questions: keep the MD run file here")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=cmd_scene)
