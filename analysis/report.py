"""``stickslip report DIR``: one HTML page with the figures and a table "paper says / we
measure / model / resolution" for each number the paper states.

Every measured value is computed here from the run files and sweep table in ``DIR/runs``
(made by ``stickslip figures``); nothing is typed in except the paper's statements. MD
means over slips carry their standard error and the number of slips behind them, and each
MD run gets a table of how its event statistics converge with the number of slips
(:func:`stickslip.analysis.statistics.convergence`).
"""

from __future__ import annotations

import html
import math
from pathlib import Path

from stickslip.analysis import load_run
from stickslip.analysis.crosscheck import html_table, read_record
from stickslip.analysis.slips import SLIDING_REGIMES, slip_statistics
from stickslip.continuum.analytic import front_constants
from stickslip.continuum.parameters import ContinuumParameters
from stickslip.core.paper import FIGURE_NOISES
from stickslip.core.sweeptable import read_table

SETTINGS = {
    "grains": "{:.0f} grains",
    "Lx": "Lx = {:g}",
    "dy": "dy = {:.3g}",
    "dt": "dt = {:.3g}",
    "rtol": "adaptive rtol = {:g}",
    "xi_c": "xi_c = {:g}",
    "preload": "preload {:g}",
    "noise_rate": "noise rate {:g}",
}
"""The numerical settings a run file may record, in the order and words of :func:`resolution`."""


def resolution(run) -> str:
    """The numerical settings of a run, in words: those of :data:`SETTINGS` its file records
    (its time step, else its adaptive tolerance), whichever the model."""
    p = run.parameters
    shown = [k for k in SETTINGS if p.get(k) is not None and not (k == "rtol" and p.get("dt"))]
    return ", ".join(SETTINGS[k].format(p[k]) for k in shown)


def _fmt(x, digits=4) -> str:
    return (
        "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{digits}g}"
    )


def with_events(stats: dict, name: str) -> str:
    """An event statistic's mean +- its standard error, and the events behind it, e.g.
    ``0.3809 +- 0.014 (6 slips, converged)``."""
    c = stats["convergence"]["statistics"][name]
    return f"{_fmt(c['mean'])} +- {_fmt(c['sem'], 2)} ({c['n']} slips, {c['verdict']})"


def convergence_table(title: str, stats: dict) -> str:
    """HTML table of a run's event statistics: mean +- sem, the slips behind each, the
    running mean over the first half of them, the largest deviation and the verdict."""
    parts = [
        f"<h2>{html.escape(title)}</h2>",
        f"<p>{html.escape(stats['convergence']['rule'])}.</p>",
        "<table><tr><th>statistic</th><th>mean +- sem</th><th>slips n</th>"
        "<th>mean of the first ceil(n/2)</th><th>largest deviation (sem)</th>"
        "<th>verdict</th></tr>",
    ]
    for name, c in stats["convergence"]["statistics"].items():
        k_half = math.ceil(c["n"] / 2)  # running means start at k = 2
        half = c["running_mean"][k_half - 2] if k_half >= 2 else math.nan
        cells = (
            name,
            f"{_fmt(c['mean'])} +- {_fmt(c['sem'], 2)}",
            str(c["n"]),
            _fmt(half),
            _fmt(c["largest_deviation"], 3),
            c["verdict"],
        )
        parts.append("<tr>" + "".join(f"<td>{html.escape(x)}</td>" for x in cells) + "</tr>")
    parts.append("</table>")
    return "\n".join(parts)


V0_RTOL = 0.01
"""Two sweep points at pulling speeds within this relative difference are at the same V0:
sweeps over different ranges put their common points a rounding apart (0.3101, 0.3106)."""


def same_V0(a: float, b: float) -> bool:
    """Whether two sweep points' pulling speeds are the same to :data:`V0_RTOL`."""
    return abs(a - b) <= V0_RTOL * max(abs(a), abs(b))


def joined_sweeps(sweeps: list[list[dict]]) -> list[dict]:
    """The rows of several sweeps, a later sweep's point replacing an earlier one's at the same
    kappa, direction and V0 (:func:`same_V0`): a refining sweep runs longer points."""
    out: list[dict] = []
    for rows in sweeps:
        for r in rows:
            out = [
                o
                for o in out
                if (o["kappa"], o["direction"]) != (r["kappa"], r["direction"])
                or not same_V0(o["V0"], r["V0"])
            ]
            out.append(r)
    return out


def coexistence_window(
    rows: list[dict], kappa: float, reverse: bool = False
) -> tuple[float, float] | None:
    """The V0 range where the up branch stick-slips and the down branch slides, the two
    branches' points matched by :func:`same_V0` (``reverse``: where the up branch slides and
    the down branch stick-slips, which a hysteresis does not make); None where no V0 has both.
    """
    up = [r for r in rows if r["kappa"] == kappa and r["direction"] == "up"]
    down = [r for r in rows if r["kappa"] == kappa and r["direction"] == "down"]
    first, then = (
        (SLIDING_REGIMES, ("stick-slip",)) if reverse else (("stick-slip",), SLIDING_REGIMES)
    )
    both = sorted(
        u["V0"]
        for u in up
        if u["regime"] in first
        and any(same_V0(u["V0"], d["V0"]) and d["regime"] in then for d in down)
    )
    return (both[0], both[-1]) if both else None


MD_RUNS = ("md_V0.01", "md_V0.1")
"""The MD runs of a figures folder: their means over slips carry their standard errors."""
ONSET_NOTES = {
    "fig2_pde_V0.01": "above the stuck state's linear threshold 0.3534; weak noise cannot "
    "undercut it (README)",
    "fig2_reduced_V0.01": "its growth rate ignores diffusion and the depth dependence",
    "md_V0.01": "small system; one event per few hundred time units",
}
"""The runs whose slip onsets the table compares with the paper's, and a note on each."""


def table_rows(runs: Path) -> list[dict]:
    """One row per number the paper states."""
    rows = []

    def add(paper, measured, model, res, note=""):
        rows.append(
            {"paper": paper, "measured": measured, "model": model, "resolution": res, "note": note}
        )

    p = ContinuumParameters()
    C0, C1 = front_constants(p)
    add(
        "C0 = 12.65, C1 = 326.4",
        f"C0 = {C0:.4g}, C1 = {C1:.4g}",
        "closed form",
        "exact",
        "computed from the GL parameters",
    )
    stats = {}
    for name in ONSET_NOTES:
        run = load_run(runs / f"{name}.h5")
        stats[name] = (run, slip_statistics(run))
    for name, note in ONSET_NOTES.items():
        run, s = stats[name]
        add(
            "slip onset at delta(0) = |sigma|/m ~ 0.32 (V0 = 0.01)",
            with_events(s, "onset_stress_ratio")
            if name in MD_RUNS
            else _fmt(s["onset_stress_ratio_mean"]),
            run.model,
            resolution(run),
            note,
        )
    for name in ("fig2_pde_V0.01", "fig2_reduced_V0.01"):
        run, s = stats[name]
        add(
            "T_slip ~ 8 at V0 = 0.01",
            _fmt(s["slip_duration_mean"]),
            run.model,
            resolution(run),
            "the printed Eq. 10 gives ~8; the derived one ~8.9",
        )
    slow = load_run(runs / "fig3_eps0.02.h5")
    s = slip_statistics(slow, skip=0)
    add(
        "T_slip -> pi/omega as V0 -> 0 (pi/omega = 8.55)",
        f"{_fmt(s['slip_duration_mean'])} at V0 = 0.001",
        "pde",
        resolution(slow),
        "the stress is not constant in a slip, which Eq. 10 assumes",
    )
    sweep = read_table(runs / "sweeps" / "sweep.csv")
    window = coexistence_window(sweep, 2.7)
    add(
        "discontinuous transition with a coexistence window in V0 (kappa = 2.7)",
        "none found"
        if window is None
        else f"both branches for V0 in [{window[0]:g}, {window[1]:g}]",
        "pde",
        f"sweep of {len({r['V0'] for r in sweep})} V0 values, up from rest, down from "
        "steady sliding",
        "linear stability: sliding stable above V0 = 0.229 (README)",
    )
    drops = []
    for xi_lo, xi_hi in zip(FIGURE_NOISES[:-1], FIGURE_NOISES[1:], strict=True):
        lo = slip_statistics(load_run(runs / f"fig1a_k2.7_xi{xi_lo:g}.h5"))["period_mean"]
        hi = slip_statistics(load_run(runs / f"fig1a_k2.7_xi{xi_hi:g}.h5"))["period_mean"]
        drops.append(lo - hi)
    add(
        "period ~ log(1/xi) (V0 = 0.2)",
        "drops per decade of xi: " + ", ".join(_fmt(d, 3) for d in drops),
        "pde",
        "adaptive rtol = 1e-5, 150 time units per xi",
        "equal drops = logarithmic",
    )
    md, s = stats["md_V0.01"]
    bound = md.parameters["m"] * 0.25 / md.parameters["kappa"]
    add(
        "MD: the deflection falls below m g delta*/kappa after a slip",
        f"|Delta| after slips {with_events(s, 'deflection_min')} (m delta*/kappa = {bound:.3g})",
        "md",
        resolution(md),
    )
    add(
        "MD: dilation of the layer lets the plate slip farther",
        f"plate rises {with_events(s, 'dilation')} d_p in a slip",
        "md",
        resolution(md),
    )
    return rows


def write_report(folder: str | Path, captions: dict[str, str] | None = None) -> Path:
    """Write ``folder/report.html`` from what ``folder`` holds: the figures and runs of
    ``stickslip figures`` (the paper's numbers against ours), the cross-check of
    ``stickslip crosscheck`` (``crosscheck.json``), or both."""
    folder = Path(folder)
    parts = [
        "<!doctype html><meta charset='utf-8'><title>stickslip report</title>",
        "<style>body{font-family:sans-serif;max-width:1200px;margin:auto}"
        "td,th{border:1px solid #aaa;padding:4px}table{border-collapse:collapse}</style>",
        "<h1>Stick-slip of a granular layer: paper against measurement</h1>",
    ]
    if (folder / "runs").is_dir():  # stickslip figures --out DIR
        parts.append(
            "<table><tr><th>paper says</th><th>we measure</th><th>model</th>"
            "<th>resolution</th><th>note</th></tr>"
        )
        for r in table_rows(folder / "runs"):
            parts.append(
                "<tr>"
                + "".join(
                    f"<td>{html.escape(str(r[k]))}</td>"
                    for k in ("paper", "measured", "model", "resolution", "note")
                )
                + "</tr>"
            )
        parts.append("</table>")
    if (folder / "crosscheck.json").exists():  # stickslip crosscheck --out DIR
        record = read_record(folder / "crosscheck.json")
        parts.append("<h2>The theory against our MD</h2>")
        parts.append(
            "<p>Each statistic's mean +- standard error over the slips (their number), and "
            "each model's difference to the MD in combined standard errors (z).</p>"
        )
        parts.append(html_table(record))
        if (folder / "crosscheck.png").exists():
            parts.append("<img src='crosscheck.png' style='max-width:100%'>")
    for name in MD_RUNS:
        if (folder / "runs" / f"{name}.h5").exists():
            run = load_run(folder / "runs" / f"{name}.h5")
            title = f"MD slip statistics and their convergence: {name} ({resolution(run)})"
            parts.append(convergence_table(title, slip_statistics(run)))
    captions = captions or {}
    for name in ("fig1", "fig2", "fig3", "fig4"):
        if (folder / f"{name}.png").exists():
            parts.append(f"<h2>{name}</h2><img src='{name}.png' style='max-width:100%'>")
            parts.append(f"<p>{html.escape(captions.get(name, ''))}</p>")
    path = folder / "report.html"
    path.write_text("\n".join(parts))
    return path
