"""One figure per calibration fit (:mod:`stickslip.analysis.calibration`): the data with error
bars and the fitted curve above, the residuals in units of their standard errors below.

Each function writes ``PATH.png`` and ``PATH.pdf`` (for a ``path`` with or without a suffix)
and returns the two paths. Units are the paper's: lengths d_p, times sqrt(d_p/g), strain
rates 1/sqrt(d_p/g), stresses per unit length m_p g/d_p.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib.pyplot as plt  # the package sets the Agg backend
import numpy as np

from stickslip.analysis.calibration import (
    ConstitutiveFit,
    DiffusionFit,
    FluidBranchFit,
    RelaxationFit,
    SlidingProfile,
)
from stickslip.analysis.figures.files import save_figure

T_UNIT = r"$t$ [$\sqrt{d_p/g}$]"


def _panels():
    """A figure with a data panel over a residual panel sharing the x axis."""
    fig, (top, bottom) = plt.subplots(
        2, 1, sharex=True, figsize=(5.5, 5.0), gridspec_kw={"height_ratios": [3, 1]}
    )
    bottom.axhline(0.0, color="k", lw=0.8)
    bottom.set_ylabel("residual / s.e.")
    return fig, top, bottom


def _save(fig, path: str | Path) -> list[Path]:
    """The figure laid out and written (:func:`save_figure`, at 150 dpi)."""
    fig.tight_layout()
    return save_figure(fig, path, dpi=150)


def _fit_label(fit) -> str:
    """The constants of a FitResult with their errors; its residual on a second line."""
    parts = [f"{n} = {fit.values[n]:.4g} ± {fit.standard_errors[n]:.2g}" for n in fit.names]
    return ", ".join(parts) + f"\n$\\chi^2_\\nu$ = {fit.reduced_chi2:.2f}, rms = {fit.rms:.3g}"


def fluid_branch_figure(
    delta: np.ndarray,
    rho: np.ndarray,
    rho_sem: np.ndarray,
    result: FluidBranchFit,
    path: str | Path,
    edges: Sequence[tuple[str, float, float]] = (),
) -> list[Path]:
    """rho against delta = |sigma|/p at uniform delta with the fitted rho_1(delta) of Eq. 2.

    Fluid points filled, the solid branch (left out of the fit) open; the form's edges
    delta_* and delta_c dashed (delta_c named in the legend when it lies far beyond the data);
    ``edges`` (label, value, standard error), the measured edges, as shaded bands. The
    residual panel shows the points' (an edge that was a datum of the fit is the band).
    """
    delta, rho, rho_sem = (np.asarray(a, dtype=float) for a in (delta, rho, rho_sem))
    fig, top, bottom = _panels()
    fl = result.fluid
    top.errorbar(delta[fl], rho[fl], rho_sem[fl], fmt="o", ms=4, label="fluid (fitted)")
    top.errorbar(
        delta[~fl], rho[~fl], rho_sem[~fl], fmt="o", ms=4, mfc="none", label="solid (left out)"
    )
    grid = np.linspace(result.fit.values["delta_star"], delta.max(), 200)
    top.plot(grid, result.curve(grid), "k-", lw=1, label=r"$\rho_1(\delta)$, Eq. 2")
    top.axvline(result.fit.values["delta_star"], color="C2", ls="--", lw=0.8, label=r"$\delta_*$")
    span = delta.max() - delta.min()
    if np.isfinite(result.delta_c) and result.delta_c <= delta.max() + 0.5 * span:
        top.axvline(result.delta_c, color="C3", ls="--", lw=0.8, label=r"$\delta_c$")
    elif np.isfinite(result.delta_c):  # far off the data: named, not drawn
        top.plot([], [], " ", label=rf"$\delta_c$ = {result.delta_c:.3g} (off scale)")
    for k, (label, value, se) in enumerate(edges):
        top.axvspan(value - se, value + se, color=f"C{4 + k}", alpha=0.2, label=label)
    top.set_ylabel(r"$\rho$")
    top.set_title(_fit_label(result.fit), fontsize="x-small")
    top.legend(fontsize="small")
    bottom.plot(delta[fl], result.fit.normalized_residuals[: int(fl.sum())], "o", ms=4)
    bottom.set_xlabel(r"$\delta = |\sigma|/p$")
    return _save(fig, path)


def constitutive_figure(
    profiles: Sequence[SlidingProfile], result: ConstitutiveFit, path: str | Path
) -> list[Path]:
    """The local law of Eq. 3: ln(dv/dy / |sigma|) against ln(1 - rho), one colour per run.

    The line is -ln mu_f + q ln(1 - rho); the fit itself compares each bin's strain rate
    with Eq. 3 differenced over the bins as the data are, so its residuals are shown.
    """
    fig, top, bottom = _panels()
    mu_f, q = result.fit.values["mu_f"], result.fit.values["q"]
    start = 0
    xs = []
    for i, (prof, used, model) in enumerate(
        zip(profiles, result.used, result.model_rate, strict=True)
    ):
        rate = prof.strain_rate[used]
        err = prof.strain_rate_sem[used]
        x = np.log(1.0 - prof.rho[used])
        xs.append(x)
        label = rf"$m$ = {prof.m:g}, $V_0$ = {prof.V0:g}"
        top.errorbar(
            x, np.log(rate / prof.sigma), err / rate, fmt="o", ms=4, color=f"C{i}", label=label
        )
        top.plot(
            x,
            np.log(model / prof.sigma),
            "x",
            color=f"C{i}",
            ms=4,
            label="Eq. 3 over the bins (fit)" if i == 0 else None,
        )
        n = rate.size
        bottom.plot(x, result.fit.normalized_residuals[start : start + n], "o", ms=4, color=f"C{i}")
        start += n
    grid = np.linspace(min(x.min() for x in xs), max(x.max() for x in xs), 50)
    top.plot(grid, -np.log(mu_f) + q * grid, "k-", lw=1, label=r"Eq. 3: $-\ln\mu_f + q\ln(1-\rho)$")
    top.set_ylabel(r"$\ln(\dot\gamma/|\sigma|)$")
    top.set_title(_fit_label(result.fit), fontsize="x-small")
    top.legend(fontsize="x-small")
    bottom.set_xlabel(r"$\ln(1-\rho)$")
    return _save(fig, path)


def diffusion_figure(
    y: np.ndarray, rho: np.ndarray, rho_sem: np.ndarray, result: DiffusionFit, path: str | Path
) -> list[Path]:
    """rho(y) below the sliding plate with the fitted stationary profile of Eq. 2."""
    y, rho, rho_sem = (np.asarray(a, dtype=float) for a in (y, rho, rho_sem))
    fig, top, bottom = _panels()
    top.errorbar(y, rho, rho_sem, fmt="o", ms=4, label="bin means")
    top.plot(result.y, result.rho, "k-", lw=1, label=r"$D\rho'' = f(\rho, \delta(y))$")
    top.plot(y, result.rho_bins, "x", color="k", ms=5, label="model bin means")
    top.set_ylabel(r"$\rho$")
    top.set_title(
        _fit_label(result.fit)
        + rf"; $|\sigma|$ = {result.sigma:.4g} ± {result.sigma_se:.2g}"
        + f" (measured {result.sigma_measured:.4g}, held: residual "
        + f"{result.fit.normalized_residuals[-1]:.2g} s.e.)",
        fontsize="x-small",
    )
    top.legend(fontsize="small")
    bottom.plot(y[result.used], result.fit.normalized_residuals[:-1], "o", ms=4)
    bottom.set_xlabel(r"$y$ [$d_p$]")
    return _save(fig, path)


def relaxation_figure(
    t: np.ndarray, rho: np.ndarray, rho_sem: np.ndarray, result: RelaxationFit, path: str | Path
) -> list[Path]:
    """rho(t) after a step of the stress with the fitted uniform Eq. 2."""
    t, rho, rho_sem = (np.asarray(a, dtype=float) for a in (t, rho, rho_sem))
    fig, top, bottom = _panels()
    top.errorbar(t, rho, rho_sem, fmt="o", ms=3, label="layer mean")
    grid = np.linspace(result.t_step, t.max(), 400)
    top.plot(
        grid,
        result.curve(grid),
        "k-",
        lw=1,
        label=r"$\epsilon\dot\rho = -(\rho-1)(\rho-\rho_1)(\rho-\rho_2)$",
    )
    top.set_ylabel(r"$\rho$")
    top.set_title(_fit_label(result.fit) + rf"; $\tau$ = {result.tau:.3g}", fontsize="x-small")
    top.legend(fontsize="small")
    bottom.plot(t, result.fit.normalized_residuals, "o", ms=3)
    bottom.set_xlabel(T_UNIT)
    return _save(fig, path)
