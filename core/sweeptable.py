"""The table of a V0 sweep: one row per point, written by :mod:`stickslip.campaigns.sweep` as CSV
(atomically) and read by the figures and the report.

Columns: ``model``, ``kappa``, ``m``, ``direction`` (up, down), ``index`` (position in its
chain), ``V0``, ``regime``, ``n_slips``, ``period_mean``, ``slip_duration_mean``, ``V_m``
(mean peak plate velocity of the slips, or the largest V of the second half when sliding),
``onset_stress_ratio_mean``, ``stress_ratio_mean``, ``v_mean``, ``t_end``, ``wall_time_s``,
``key`` (the point's run file is ``points/KEY.h5`` beside the table). Units as in the run
format.
"""

from __future__ import annotations

import os

from stickslip.core.csvtable import read_csv, write_csv

COLUMNS = (
    "model",
    "kappa",
    "m",
    "direction",
    "index",
    "V0",
    "regime",
    "n_slips",
    "period_mean",
    "slip_duration_mean",
    "V_m",
    "onset_stress_ratio_mean",
    "stress_ratio_mean",
    "v_mean",
    "t_end",
    "wall_time_s",
    "key",
)
TEXT = {"model", "direction", "regime", "key"}


def write_table(rows: list[dict], path: str | os.PathLike) -> None:
    """Write the rows (sorted by kappa, direction, index) as CSV, atomically."""
    order = sorted(rows, key=lambda r: (r["kappa"], r["direction"], r["index"]))
    write_csv(path, COLUMNS, order)


def read_table(path: str | os.PathLike) -> list[dict]:
    """Rows of a sweep table, numbers as floats."""
    return read_csv(path, TEXT)
