"""One function per panel of the paper's Figs. 1–4, each drawing from run files into an Axes.

Every function takes loaded :class:`stickslip.core.runformat.Run` objects (or sweep-table rows)
and a matplotlib ``Axes``, and labels the axes with the paper's units: lengths in d_p,
times in sqrt(d_p/g), velocities in sqrt(g d_p), stresses per unit length in m_p g/d_p.
"""

from __future__ import annotations

import numpy as np

from stickslip.analysis.slips import detect_slips, slip_statistics
from stickslip.core.runformat import Run

T_UNIT = r"$t$ [$\sqrt{d_p/g}$]"
V_UNIT = r"[$\sqrt{g d_p}$]"


# ------------------------------------------------------------------ Fig. 1
def sliding_profiles(ax, run: Run) -> None:
    """Fig. 1: rho(y) and v(y)/V of the run's last profile (steady sliding)."""
    prof = run.profiles
    rho, v = prof.rho[-1], prof.v[-1]
    ax.plot(rho, prof.y, label=r"$\rho$")
    ax.plot(v / v[0], prof.y, label=r"$v/V$")
    ax.set_xlabel(r"$\rho$, $v/V$")
    ax.set_ylabel(r"$y$ [$d_p$]")
    ax.set_ylim(max(prof.y.min(), -12.0), 0.0)
    ax.legend(loc="lower left")


def period_vs_noise(ax, runs: dict[float, list[tuple[float, Run]]]) -> None:
    """Fig. 1 inset a: stick-slip period against the noise xi, one line per kappa."""
    for kappa, series in runs.items():
        xi = [x for x, _ in series]
        period = [slip_statistics(r)["period_mean"] for _, r in series]
        ax.semilogx(xi, period, "o-", label=rf"$\kappa = {kappa:g}$")
    ax.set_xlabel(r"noise $\xi$ per step of 0.01")
    ax.set_ylabel(r"period [$\sqrt{d_p/g}$]")
    ax.legend()


def peak_velocity_vs_V0(ax, rows: list[dict]) -> None:
    """Fig. 1 inset b: V_m against V0 for each kappa, up (filled) and down (open) sweeps."""
    kappas = sorted({r["kappa"] for r in rows})
    for i, kappa in enumerate(kappas):
        color = f"C{i}"
        for direction, face in (("up", color), ("down", "none")):
            pts = sorted(
                (r["V0"], r["V_m"])
                for r in rows
                if r["kappa"] == kappa and r["direction"] == direction
            )
            if pts:
                x, y = zip(*pts, strict=True)
                ax.loglog(
                    x,
                    y,
                    "o-" if direction == "up" else "s--",
                    color=color,
                    markerfacecolor=face,
                    label=rf"$\kappa = {kappa:g}$, {direction}",
                )
    lo = min(r["V0"] for r in rows)
    hi = max(r["V0"] for r in rows)
    ax.loglog([lo, hi], [lo, hi], "k-", lw=0.8, label=r"$V_m = V_0$")
    ax.set_xlabel(r"$V_0$ " + V_UNIT)
    ax.set_ylabel(r"$V_m$ " + V_UNIT)
    ax.legend(fontsize="small")


# ------------------------------------------------------------------ Fig. 2
def deflection(ax, run: Run, label: str, t_span: float | None = None) -> None:
    """Fig. 2: spring deflection Delta(t) (the last ``t_span`` of the run)."""
    s = run.series
    keep = s.t >= (s.t[-1] - t_span if t_span else s.t[0])
    ax.plot(s.t[keep], s.Delta[keep], lw=1.0)
    ax.set_title(label, fontsize="medium")
    ax.set_xlabel(T_UNIT)
    ax.set_ylabel(r"$\Delta$ [$d_p$]")


# ------------------------------------------------------------------ Fig. 3
def _slip_window(run: Run, before: float = 5.0, after: float = 5.0):
    slip = detect_slips(run)[0]
    s = run.series
    keep = (s.t >= slip.onset - before) & (s.t <= slip.end + after)
    return slip, keep


def slip_structure(axes, run: Run) -> None:
    """Fig. 3: one slip's V, rho at the plate, |sigma| and F against time from onset."""
    slip, keep = _slip_window(run)
    s = run.series
    t = s.t[keep] - slip.onset
    ax_v, ax_rho, ax_f = axes
    ax_v.plot(t, s.V[keep])
    ax_v.set_ylabel(r"$V$ " + V_UNIT)
    ax_rho.plot(t, s.extra["rho_surface"][keep])
    ax_rho.set_ylabel(r"$\rho(0)$")
    ax_f.plot(t, np.abs(s.sigma[keep]), label=r"$|\sigma|$")
    ax_f.plot(t, s.F[keep], "--", label=r"$F$")
    ax_f.set_ylabel(r"[$m_p g/d_p$]")
    ax_f.legend()
    ax_f.set_xlabel(r"$t - t_{\mathrm{onset}}$ [$\sqrt{d_p/g}$]")


def stress_velocity_loop(ax, runs: dict[float, Run]) -> None:
    """Fig. 3 inset: |sigma|/m against V through one slip, one curve per eps."""
    for eps, run in runs.items():
        slip, _ = _slip_window(run, 0.0, 0.0)
        s = run.series
        inside = (s.t >= slip.onset) & (s.t <= slip.end)
        m = run.parameters["m"]
        ax.plot(
            s.V[inside],
            np.abs(s.sigma[inside]) / m,
            "-" if eps == min(runs) else ":",
            label=rf"$\epsilon = {eps:g}$",
        )
    ax.set_xlabel(r"$V$ " + V_UNIT)
    ax.set_ylabel(r"$|\sigma|/m$")
    ax.legend()


# ------------------------------------------------------------------ Fig. 4
def order_parameter_spacetime(
    ax, run: Run, before: float = 30.0, after: float = 20.0, depth: float = 12.0
):
    """Fig. 4: 1 - rho(y, t) around the last complete slip, on a log colour scale (so the
    precursor, a deficit growing long before the slip, shows beside the slip itself)."""
    from matplotlib.colors import LogNorm

    slips = [e for e in detect_slips(run) if e.complete]
    prof = run.profiles
    if slips:
        t0 = slips[-1].onset
        keep = (prof.t >= t0 - before) & (prof.t <= t0 + after)
    else:
        keep = np.ones(prof.t.size, dtype=bool)
    rows = prof.y >= -depth
    deficit = np.clip(1.0 - prof.rho[keep][:, rows].T.astype(float), 1e-5, 1.0)
    mesh = ax.pcolormesh(
        prof.t[keep],
        prof.y[rows],
        deficit,
        shading="nearest",
        cmap="magma",
        norm=LogNorm(vmin=1e-5, vmax=1.0),
    )
    ax.set_xlabel(T_UNIT)
    ax.set_ylabel(r"$y$ [$d_p$]")
    return mesh
