"""The cross-check table of the theory against the MD (made by
:mod:`stickslip.campaigns.crosscheck`, stored as ``crosscheck.json``), as Markdown and HTML:
each statistic at each scene for every column, mean +- standard error (number of slips),
and each model's difference to the MD in combined standard errors; where a model did not
stick-slip, its regime (e.g. "stuck") in place of the numbers; then per scene the joint test
of each column over all the statistics (T^2, its degrees of freedom, the p-value; the MD
cell: the slips behind the MD's covariance)."""

from __future__ import annotations

import html
import json
import math
from pathlib import Path

ROW_KEYS = ("V0", "kappa", "observable")


def read_record(path: str | Path) -> dict:
    return json.loads(Path(path).read_text())


def _cell(entry: dict | None, md: bool) -> str:
    if not entry:
        return "-"
    if not math.isfinite(entry.get("mean", math.nan)):  # no events to average: the regime
        return f"{entry['regime']} ({entry.get('n', 0)})" if entry.get("regime") else "-"
    sem = entry.get("sem", math.nan)
    text = f"{entry['mean']:.4g}"
    if math.isfinite(sem):
        text += f" +- {sem:.2g}"
    text += f" ({entry.get('n', 0)})"
    if not md and math.isfinite(entry.get("z", math.nan)):
        text += f", z = {entry['z']:+.1f}"
    return text


def columns(record: dict) -> list[str]:
    """The record's columns in their order (the MD first)."""
    found = dict.fromkeys(k for r in record["rows"] for k in r if k not in ROW_KEYS)
    return list(found)


def rows_as_cells(record: dict) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the table (the columns present in the record)."""
    present = columns(record)
    header = ["V0", "kappa", "statistic", *present]
    rows = []
    for r in record["rows"]:
        cells = [f"{r['V0']:g}", f"{r['kappa']:g}", r["observable"]]
        cells += [_cell(r.get(c), c == "md") for c in present]
        rows.append(cells)
    tests = {}
    for t in record.get("joint", []):
        tests.setdefault((t["V0"], t["kappa"]), {})[t["column"]] = t
    for (V0, kappa), found in tests.items():
        slips = max(t["slips"] for t in found.values())
        cells = [f"{V0:g}", f"{kappa:g}", "joint test", f"{slips} slips"]
        for c in present[1:]:
            t = found.get(c)
            if t is None or not math.isfinite(t["T2"]):
                cells.append("-")
            else:
                cells.append(f"T2 = {t['T2']:.3g} ({t['dof']}), p = {t['p']:.2g}")
        rows.append(cells)
    for kappa, found in record.get("thresholds", {}).items():
        cells = ["-", kappa, "sliding above V0"]
        for c in present:
            value = found.get(c)
            if isinstance(value, dict):  # the MD's sweep: up and down branches
                up, down = value.get("up"), value.get("down")
                cells.append(f"up {up:.3g}, down {down:.3g}")
            else:
                cells.append("-" if value is None or not math.isfinite(value) else f"{value:.3g}")
        rows.append(cells)
    return header, rows


def markdown_table(record: dict) -> str:
    header, rows = rows_as_cells(record)
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cells) + " |" for cells in rows]
    return "\n".join(lines)


def html_table(record: dict) -> str:
    header, rows = rows_as_cells(record)
    parts = ["<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>"]
    for cells in rows:
        parts.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>")
    parts.append("</table>")
    return "\n".join(parts)
