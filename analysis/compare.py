"""Slip statistics of several runs side by side (``stickslip compare``).

Each run is analysed with its own default thresholds (its V_tr and V_tr_off) unless the
caller fixes them. Differences are relative to the first run. Where the paper states a
value for the first run's parameters, it is given as a column of its own.
"""

from __future__ import annotations

import math

from analysis.slips import slip_statistics
from stickslip.runformat import Run

STATISTICS = (
    "regime",
    "n_slips",
    "period_mean",
    "slip_duration_mean",
    "onset_stress_ratio_mean",
    "deflection_max_mean",
    "deflection_min_mean",
    "deflection_drop_mean",
    "stress_drop_ratio_mean",
    "v_max_mean",
    "v_mean",
    "stress_ratio_mean",
    "dilation_mean",
    "precursor_lead_mean",
)


def paper_values(run: Run) -> dict[str, str]:
    """What the paper states for a run with these parameters (as text, with its context)."""
    p = run.parameters
    out = {"onset_stress_ratio_mean": "0.32 (continuum; experiment 0.65)"}
    paper_plate = math.isclose(p.get("m", 0), 20) and math.isclose(p.get("kappa", 0), 2.7)
    if paper_plate and math.isclose(p.get("V0", 0), 0.01):
        out["slip_duration_mean"] = "~8 (continuum, V0 = 0.01)"
    if "m" in p and "kappa" in p:
        bound = p["m"] * p.get("delta_star", 0.25) / p["kappa"]
        out["deflection_min_mean"] = f"< m delta*/kappa = {bound:.3g} (MD)"
    return out


def compare_runs(runs: list[Run], **options) -> list[dict]:
    """One row per statistic: the runs' values, their relative differences to the first run
    (None where not numeric), their standard errors where the statistic has one, and the
    paper's value. ``options`` go to :func:`analysis.slips.slip_statistics`."""
    stats = [slip_statistics(run, **options) for run in runs]
    paper = paper_values(runs[0])
    rows = []
    for name in STATISTICS:
        values = [s[name] for s in stats]
        sem_name = name.replace("_mean", "_sem")
        sems = [s.get(sem_name) for s in stats] if name.endswith("_mean") else None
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
                "relative_difference": diffs,
                "paper": paper.get(name),
            }
        )
    return rows


def _cell(value, sem=None, diff=None) -> str:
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
    if diff is not None and math.isfinite(diff) and diff != 0:
        text += f" ({100 * diff:+.1f} %)"
    return text


def format_table(rows: list[dict], names: list[str]) -> str:
    """A markdown table of :func:`compare_runs` rows, runs as columns."""
    header = ["statistic", *names, "paper"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        sems = row["sem"] or [None] * len(row["values"])
        cells = [
            _cell(v, s, d)
            for v, s, d in zip(row["values"], sems, row["relative_difference"], strict=True)
        ]
        lines.append("| " + " | ".join([row["statistic"], *cells, row["paper"] or ""]) + " |")
    return "\n".join(lines)
