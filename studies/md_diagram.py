"""The MD's stick-slip/sliding diagram in (V0, kappa) beside the theory's.

The MD sweep (:data:`MD_COMMAND`: the paper's size, kappa = 2.7, 5, 10, 20, six pulling
speeds from 0.03 to 1, up from rest and down from the fastest point, each point continuing
its predecessor) is read from ``--md DIR``, then the sweeps that refine it between 0.246 and
0.496, where the coarse points turn to sliding (:data:`REFINE_COMMANDS`: points of at least
100 time units, which replace the coarse sweep's at 0.246 going up). Beside it the PDE
(Eqs. 1-6) is swept over the same kappas on a finer grid (:data:`PDE_V0`, both directions,
the down chains from steady sliding) twice: with the paper's constants and with a
calibration's (``--params FILE``, default the committed one), and each one's linear
threshold of steady sliding is computed (no time runs). For every model and kappa the
boundary per direction is the lowest V0 from which every point at or above it slides
(:func:`stickslip.campaigns.crosscheck.sweep_sliding_threshold`). Both coexist where, at one
V0, the up branch stick-slips and the down branch slides (a hysteresis); the table also names
the V0 where the branches disagree the other way round, which a hysteresis does not make
(:func:`stickslip.analysis.report.coexistence_window`).

    python studies/md_diagram.py --md data/md_diagram/md_sweep data/md_diagram/md_sweep_up \
        data/md_diagram/md_sweep_down --out data/md_diagram

prints the table of docs/results.md, writes ``OUT/diagram.json`` (the boundaries, each MD
point's row) and draws ``OUT/diagram.png``/``.pdf``
(:func:`stickslip.analysis.figures.diagram.diagram_figure`). The PDE sweeps are resumable and
reused (``--pde DIR``, default ``runs/md_diagram_pde``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from stickslip.analysis.figures.diagram import diagram_figure
from stickslip.analysis.report import coexistence_window, joined_sweeps, same_V0
from stickslip.campaigns.crosscheck import (
    column_label,
    constants_of,
    model_sliding_threshold,
    sweep_sliding_threshold,
)
from stickslip.campaigns.sweep import SweepSpec, parse_range, run_sweep
from stickslip.continuum.parameters import ContinuumParameters
from stickslip.core.calibration_file import read_calibration
from stickslip.core.sweeptable import read_table

KAPPAS = (2.7, 5.0, 10.0, 20.0)
MD_COMMAND = (
    "stickslip sweep --model md --md grains=3000 Lx=100 preload=0.25 dt_factor=25 "
    "--md-cache runs/cache --V0 0.03:1:6 --log --direction both --kappa 2.7 5 10 20 "
    "--cycles 2 --jobs 2 --out runs/md_diagram"
)
"""How the MD sweep was made: dt = t_c/25, which the trade study admits for V_m (sliding is
where V_m meets V0); 3000 grains under Lx = 100, the paper's size (in the trade study a
shorter layer at the same depth slips more often). The sweep ran with the cache's absolute
path: a point's key holds the settings, the cache folder among them, so the same command
resumes it only with the same ``--md-cache``."""

REFINE_COMMANDS = tuple(
    "stickslip sweep --model md --md grains=3000 Lx=100 preload=0.25 dt_factor=25 "
    f"--md-cache runs/cache --log --kappa 2.7 5 10 20 --cycles 2 --t-min 100 --jobs 1 {rest}"
    for rest in (
        "--V0 0.246:0.3922:3 --direction up --out runs/md_diagram_up",
        "--V0 0.31:0.496:3 --direction down --out runs/md_diagram_down",
    )
)
"""The refining sweeps (run side by side): up from rest at 0.246, down from rest at 0.496
(where every kappa's coarse points slide both ways), at least 100 time units a point."""

PDE_V0 = "0.03:1:12"
"""The PDE's pulling speeds (log-spaced), the MD's range at twice its density."""

PDE_T_MIN = 400.0
"""Least run length of a PDE point: near the loss of stability of sliding, oscillations
decay over hundreds of time units."""


def pde_sweep(constants: dict, folder: Path, jobs: int | None) -> list[dict]:
    """The PDE's sweep over :data:`KAPPAS` at ``constants`` (over the paper's) into
    ``folder`` (reused where finished)."""
    spec = SweepSpec(
        model="pde",
        V0=tuple(float(v) for v in parse_range(PDE_V0, log=True)),
        kappas=KAPPAS,
        direction="both",
        physics=constants,
        t_min=PDE_T_MIN,
    )
    return run_sweep(spec, folder, jobs=jobs, progress=True)


def boundaries(rows: list[dict], constants: dict | None) -> dict[float, dict]:
    """Per kappa the ``up`` and ``down`` boundaries of sweeps (their ``rows``): the lowest V0
    from which every point at or above it slides (nan where none in range does), each with
    ``DIRECTION_below`` (the point below it, the highest that does not slide; nan where the
    boundary is the lowest point), ``both`` and ``reversed`` (the V0 range where the up
    branch stick-slips and the down branch slides, and the other way round; None where no
    V0 has it); with ``constants`` (a PDE sweep: those over the paper's) sliding's linear
    threshold ``linear`` as well. ``coexistence``, the boundaries' own pair of
    :func:`~stickslip.campaigns.crosscheck.sweep_sliding_threshold`, is kept as it comes;
    ``both`` is the one read from the points."""
    out = {}
    for kappa in KAPPAS:
        found = sweep_sliding_threshold(rows, kappa)
        if found is None:
            continue
        for direction in ("up", "down"):
            V0 = sorted(
                r["V0"] for r in rows if r["kappa"] == kappa and r["direction"] == direction
            )
            edge = found[direction]
            below = [v for v in V0 if not math.isfinite(edge) or v < edge]
            found[f"{direction}_below"] = below[-1] if below else math.nan
        found["both"] = coexistence_window(rows, kappa)
        found["reversed"] = coexistence_window(rows, kappa, reverse=True)
        if constants is not None:
            p = ContinuumParameters(**{**constants, "kappa": kappa})
            found["linear"] = model_sliding_threshold("pde", p)
        out[kappa] = found
    return out


def edge_text(found: dict, direction: str) -> str:
    """Where a direction turns to sliding: between the last point that does not slide and
    the first from which all do; at or below the lowest point; above the highest."""
    edge, below = found[direction], found[f"{direction}_below"]
    if not math.isfinite(edge):
        return f"above {below:.3g}"
    return f"{below:.3g} - {edge:.3g}" if math.isfinite(below) else f"<= {edge:.3g}"


def window_text(window: tuple[float, float] | None) -> str:
    """A V0 range of :func:`~stickslip.analysis.report.coexistence_window` as text."""
    if window is None:
        return "none"
    low, high = window
    return f"{low:.3g}" if same_V0(low, high) else f"{low:.3g} - {high:.3g}"


def table(all_boundaries: dict[str, dict[float, dict]]) -> str:
    """Markdown: per model and kappa, where it turns to sliding going up and coming down,
    the points where both coexist, and (the PDE) sliding's linear threshold."""
    lines = [
        "| model | kappa | slides going up between | slides coming down between | "
        "both coexist at (up stick-slips, down slides) | up slides, down stick-slips at | "
        "sliding linearly stable above |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, per_kappa in all_boundaries.items():
        for kappa, found in per_kappa.items():
            linear = found.get("linear")
            linear = "-" if linear is None else f"{linear:.3g}"
            lines.append(
                f"| {label} | {kappa:g} | {edge_text(found, 'up')} | {edge_text(found, 'down')} "
                f"| {window_text(found['both'])} | {window_text(found['reversed'])} | {linear} |"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--md",
        type=Path,
        nargs="+",
        required=True,
        help="the MD sweep (MD_COMMAND's), then any that refine it (their points join it, "
        "replacing its own at the same kappa, direction and V0)",
    )
    parser.add_argument("--pde", type=Path, default=Path("runs") / "md_diagram_pde")
    parser.add_argument("--out", type=Path, default=Path("data") / "md_diagram")
    parser.add_argument(
        "--params", type=Path, default=Path("data") / "calibration" / "calibration.toml"
    )
    parser.add_argument("--jobs", type=int, default=None, help="PDE processes")
    args = parser.parse_args(argv)
    for folder in args.md:
        if not (folder / "sweep.csv").exists():
            print(f"error: --md {folder}: no sweep.csv (run: {MD_COMMAND})", file=sys.stderr)
            return 2
    md_rows = joined_sweeps([read_table(folder / "sweep.csv") for folder in args.md])
    calibration = read_calibration(args.params)
    sets = {
        "pde (paper)": ("paper", {}),
        column_label("pde", "calibrated", calibration): ("calibrated", constants_of(calibration)),
    }
    found = {"md": boundaries(md_rows, None)}
    for label, (name, constants) in sets.items():
        found[label] = boundaries(pde_sweep(constants, args.pde / name, args.jobs), constants)
    text = table(found)
    print(text)
    args.out.mkdir(parents=True, exist_ok=True)
    record = {
        "md_commands": [MD_COMMAND, *REFINE_COMMANDS],
        "md_sweeps": [str(folder) for folder in args.md],
        "pde_V0": PDE_V0,
        "pde_t_min": PDE_T_MIN,
        "params": str(args.params),
        "constants": constants_of(calibration),
        "boundaries": {
            label: {f"{k:g}": v for k, v in per_kappa.items()} for label, per_kappa in found.items()
        },
        "md_points": md_rows,
    }
    (args.out / "diagram.json").write_text(json.dumps(record, indent=1, default=float))
    drawn = diagram_figure(md_rows, found, args.out / "diagram")
    print("wrote", args.out / "diagram.json", *drawn)
    return 0


if __name__ == "__main__":
    sys.exit(main())
