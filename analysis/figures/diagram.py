"""The stick-slip/sliding diagram in (V0, kappa) as a figure: each swept point's regime going
up and coming down, the boundaries of the models beside it, and V_m against V0 per kappa
(the paper's Fig. 1, inset b)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from stickslip.analysis.figures.files import save_figure  # noqa: E402
from stickslip.analysis.figures.panels import V_UNIT, peak_velocity_vs_V0  # noqa: E402

REGIME_MARKERS = {"stick-slip": "o", "oscillating sliding": "D", "sliding": "s"}
"""Marker of each regime; filled where the plate sticks between slips."""

OFFSET = 1.06
"""Up points are drawn at kappa * OFFSET, down points at kappa / OFFSET."""


def regime_points(ax, rows: list[dict]) -> None:
    """Every point of a sweep in the (V0, kappa) plane: its marker the regime, up points
    (colour C0) just above the chain's kappa, down points (C3) just below it."""
    for direction, colour, shift in (("up", "C0", OFFSET), ("down", "C3", 1.0 / OFFSET)):
        for regime, marker in REGIME_MARKERS.items():
            pts = [
                (r["V0"], r["kappa"] * shift)
                for r in rows
                if r["direction"] == direction and r["regime"] == regime
            ]
            if pts:
                x, y = zip(*pts, strict=True)
                ax.scatter(
                    x,
                    y,
                    marker=marker,
                    s=46,
                    facecolors=colour if regime == "stick-slip" else "none",
                    edgecolors=colour,
                    label=f"MD {direction}: {regime}",
                )


BOUNDARY_STYLES = {"up": ("-", "^"), "down": ("--", "v"), "linear": (":", None)}
"""Line and marker of each boundary: going up, coming down, sliding's linear threshold."""


def boundary_lines(
    ax,
    boundaries: Mapping[str, Mapping[float, Mapping[str, float]]],
    beyond: float = 1.0,
) -> None:
    """Each model's boundaries against kappa, the first model's in black, the others in
    colour: ``boundaries[label][kappa]`` holds ``up`` and ``down`` (the lowest V0 from which
    every point above slides, per direction; nan where none in the range does, drawn as
    ``>`` at ``beyond``, the range's end) and optionally ``linear`` (where steady sliding
    turns linearly stable; nan where undecided, left out)."""
    for i, (label, per_kappa) in enumerate(boundaries.items()):
        colour = "k" if i == 0 else f"C{i}"
        kappas = np.array(sorted(per_kappa))
        for key, (style, marker) in BOUNDARY_STYLES.items():
            if not any(key in per_kappa[k] for k in kappas):
                continue
            V0 = np.array([per_kappa[k].get(key, math.nan) for k in kappas], dtype=float)
            none = ~np.isfinite(V0)
            if marker is not None and none.any():  # none in range: beyond the range
                V0[none] = beyond
                ax.plot(V0[none], kappas[none], ">", color=colour, markersize=10)
            ax.plot(V0, kappas, style, color=colour, marker=marker, label=f"{label}: {key}")


def diagram_figure(
    md_rows: list[dict],
    boundaries: Mapping[str, Mapping[float, Mapping[str, float]]],
    path: str | Path,
) -> list[Path]:
    """Draw the MD sweep's points, the ``boundaries`` (:func:`boundary_lines`) and the MD's
    V_m against V0 per kappa to ``path`` (.png and .pdf); returns the files."""
    path = Path(path)
    fig, (ax, ax_v) = plt.subplots(1, 2, figsize=(14, 5.5))
    regime_points(ax, md_rows)
    boundary_lines(ax, boundaries, beyond=max(r["V0"] for r in md_rows))
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"$V_0$ " + V_UNIT)
    ax.set_ylabel(r"$\kappa$ [$m_p g / d_p^2$]")
    kappas = sorted({r["kappa"] for r in md_rows})
    ax.set_yticks(kappas, [f"{k:g}" for k in kappas], minor=False)
    ax.set_yticks([], minor=True)
    ax.set_title("points: MD; lines: the lowest V0 from which all slide")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    peak_velocity_vs_V0(ax_v, md_rows)
    ax_v.set_title(r"MD: $V_m$ against $V_0$, up (filled) and down (open)")
    fig.tight_layout()
    return save_figure(fig, path)
