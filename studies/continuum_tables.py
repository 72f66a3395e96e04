"""Regenerate the continuum tables quoted in the README (docs/continuum-results.md).

Usage::

    python studies/continuum_tables.py [SECTION ...] > docs/continuum-results.md

Sections: constants, tslip, reduced, noise, depth, sliding, convergence, cutoff
(default: all).
Every number is measured here by running the models; nothing is typed in. The whole set
takes about 10 minutes on one core.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from stickslip.analysis.slips import SLIDING_REGIMES, detect_slips, slip_statistics
from stickslip.continuum.analytic import (
    slip_duration,
    slip_duration_as_printed,
    slip_stress,
    summary,
)
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.continuum.pde import run_pde
from stickslip.continuum.reduced import run_reduced
from stickslip.continuum.sliding import leading_eigenvalue, stability_threshold, steady_sliding
from stickslip.continuum.stepping import StepControl
from stickslip.continuum.stuck_state import stuck_threshold
from stickslip.core.paper import FIGURE_KAPPAS, FIGURE_NOISES, NOISE_STEP

P = ContinuumParameters()
NOISE = Noise.paper()


def _t_end(p: ContinuumParameters, n_cycles: int = 3) -> float:
    """Long enough for the first slip and ``n_cycles`` more (generous estimate)."""
    first = 0.4 * p.m / (p.kappa * p.V0)
    cycle = 0.2 * p.m / (p.kappa * p.V0) + 4 * math.pi / p.omega
    return first + n_cycles * cycle


def _row(cells) -> str:
    return "| " + " | ".join(cells) + " |"


def _table(header, rows) -> str:
    lines = [_row(header), _row(["---"] * len(header))]
    lines += [_row(r) for r in rows]
    return "\n".join(lines)


def constants() -> str:
    rows = [[k, f"{v:.6g}"] for k, v in summary(P).items()]
    rows.append(["delta_stuck_threshold", f"{stuck_threshold(P):.6g}"])
    return "## Constants (m = 20, kappa = 2.7, paper's GL parameters)\n\n" + _table(
        ["quantity", "value"], rows
    )


def tslip() -> str:
    rows = []
    for V0 in (0.01, 0.003, 0.001, 0.0003):
        p = P.replace(V0=V0)
        run = run_pde(p, NOISE, t_end=_t_end(p, 1))
        slips = [s for s in detect_slips(run)[1:] if s.complete] or detect_slips(run)[:1]
        slip = slips[0]
        sigma_max = slip.onset_stress_ratio * p.m
        sigma_slip = slip.slip_stress_ratio * p.m
        rows.append(
            [
                f"{V0:g}",
                f"{slip.duration:.3f}",
                f"{sigma_max:.3f}",
                f"{sigma_slip:.3f}",
                f"{slip_duration(sigma_max, sigma_slip, p):.3f}",
                f"{slip_duration(sigma_max, slip_stress(p), p):.3f}",
                f"{slip_duration_as_printed(sigma_max, sigma_slip, p):.3f}",
                f"{math.pi / p.omega:.3f}",
            ]
        )
    header = [
        "V0",
        "T_slip (PDE)",
        "sigma_max",
        "mean slip stress",
        "Eq. 10 derived",
        "Eq. 10 derived, sqrt(C1/C0)",
        "Eq. 10 printed",
        "pi/omega",
    ]
    return (
        "## Slip duration T_slip (PDE, m = 20, kappa = 2.7, xi = 1e-6 per 0.01)\n\n"
        "Eq. 10 is evaluated with the measured stress at onset and the time-averaged |sigma| "
        "of the same slip (second slip of the run), and with the paper's sqrt(C1/C0).\n\n"
        + _table(header, rows)
    )


def _observables(run, p) -> dict:
    stats = slip_statistics(run)
    if stats["regime"] in SLIDING_REGIMES:
        return {"regime": "sliding", "period": math.nan, "T_slip": math.nan, "V_m": p.V0}
    return {
        "regime": stats["regime"],
        "period": stats["period_mean"],
        "T_slip": stats["slip_duration_mean"],
        "V_m": stats["v_max_mean"],
    }


def reduced() -> str:
    rows = []
    for kappa in (2.7, 10.0):
        for V0 in (0.001, 0.003, 0.01, 0.03, 0.1, 0.2, 0.3):
            p = P.replace(kappa=kappa, V0=V0)
            t_end = _t_end(p, 4)
            pde = _observables(run_pde(p, NOISE, t_end=t_end), p)
            red = _observables(run_reduced(p, NOISE, t_end=t_end), p)
            cells = [f"{kappa:g}", f"{V0:g}"]
            for key in ("period", "T_slip", "V_m"):
                cells += [f"{pde[key]:.4g}", f"{red[key]:.4g}"]
            cells += [pde["regime"], red["regime"]]
            rows.append(cells)
    header = [
        "kappa",
        "V0",
        "period PDE",
        "period reduced",
        "T_slip PDE",
        "T_slip reduced",
        "V_m PDE",
        "V_m reduced",
        "regime PDE",
        "regime reduced",
    ]
    return (
        "## Reduced model (Eqs. 1, 9) against the PDE (Eqs. 1-6)\n\n"
        "Both from rest, xi = 1e-6 per 0.01 (rate 1e-4), reduced xi_c = 0.01; means over the "
        "slips after the first. V_m is the peak plate velocity of a slip (V0 when sliding).\n\n"
        + _table(header, rows)
    )


def noise() -> str:
    threshold = stuck_threshold(P)
    xis = FIGURE_NOISES
    rows = []
    for xi in xis:
        stats = slip_statistics(run_pde(P, Noise.from_per_step(xi, NOISE_STEP), t_end=_t_end(P, 2)))
        rows.append(
            [
                f"{xi:g}",
                f"{xi / NOISE_STEP:g}",
                f"{stats['period_mean']:.3f}",
                f"{stats['onset_stress_ratio_mean']:.4f}",
                f"{stats['onset_stress_ratio_mean'] - threshold:+.4f}",
            ]
        )
    slow = _table(
        ["xi per step of 0.01", "rate", "period", "onset |sigma|/m", "onset - threshold"], rows
    )
    rows = []
    for kappa in FIGURE_KAPPAS:
        p = P.replace(V0=0.2, kappa=kappa)
        runs = [run_pde(p, Noise.from_per_step(xi, NOISE_STEP), t_end=300.0) for xi in xis]
        periods = [slip_statistics(run)["period_mean"] for run in runs]
        steps = -np.diff(periods)
        rows.append(
            [f"{kappa:g}", *(f"{v:.3f}" for v in periods), " / ".join(f"{d:.2f}" for d in steps)]
        )
    fast = _table(["kappa", *(f"xi = {xi:g}" for xi in xis), "drop per decade"], rows)
    return (
        "## Period against the noise xi (PDE, per step of 0.01)\n\n"
        f"V0 = 0.01, kappa = 2.7 (stuck-state threshold delta_0 = {threshold:.4f}):\n\n"
        + slow
        + "\n\nV0 = 0.2, as in the paper's Fig. 1 inset a (stick-slip: sliding is unstable "
        "there, see the stability table):\n\n" + fast
    )


def depth() -> str:
    rows = []
    for Ly in (5.0, 10.0, 20.0, 40.0):
        p = P.replace(Ly=Ly)
        stats = slip_statistics(run_pde(p, NOISE, t_end=_t_end(p, 1)))
        sliding = steady_sliding(p.replace(V0=0.5))
        rows.append(
            [
                f"{Ly:g}",
                f"{stats['period_mean']:.4f}",
                f"{stats['onset_stress_ratio_mean']:.5f}",
                f"{stuck_threshold(p):.6f}",
                f"{sliding.stress_ratio:.6f}",
            ]
        )
    return (
        "## Sensitivity to the modelled depth Ly (PDE, V0 = 0.01; sliding at V0 = 0.5)\n\n"
        + _table(["Ly", "period", "onset |sigma|/m", "stuck threshold", "sliding |sigma|/m"], rows)
    )


def sliding() -> str:
    rows = []
    for kappa in FIGURE_KAPPAS:
        p = P.replace(kappa=kappa)
        V_c = stability_threshold(p)
        lam = leading_eigenvalue(p.replace(V0=0.2), steady_sliding(p.replace(V0=0.2)))
        rows.append(
            [
                f"{kappa:g}",
                f"{V_c:.4f}",
                f"{lam.real:+.5f} {lam.imag:+.4f}i",
                "stable" if lam.real < 0 else "unstable",
            ]
        )
    return "## Linear stability of steady sliding (m = 20)\n\n" + _table(
        [
            "kappa",
            "V0 above which sliding is stable",
            "leading eigenvalue at V0 = 0.2",
            "V0 = 0.2",
        ],
        rows,
    )


def convergence() -> str:
    p = P.replace(kappa=10.0)

    def observe(dt, dy):
        start = time.perf_counter()
        run = run_pde(p, NOISE, t_end=112.0, dy=dy, control=StepControl(dt=dt))
        wall = time.perf_counter() - start
        a, b = detect_slips(run)[:2]
        return np.array([b.onset - a.onset, a.onset_stress_ratio]), wall

    def study(values, run_at, ref_value):
        rows, prev = [], None
        ref, _ = run_at(ref_value)
        for v in values:
            value, wall = run_at(v)
            err = np.abs(value - ref)
            order = "" if prev is None else " / ".join(f"{o:.2f}" for o in np.log2(prev / err))
            rows.append([f"{v:g}", f"{err[0]:.2e}", f"{err[1]:.2e}", order, f"{wall:.2f}"])
            prev = err
        return rows

    header = ["step", "period error", "onset |sigma|/m error", "order", "wall s"]
    in_dt = study((0.4, 0.2, 0.1, 0.05, 0.025), lambda dt: observe(dt, 0.2), 0.0125)
    in_dy = study((0.8, 0.4, 0.2, 0.1, 0.05), lambda dy: observe(0.025, dy), 0.025)
    adaptive = []
    for rtol in (1e-3, 1e-4, 1e-5, 1e-6):
        start = time.perf_counter()
        run = run_pde(p, NOISE, t_end=112.0, control=StepControl(rtol=rtol, h_max=0.3))
        wall = time.perf_counter() - start
        a, b = detect_slips(run)[:2]
        adaptive.append(
            [
                f"{rtol:g}",
                f"{b.onset - a.onset:.4f}",
                f"{a.onset_stress_ratio:.6f}",
                f"{a.duration:.4f}",
                str(run.attrs["n_steps"]),
                f"{wall:.2f}",
            ]
        )
    return (
        "## Convergence (PDE, kappa = 10, noise rate 1e-4)\n\n"
        "Errors against the finest level; order = log2 of successive error ratios "
        "(period / onset). The noise draws differ between levels, which limits the finest "
        "ones to about 1e-3 in the period.\n\n"
        "Fixed steps dt, dy = 0.2, against dt = 0.0125:\n\n"
        + _table(header, in_dt)
        + "\n\nGrid dy, fixed dt = 0.025, against dy = 0.025:\n\n"
        + _table(header, in_dy)
        + "\n\nAdaptive steps (default grid dy = 0.1, h_max = 0.3):\n\n"
        + _table(
            ["rtol", "period", "onset |sigma|/m", "first slip duration", "steps", "wall s"],
            adaptive,
        )
    )


def cutoff() -> str:
    rows = []
    for rate in (1e-8, 1e-4):
        for xi_c in (1e-4, 1e-3, 1e-2):
            try:
                stats = slip_statistics(run_reduced(P, Noise(rate=rate), t_end=400.0, xi_c=xi_c))
            except ValueError as err:  # a cut-off below the noise floor is refused
                rows.append([f"{rate:g}", f"{xi_c:g}", str(err), "", ""])
                continue
            rows.append(
                [
                    f"{rate:g}",
                    f"{xi_c:g}",
                    f"{stats['period_mean']:.3f}",
                    f"{stats['onset_stress_ratio_mean']:.4f}",
                    f"{stats['slip_duration_mean']:.3f}",
                ]
            )
    return "## Reduced model: the cut-off xi_c (V0 = 0.01, kappa = 2.7)\n\n" + _table(
        ["noise rate", "xi_c", "period", "onset |sigma|/m", "T_slip"], rows
    )


SECTIONS = {
    f.__name__: f for f in (constants, tslip, reduced, noise, depth, sliding, convergence, cutoff)
}


def main(names: list[str]) -> None:
    print("# Continuum results (generated by `python studies/continuum_tables.py`)\n")
    for name in names or SECTIONS:
        start = time.perf_counter()
        print(SECTIONS[name]())
        print(f"\n_{name}: {time.perf_counter() - start:.0f} s_\n", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
