"""The slips against the system's length as a figure: per length the complementary
distributions of deflection drop, slip duration and V_m; each statistic's coefficient of
variation against Lx with the lines of no finite-size effect and of Lx^-1/2; and, where the
runs sampled the surface, each slip's extent along the layer and the grains that held the
plate before it, per unit length."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from stickslip.analysis.figures.files import save_figure  # noqa: E402
from stickslip.analysis.finite_size import coefficient_of_variation  # noqa: E402
from stickslip.analysis.statistics import summarize  # noqa: E402

DISTRIBUTIONS = {
    "deflection_drop": r"deflection drop $\Delta_{max} - \Delta_{min}$ [$d_p$]",
    "slip_duration": r"slip duration [$\sqrt{d_p/g}$]",
    "v_max": r"$V_m$ [$\sqrt{g d_p}$]",
}


def pooled(per_seed: list[list[float]]) -> np.ndarray:
    """The finite values of every seed's list, together."""
    values = np.asarray([x for seed in per_seed for x in seed], dtype=float)
    return values[np.isfinite(values)]


def survival(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The complementary distribution P(X >= x) at each sorted value x."""
    x = np.sort(values)
    return x, 1.0 - np.arange(x.size) / x.size


def finite_size_figure(lengths: dict[float, dict], path: str | Path) -> list[Path]:
    """Draw ``lengths`` ({Lx: {"events": ..., "surface": ...}}, each a statistic's values
    per seed, as ``studies/md_finite_size.py`` gathers them) to ``path`` (.png and .pdf)."""
    path = Path(path)
    fig, axes = plt.subplots(2, 3, figsize=(14, 8))
    colours = plt.cm.viridis(np.linspace(0.0, 0.85, max(len(lengths), 1)))
    for ax, (key, label) in zip(axes[0], DISTRIBUTIONS.items(), strict=True):
        for colour, (L, found) in zip(colours, lengths.items(), strict=False):
            values = pooled(found["events"][key])
            if values.size:
                ax.step(*survival(values), where="post", color=colour, label=f"Lx = {L:g}")
                ax.set_yscale("log")
        ax.set_xlabel(label)
        ax.set_ylabel(r"$P(X \geq x)$")
    axes[0][0].legend(fontsize=8)
    ax = axes[1][0]
    Ls = np.array(sorted(lengths))
    for marker, key in zip("osD^", (*DISTRIBUTIONS, "period"), strict=True):
        cvs = [coefficient_of_variation(pooled(lengths[L]["events"][key])) for L in Ls]
        ax.errorbar(Ls, [c for c, _ in cvs], [e for _, e in cvs], fmt=marker, label=key)
    if Ls.size:
        span = np.array([Ls.min() / 1.3, Ls.max() * 1.3])
        ax.plot(span, 0.5 * np.sqrt(span[0] / span), "k:", lw=1, label=r"$\propto L_x^{-1/2}$")
        ax.set_xscale("log")
        ax.set_yscale("log")
    ax.set_xlabel(r"$L_x$ [$d_p$]")
    ax.set_ylabel("coefficient of variation over the slips")
    ax.legend(fontsize=7)
    panels = (
        ("slip_extent", "slip's extent: share of $L_x$ moving at $> V/2$", 1.0),
        ("plate_stuck", "grains stuck to the plate before a slip, per $d_p$", None),
    )
    for ax, (key, label, scale) in zip(axes[1][1:], panels, strict=True):
        drawn = False
        for L in Ls:
            stat = summarize(pooled(lengths[L].get("surface", {}).get(key, [])))
            if stat.n and math.isfinite(stat.mean):
                per = scale or L
                ax.errorbar([L], [stat.mean / per], [stat.sem / per], fmt="o", color="C0")
                ax.annotate(
                    f"{stat.n}",
                    (L, stat.mean / per),
                    fontsize=7,
                    xytext=(4, 4),
                    textcoords="offset points",
                )
                drawn = True
        ax.set_xscale("log")
        ax.set_xlabel(r"$L_x$ [$d_p$]")
        ax.set_ylabel(label)
        if not drawn:
            ax.text(0.5, 0.5, "no runs with surface rows", ha="center", transform=ax.transAxes)
    fig.suptitle("MD slips against the system's length (numbers: slips sampled)")
    fig.tight_layout()
    return save_figure(fig, path)
