"""The paper's Figs. 1–4 from the run files in ``DIR/runs`` (see
:mod:`stickslip.campaigns.figure_runs`, which makes them), written as PNG and PDF.

:func:`render_all` draws every figure with the panel functions of
:mod:`stickslip.analysis.figures.panels` and returns each file's caption, which states the model and
resolution behind it.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from stickslip.analysis import load_run  # noqa: E402
from stickslip.analysis.figures import panels  # noqa: E402
from stickslip.analysis.figures.files import save_figure  # noqa: E402
from stickslip.core.paper import FIGURE_KAPPAS, FIGURE_NOISES  # noqa: E402
from stickslip.core.sweeptable import read_table  # noqa: E402


def _md_note(run) -> str:
    p = run.parameters
    return f"MD: {p['grains']} grains, Lx = {p['Lx']:g}, preload {p['preload']:g} of the weight"


def _save(fig, folder: Path, name: str) -> list[Path]:
    return save_figure(fig, folder / name)


def fig1(runs: Path, out: Path) -> str:
    fig, (ax, ax_a, ax_b) = plt.subplots(1, 3, figsize=(15, 4.4))
    fig.subplots_adjust(wspace=0.35)
    sliding = load_run(runs / "fig1_sliding.h5")
    panels.sliding_profiles(ax, sliding)
    ax.set_title(r"$V_0 = 0.2$: stationary sliding (PDE)")
    noise = {
        k: [(xi, load_run(runs / f"fig1a_k{k:g}_xi{xi:g}.h5")) for xi in FIGURE_NOISES]
        for k in FIGURE_KAPPAS
    }
    panels.period_vs_noise(ax_a, noise)
    ax_a.set_title(r"(a) period vs noise, $V_0 = 0.2$ (PDE)")
    panels.peak_velocity_vs_V0(ax_b, read_table(runs / "sweeps" / "sweep.csv"))
    ax_b.set_title("(b) peak plate velocity in a slip (PDE sweeps)")
    _save(fig, out, "fig1")
    return (
        "Fig. 1. Left: rho(y) and v(y)/V of the stationary sliding state at V0 = 0.2, "
        "m = 20, kappa = 2.7 (PDE, dy = 0.1; linearly unstable there, growth rate 0.004, "
        "so it is shown from a run started on it). (a) Stick-slip period at V0 = 0.2 "
        "against xi (per step of 0.01) for kappa = 2.7, 10, 20 (PDE, adaptive steps, "
        "150 time units). (b) V_m against V0, sweeps up from rest (filled) and down from "
        "steady sliding (open), with V_m = V0 (PDE)."
    )


def fig2(runs: Path, out: Path) -> str:
    fig, axes = plt.subplots(3, 2, figsize=(12, 8))
    md = {V0: load_run(runs / f"md_V{V0:g}.h5") for V0 in (0.01, 0.1)}
    for col, (V0, span) in enumerate(((0.01, 300.0), (0.1, 100.0))):
        panels.deflection(
            axes[0, col],
            load_run(runs / f"fig2_pde_V{V0:g}.h5"),
            rf"(a) GL theory (PDE), $V_0 = {V0:g}$",
            span,
        )
        panels.deflection(
            axes[1, col],
            load_run(runs / f"fig2_reduced_V{V0:g}.h5"),
            rf"(b) reduced model, $V_0 = {V0:g}$",
            span,
        )
        panels.deflection(axes[2, col], md[V0], rf"(c) MD, $V_0 = {V0:g}$", None)
    fig.tight_layout()
    _save(fig, out, "fig2")
    return (
        "Fig. 2. Spring deflection Delta(t), m = 20, kappa = 2.7, xi = 1e-6 per step of "
        "0.01: (a) PDE, (b) reduced model (last 300 and 100 time units), (c) "
        f"{_md_note(md[0.01])} (whole runs)."
    )


def fig3(runs: Path, out: Path) -> str:
    fig = plt.figure(figsize=(11, 6))
    grid = fig.add_gridspec(3, 2, width_ratios=(2, 1))
    axes = [fig.add_subplot(grid[i, 0]) for i in range(3)]
    for ax in axes[:-1]:
        ax.tick_params(labelbottom=False)
    runs_eps = {eps: load_run(runs / f"fig3_eps{eps:g}.h5") for eps in (0.02, 0.1)}
    panels.slip_structure(axes, runs_eps[0.02])
    axes[0].set_title(r"one slip at $V_0 = 0.001$ (PDE, $\epsilon = 0.02$)")
    ax_loop = fig.add_subplot(grid[:, 1])
    panels.stress_velocity_loop(ax_loop, runs_eps)
    ax_loop.set_title("inset: friction loop")
    fig.tight_layout()
    _save(fig, out, "fig3")
    return (
        "Fig. 3. The first slip at V0 = 0.001, m = 20, kappa = 2.7 (PDE, dy = 0.1, "
        "adaptive steps): plate velocity, rho at the plate, |sigma| and the spring force "
        "F. Right: |sigma|/m against V through the slip for eps = 0.02 and 0.1."
    )


def fig4(runs: Path, out: Path) -> str:
    fig, (ax_c, ax_md) = plt.subplots(1, 2, figsize=(13, 4.2))
    mesh = panels.order_parameter_spacetime(ax_c, load_run(runs / "fig2_pde_V0.01.h5"))
    fig.colorbar(mesh, ax=ax_c, label=r"$1 - \rho$")
    ax_c.set_title(r"(a) continuum (PDE), $V_0 = 0.01$")
    md = load_run(runs / "md_V0.01.h5")
    mesh = panels.order_parameter_spacetime(ax_md, md, depth=100.0)
    fig.colorbar(mesh, ax=ax_md, label=r"$1 - \rho$ (sliding contacts)")
    ax_md.set_title(r"(b) MD, $V_0 = 0.01$")
    fig.tight_layout()
    _save(fig, out, "fig4")
    return (
        "Fig. 4. Space-time plots of rho around the last slip at V0 = 0.01, m = 20, "
        "kappa = 2.7: (a) PDE (profiles every 0.5 time units), (b) "
        f"{_md_note(md)}, rho = fraction of non-sliding contacts per 1-d_p bin."
    )


def render_all(folder: str | Path) -> dict[str, str]:
    """Draw Figs. 1–4 into ``folder`` from ``folder/runs``; returns {name: caption}."""
    folder = Path(folder)
    runs = folder / "runs"
    return {
        name: make(runs, folder)
        for name, make in (("fig1", fig1), ("fig2", fig2), ("fig3", fig3), ("fig4", fig4))
    }
