"""The speed-for-accuracy table: one row per (model and resolution, observable).

Written by :mod:`stickslip.campaigns.tradeoff` (``stickslip tradeoff``) as CSV, atomically, and read
by the Pareto plots and by ``stickslip scene`` to choose the cheapest model and resolution
that answers a question within the tolerance asked.

Columns:

``scene``
    The physics the row was measured at, e.g. ``stick-slip V0=0.01 kappa=2.7``.
``model``, ``knob``, ``knob_value``, ``settings``
    The model (``pde``, ``reduced``, ``sliding``, ``md``), the knob varied in this series
    (``dy``, ``dt``, ``rtol``, ...), its value, and every resolution setting of the run as
    ``name=value`` pairs separated by spaces (what ``stickslip scene`` passes back).
``observable``, ``value``, ``reference``, ``rel_error``
    The answer, the reference it is measured against (a Richardson extrapolation of the
    finest runs; see the ``reference`` column's source in ``reference_from``) and
    |value - reference| / |reference|.
``sem``
    The statistical standard error of ``value`` where it is a mean over events of a noisy
    model (MD), else 0 (the continuum's noise scatter is measured by its ``seed`` rows).
``reference_from``
    How the reference was made, e.g. ``pde dy->0 (Richardson, dy = 0.05, 0.025)``.
``wall_s``, ``t_span``, ``cost``
    Wall seconds of the run, the simulated time it covered (0 for a direct solve), and the
    cost: wall seconds per simulated time unit where the answer is a time series
    (stick-slip), wall seconds to the answer where it is a state (steady sliding). All
    timings of one table are measured in the same run, so their ratios hold; absolute
    times drift.
"""

from __future__ import annotations

import os

from stickslip.core.csvtable import read_csv, write_csv

COLUMNS = (
    "scene",
    "model",
    "knob",
    "knob_value",
    "settings",
    "observable",
    "value",
    "reference",
    "rel_error",
    "sem",
    "reference_from",
    "wall_s",
    "t_span",
    "cost",
)
TEXT = {"scene", "model", "knob", "settings", "observable", "reference_from"}


def settings_text(settings: dict) -> str:
    """``{'dy': 0.1, 'rtol': 1e-5}`` as ``dy=0.1 rtol=1e-05``."""
    return " ".join(
        f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in settings.items()
    )


def parse_settings(text: str) -> dict:
    """The inverse of :func:`settings_text` (numbers as floats, ``None`` kept)."""
    out: dict = {}
    for pair in text.split():
        name, value = pair.split("=", 1)
        try:
            out[name] = float(value)
        except ValueError:
            out[name] = None if value == "None" else value
    return out


def write_table(rows: list[dict], path: str | os.PathLike) -> None:
    """Write the rows (sorted by scene, observable, model, knob, value) as CSV, atomically."""
    order = sorted(
        rows, key=lambda r: (r["scene"], r["observable"], r["model"], r["knob"], r["knob_value"])
    )
    write_csv(path, COLUMNS, order)


def read_table(path: str | os.PathLike) -> list[dict]:
    """Rows of a trade table, numbers as floats (``sem`` 0 where a table lacks it)."""
    return [{"sem": 0.0, **row} for row in read_csv(path, TEXT)]
