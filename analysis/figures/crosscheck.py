"""The cross-check as a figure: one panel per statistic, the scenes along x, the MD's mean
with its standard error and each model's value beside it; a panel whose values are positive
and span more than a factor 5 has a log axis, so that a column far off does not flatten the
others onto the axis."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from stickslip.analysis.crosscheck import columns  # noqa: E402

MARKERS = "osD^vP*X"  # the columns' in their order


def wants_log_axis(values: list[float]) -> bool:
    """Whether a panel of these values reads better on a log axis: all positive, spanning
    more than a factor 5."""
    return bool(values) and min(values) > 0 and max(values) > 5 * min(values)


def crosscheck_figure(record: dict, path: str | Path) -> list[Path]:
    """Draw the record's table (``crosscheck.json``) to ``path`` (.png and .pdf)."""
    rows = record["rows"]
    observables = list(dict.fromkeys(r["observable"] for r in rows))
    scenes = list(dict.fromkeys((r["V0"], r["kappa"]) for r in rows))
    fig, axes = plt.subplots(2, math.ceil(len(observables) / 2), figsize=(12, 6.5), squeeze=False)
    for ax, name in zip(axes.flat, observables, strict=False):
        mine = {(r["V0"], r["kappa"]): r for r in rows if r["observable"] == name}
        present = columns(record)
        drawn = []
        for k, column in enumerate(present):
            xs, ys, es = [], [], []
            for i, scene in enumerate(scenes):
                entry = mine.get(scene, {}).get(column)
                if entry and math.isfinite(entry["mean"]):
                    xs.append(i + 0.6 * (k / max(len(present) - 1, 1) - 0.5))
                    ys.append(entry["mean"])
                    es.append(entry["sem"] if math.isfinite(entry["sem"]) else 0.0)
            ax.errorbar(xs, ys, yerr=es, fmt=MARKERS[k % len(MARKERS)], capsize=3, label=column)
            drawn += ys
        if wants_log_axis(drawn):
            ax.set_yscale("log")
        ax.set_xticks(range(len(scenes)))
        ax.set_xlim(-0.5, len(scenes) - 0.5)
        ax.set_xticklabels([f"V0 {v:g}\nkappa {k:g}" for v, k in scenes], fontsize=8)
        ax.set_title(name.replace("_", " "))
    for ax in list(axes.flat)[len(observables) :]:
        ax.set_visible(False)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8, frameon=False)
    fig.suptitle("MD (mean +- standard error over its slips) against the continuum models")
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    path = Path(path)
    written = []
    for suffix in (".png", ".pdf"):
        target = path.with_suffix(suffix)
        fig.savefig(target, dpi=120)
        written.append(target)
    plt.close(fig)
    return written
