"""Slip statistics of several runs side by side (``stickslip compare``).

Each run is analysed with its own default thresholds (its V_tr and V_tr_off) unless the
caller fixes them. Differences are relative to the first run. Where the paper states a
value for the first run's parameters, it is given as a column of its own. Each mean over
events comes with its standard error, the number of events behind it and the verdict of
the last-half running-mean rule (:func:`stickslip.analysis.statistics.convergence`): MD runs hold
few
slips.
"""

from __future__ import annotations

import math

from stickslip.analysis.observables import OBSERVABLES, Observable, get
from stickslip.analysis.slips import slip_statistics
from stickslip.core.runformat import Run

RUN = ("regime", "n_slips")
"""The run's regime and slip count, shown before the observables."""


def statistics() -> list[tuple[str, Observable | None]]:
    """The table's rows: the run's :data:`RUN` entries (no observable), then every mean of
    the observable registry in its order (:data:`~stickslip.analysis.observables.OBSERVABLES`;
    a distribution has no row), each as (its key in ``slip_statistics``, its observable)."""
    means = [(o.mean_key, o) for o in OBSERVABLES.values() if not o.distribution]
    return [(name, None) for name in RUN] + means


def paper_values(run: Run) -> dict[str, str]:
    """What the paper states for a run with these parameters (as text, with its context)."""
    p = run.parameters
    out = {get("onset_stress_ratio").mean_key: "0.32 (continuum; experiment 0.65)"}
    paper_plate = math.isclose(p.get("m", 0), 20) and math.isclose(p.get("kappa", 0), 2.7)
    if paper_plate and math.isclose(p.get("V0", 0), 0.01):
        out[get("slip_duration").mean_key] = "~8 (continuum, V0 = 0.01)"
    if "m" in p and "kappa" in p:
        bound = p["m"] * p.get("delta_star", 0.25) / p["kappa"]
        out[get("deflection_after_slip").mean_key] = f"< m delta*/kappa = {bound:.3g} (MD)"
    return out


def compare_runs(runs: list[Run], **options) -> list[dict]:
    """One row per statistic: the runs' values, their relative differences to the first run
    (None where not numeric), and the paper's value; for means over events also their
    standard errors (``sem``), event counts (``n``) and convergence verdicts (``verdict``),
    else None there. ``options`` go to :func:`stickslip.analysis.slips.slip_statistics`."""
    stats = [slip_statistics(run, **options) for run in runs]
    paper = paper_values(runs[0])
    rows = []
    for name, observable in statistics():
        values = [s[name] for s in stats]
        per_event = observable is not None and observable.per_event
        sems = [s[observable.sem_key] for s in stats] if per_event else None
        counts = [s[observable.n_key] for s in stats] if per_event else None
        verdicts = (
            [s["convergence"]["statistics"][observable.key]["verdict"] for s in stats]
            if per_event
            else None
        )
        ref = values[0]
        diffs = []
        for v in values:
            if (
                isinstance(v, str)
                or not isinstance(ref, float)
                or not math.isfinite(ref)
                or ref == 0
            ):
                diffs.append(None)
            else:
                diffs.append((v - ref) / abs(ref))
        rows.append(
            {
                "statistic": name,
                "values": values,
                "sem": sems,
                "n": counts,
                "verdict": verdicts,
                "relative_difference": diffs,
                "paper": paper.get(name),
            }
        )
    return rows


def _cell(value, sem=None, diff=None, n=None, verdict=None) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, int):
        text = str(value)
    elif value is None or not math.isfinite(value):
        return "-"
    else:
        text = f"{value:.4g}"
        if sem is not None and math.isfinite(sem):
            text += f" +- {sem:.2g}"
    if n is not None:
        text += f" [n = {n}, {verdict}]"
    if diff is not None and math.isfinite(diff) and diff != 0:
        text += f" ({100 * diff:+.1f} %)"
    return text


def format_table(rows: list[dict], names: list[str]) -> str:
    """A markdown table of :func:`compare_runs` rows, runs as columns: value +- sem
    [n = events, verdict] (relative difference)."""
    header = ["statistic", *names, "paper"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        none = [None] * len(row["values"])
        cells = [
            _cell(*c)
            for c in zip(
                row["values"],
                row["sem"] or none,
                row["relative_difference"],
                row["n"] or none,
                row["verdict"] or none,
                strict=True,
            )
        ]
        lines.append("| " + " | ".join([row["statistic"], *cells, row["paper"] or ""]) + " |")
    return "\n".join(lines)
