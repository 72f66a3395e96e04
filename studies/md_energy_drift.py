"""Energy conservation of the MD integration against the time step (the dt bound of
:mod:`stickslip.orchestrate.parameters`).

An undriven (V0 = 0), undamped (gamma_n = gamma_t = 0), frictionless (mu = 0) packing under
its plate conserves its mechanical energy

    E = sum 1/2 m v^2 + sum 1/2 I omega^2 + sum m g y + sum F_n^2/(2 kn) + 1/2 K Delta^2

(translational and rotational kinetic energy of the grains and the plate, gravity, the
Hookean normal contacts, F_n = kn delta, and the spring), so any change of E is integration
error. The packing (prepared as usual, with damping) is read, the contacts are made elastic
and frictionless, the grains get random velocities (``velocity ... create``, kinetic energy
``E_kin0``; several seeds), and the run is integrated for ``--time`` at dt = t_c/f for each
factor f, where t_c is the undamped collision time of the two lightest grains (the damped
t_c of the default contacts is 0.05 % longer). Printed per f, relative to E_kin0:

* drift: E(T) - E(0), from a straight-line fit of E(t) over the run (sign kept);
* spread: the largest |E(t) - E(0)| seen (the worst of the seeds).

The bound of :mod:`stickslip.orchestrate.parameters` (dt <= t_c/25) is the largest dt of the table
whose spread stays within 5 % for every seed.

Friction is off because Coulomb sliding dissipates energy, which would hide the integration
error. Run as::

    python studies/md_energy_drift.py [--grains 300 --Lx 30 --time 5 --factors 50,30,...]
                                      [--seeds 7,8,9]

and it prints a Markdown table (docs/md.md quotes it).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from stickslip.orchestrate.decks import render_shear
from stickslip.orchestrate.engine import Engine
from stickslip.orchestrate.packing import ensure_packing
from stickslip.orchestrate.parameters import MDParameters, collision_time

GRAIN, PLATE = 1, 3


def mechanical_energy(eng: Engine, p: MDParameters) -> tuple[float, float]:
    """(E, kinetic part) of the packing now (one rank; the contacts computed on this step)."""
    types = eng.atoms("type")
    mass, radius = eng.atoms("rmass"), eng.atoms("radius")
    v, omega, x = eng.atoms("v"), eng.atoms("omega"), eng.atoms("x")
    moving = (types == GRAIN) | (types == PLATE)
    kinetic = 0.5 * np.sum(mass[moving] * np.sum(v[moving, :2] ** 2, axis=1))
    grains = types == GRAIN
    kinetic += 0.5 * np.sum(0.5 * mass[grains] * radius[grains] ** 2 * omega[grains, 2] ** 2)
    gravity = np.sum(mass[moving] * x[moving, 1])
    fn = eng.local_array("contact", 4)[:, 0]
    elastic = np.sum(fn**2) / (2.0 * p.kn)
    spring = 0.5 * p.K * eng.variable("Delta") ** 2
    return kinetic + gravity + elastic + spring, kinetic


def drift_at(p: MDParameters, packing, factor: float, duration: float, chunk: int, seed: int):
    """Integrate the elastic packing at dt = t_c/factor; returns (steps, drift, spread)."""
    t_c = collision_time(p.kn, 0.0, p.m_eff_min)
    dt = t_c / factor
    with tempfile.TemporaryDirectory() as tmp, Engine() as eng:
        deck = Path(tmp) / "in.shear"
        deck.write_text(render_shear(p, str(packing.restart), outputs="python"))
        eng.file(deck)
        eng.command(f"pair_style gran/hooke/history {p.kn!r} {p.kt!r} 0 0 0 1")
        eng.command("pair_coeff * *")
        eng.command("unfix drive")  # V0 = 0: the driver stays; fix move forbids a new dt
        eng.command(f"timestep {dt!r}")
        eng.command(f"velocity grains create 0.01 {seed} dist gaussian")
        eng.command("thermo_style custom step c_ft_sum")
        eng.command("run 0 post no")
        e0, k0 = mechanical_energy(eng, p)
        n = max(1, round(duration / dt / chunk))
        t, e = np.zeros(n + 1), np.zeros(n + 1)
        e[0] = e0
        for i in range(1, n + 1):
            eng.command(f"run {chunk} pre no post no")
            t[i] = i * chunk * dt
            e[i] = mechanical_energy(eng, p)[0]
    slope = np.polyfit(t, e - e0, 1)[0]
    return n * chunk, slope * t[-1] / k0, np.max(np.abs(e - e0)) / k0, dt / t_c


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grains", type=int, default=300)
    parser.add_argument("--Lx", type=float, default=30.0)
    parser.add_argument("--time", type=float, default=5.0, help="integrated time [sqrt(d_p/g)]")
    parser.add_argument("--factors", default="50,40,30,25,20,15,10,8,5", help="f in dt = t_c/f")
    parser.add_argument("--chunk", type=int, default=25, help="steps between energy samples")
    parser.add_argument("--seeds", default="7,8,9", help="seeds of the random velocities")
    parser.add_argument("--cache", default=None, help="packing cache (default: stickslip's)")
    args = parser.parse_args(argv)
    p = replace(MDParameters(), grains=args.grains, Lx=args.Lx, V0=0.0, t_end=args.time)
    packing = ensure_packing(p, args.cache, announce=lambda s: print(s, file=sys.stderr))
    print(
        f"{p.grains} grains, Lx = {p.Lx:g}, layer {packing.layer_depth:.1f} d_p, kn = {p.kn:g}, "
        f"gamma_n = gamma_t = 0, mu = 0, V0 = 0, random grain velocities (T = 0.01), "
        f"T = {args.time:g}\n"
    )
    seeds = [int(s) for s in args.seeds.split(",")]
    print(
        f"| dt/t_c | steps | drift (E(T)-E(0))/E_kin0, {len(seeds)} seeds | "
        "largest |E-E(0)|/E_kin0 (worst seed) | wall s per run |"
    )
    print("|---|---|---|---|---|")
    for factor in (float(f) for f in args.factors.split(",")):
        start = time.perf_counter()
        found = [drift_at(p, packing, factor, args.time, args.chunk, s) for s in seeds]
        drifts = " ".join(f"{d:+.1e}" for _, d, _, _ in found)
        steps, ratio = found[0][0], found[0][3]
        print(
            f"| 1/{factor:g} ({ratio:.3f}) | {steps} | {drifts} | "
            f"{max(f[2] for f in found):.2e} | {(time.perf_counter() - start) / len(seeds):.1f} |",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
