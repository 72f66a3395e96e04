"""Speed of the continuum solvers, as ratios measured side by side in one run.

    python bench/bench_continuum.py [--repeat N]

Prints wall seconds per simulated time unit (one core, V0 = 0.01, m = 20, kappa = 2.7, the
paper's noise) for

* an explicit finite-difference baseline of the same Eqs. 1-6 (forward Euler, the step
  limited by diffusion, dt = 0.9 eps dy^2 / (2 D), on the PDE's default grid), timed over a
  short segment (its cost per step does not depend on the phase);
* the PDE on its default grid with its default adaptive steps, over 1000 time units
  (about ten slip cycles), and with fixed steps dt = 0.01;
* the reduced model (Eqs. 1, 9) with its default adaptive steps (BDF up to order 3, rtol
  1e-4) over the same span, and at order 2 (the PDE's BDF2);

then the ratios and the wall time of one slip cycle of each. Targets (issue 2): one cycle in
under 2 s; PDE >= 100x the explicit baseline; reduced >= 100x the PDE.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from stickslip.analysis.slips import slip_statistics
from stickslip.continuum.order_parameter import DepthGrid, reaction
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.continuum.pde import DEFAULT_DY, run_pde
from stickslip.continuum.plate import fluidity_integral
from stickslip.continuum.reduced import run_reduced
from stickslip.continuum.stepping import StepControl

P = ContinuumParameters()
NOISE = Noise.from_per_step(1e-6, 0.01)
SPAN = 1000.0


def explicit_baseline(
    t_span: float, p: ContinuumParameters = P, dy: float = DEFAULT_DY, seed: int = 0
) -> float:
    """Forward Euler on Eqs. 1-6 (same switch and noise) from rest; returns wall seconds."""
    grid = DepthGrid.uniform(p.Ly, dy)
    dt = 0.9 * p.eps * grid.dy**2 / (2 * p.D)
    rng = np.random.default_rng(seed)
    rho = np.ones(grid.size)
    Delta, V, slipping = 0.0, 0.0, False
    inv_p = 1.0 / (p.m - grid.y)
    start = time.perf_counter()
    for _ in range(int(t_span / dt)):
        I = fluidity_integral(rho, grid, p.q)
        if slipping:
            sigma = -p.mu_f * V / I
            V += dt * (sigma + p.kappa * Delta) / p.m
            slipping = V >= p.V_tr
        else:
            sigma = -p.kappa * Delta
            V = -sigma * I / p.mu_f
            slipping = V >= p.V_tr
        Delta += dt * (p.V0 - V)
        rho += dt / p.eps * (p.D * grid.laplacian(rho) - reaction(rho, -sigma * inv_p, p))
        rho -= rng.random(grid.size) * (NOISE.rate * dt)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1, help="take the best of N")
    args = parser.parse_args()
    best = {}
    for _ in range(args.repeat):
        segment = 2.0
        timings = {"explicit": explicit_baseline(segment) / segment}
        pde = run_pde(P, NOISE, t_end=SPAN)
        timings["pde"] = pde.wall_time_s / SPAN
        fixed = run_pde(P, NOISE, t_end=200.0, control=StepControl(dt=0.01))
        timings["pde_dt_0.01"] = fixed.wall_time_s / 200.0
        red = run_reduced(P, NOISE, t_end=SPAN)
        timings["reduced"] = red.wall_time_s / SPAN
        timings["reduced_bdf2"] = run_reduced(P, NOISE, t_end=SPAN, order=2).wall_time_s / SPAN
        for key, value in timings.items():
            best[key] = min(best.get(key, np.inf), value)
    period = slip_statistics(pde)["period_mean"]
    print("wall seconds per simulated time unit (V0 = 0.01, one core):")
    for key, value in best.items():
        print(f"  {key:<12} {value:.3e}")
    print(
        f"PDE slip cycle: period {period:.1f}, {best['pde'] * period:.2f} s per cycle "
        "(target < 2 s)"
    )
    print(
        f"PDE / explicit baseline speed-up: {best['explicit'] / best['pde']:.0f}x (target >= 100x)"
    )
    reduced_period = slip_statistics(red)["period_mean"]
    print(
        f"reduced slip cycle: period {reduced_period:.1f}, "
        f"{best['reduced'] * reduced_period * 1e3:.2f} ms per cycle"
    )
    print(
        f"reduced / PDE speed-up:           {best['pde'] / best['reduced']:.1f}x (target >= 100x)"
    )
    print(f"reduced order 2 / order 3:        {best['reduced_bdf2'] / best['reduced']:.2f}x slower")
    print(f"PDE fixed dt = 0.01 / adaptive:   {best['pde_dt_0.01'] / best['pde']:.1f}x slower")


if __name__ == "__main__":
    main()
