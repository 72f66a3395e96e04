"""The at-rest acceptance check (V0 = 0): the plate settles and stays, the vertical normal
stress is hydrostatic, and the layer is stuck.

Criteria (issue 3):

* the plate stays: its height and x position move by less than ``PLATE_DRIFT`` = 0.01 d_p
  over the run;
* hydrostatic: the time-averaged vertical normal stress P(y) from the contacts
  (:mod:`stickslip.orchestrate.stress`) is within ``HYDROSTATIC_TOL`` = 10 % of the weight of the
  plate
  and the grains above, W(y), at every cut at least ``EDGE`` = 2 d_p from both walls;
* stuck: the order parameter averaged over the layer is at least ``RHO_STUCK`` = 0.9 in every
  stored profile (the threshold is this module's reading of "high").

Run as ``stickslip at-rest --grains 1000 --t-end 20 --out at_rest.h5``; it prints one JSON
object and exits with status 0 if every criterion holds, 1 if one fails.
"""

from __future__ import annotations

import numpy as np

from stickslip.core.validation import ParameterError
from stickslip.orchestrate import mpi
from stickslip.orchestrate.packing import Packing
from stickslip.orchestrate.parameters import WALL_DIAMETER, MDParameters
from stickslip.orchestrate.shear import run_md
from stickslip.orchestrate.snapshot import Snapshot
from stickslip.orchestrate.stress import contact_load, hydrostatic_load

PLATE_DRIFT = 0.01
HYDROSTATIC_TOL = 0.10
RHO_STUCK = 0.9
EDGE = 2.0


def stress_cuts(packing: Packing, spacing: float = 1.0) -> np.ndarray:
    """Cut heights at least EDGE from the bottom row's top and the plate's bottom [d_p]."""
    bottom = WALL_DIAMETER
    top = packing.summary["plate_y"] - 0.5 * WALL_DIAMETER
    return np.arange(bottom + EDGE, top - EDGE + 1e-9, spacing)


def at_rest_check(p: MDParameters, packing: Packing, *, threads: int = 1, progress=None):
    """Run ``p`` (which must have V0 = 0) and judge the at-rest criteria.

    Returns
    -------
    (dict, Run or None)
        The measured numbers and verdicts (on every rank), and the run (rank 0 only).
    """
    if p.V0 != 0:
        raise ParameterError([f"V0 = {p.V0!r}: the at-rest check needs V0 = 0"])
    cuts = stress_cuts(packing)
    sums = np.zeros((2, len(cuts)))
    count = [0]

    def collect(snap: Snapshot) -> None:
        sums[0] += contact_load(snap, cuts, p.Lx)
        sums[1] += hydrostatic_load(snap, cuts, p.Lx)
        count[0] += 1

    run = run_md(p, packing, threads=threads, progress=progress, on_snapshot=collect)
    load, weight = mpi.allreduce_sum(sums) / count[0]
    report = {"cuts": cuts.tolist(), "P": load.tolist(), "W": weight.tolist()}
    deviation = np.abs(load / weight - 1.0)
    report["hydrostatic_max_deviation"] = float(deviation.max()) if len(cuts) else float("nan")
    report["hydrostatic_ok"] = bool(len(cuts) and deviation.max() <= HYDROSTATIC_TOL)
    if run is not None:
        s = run.series
        h = s.extra["plate_height"]
        rho_layer = np.nanmean(run.profiles.rho, axis=1)
        report.update(
            plate_height_drift=float(np.max(np.abs(h - h[0]))),
            plate_x_drift=float(np.max(np.abs(s.x))),
            plate_V_std=float(np.std(s.V)),
            plate_V_max=float(np.max(np.abs(s.V))),
            rho_layer_min=float(rho_layer.min()),
            rho_layer_first=float(rho_layer[0]),
            rho_layer_last=float(rho_layer[-1]),
        )
        report["plate_ok"] = bool(
            report["plate_height_drift"] < PLATE_DRIFT and report["plate_x_drift"] < PLATE_DRIFT
        )
        report["stuck_ok"] = bool(report["rho_layer_min"] >= RHO_STUCK)
    return report, run
