r"""The continuum's noise rate from the MD's slip precursor.

The perturbation of rho (the paper's xi, here a rate R per unit time,
:class:`stickslip.continuum.parameters.Noise`) is what lets a loaded solid leave rho = 1, so
it sets how long before a slip the near-surface rho starts to fall: the precursor lead
(:func:`stickslip.analysis.slips.surface_rho`, the top d_p in both models). With stronger
noise the layer starts to fail earlier, and the lead grows (docs/results.md has the curves).
The MD measures the lead per slip, so R is fitted by
inverting the model's curve lead(R):

* :func:`precursor_curve` runs the continuum model at the MD's scene for each rate of a log
  grid, ``draws`` runs per rate (each its own noise seed and, for a calibration, its own draw
  of the constants from the file's covariance, as the cross-check draws them), and gives per
  rate the mean lead over the draws and their spread (the prediction's);
* :func:`rate_from_precursor` finds the rate whose mean lead is the MD's, with the interval
  where the curve lies within the MD's standard error and the model's spread combined
  (interpolated in log R); where the MD's lead lies beyond the curve's range the rate is a
  one-sided bound at the grid's end, never a value.

The fit is conditional on the constants (eps above all: the lead is a relaxation time), as the
stuck deficit's (:func:`stickslip.analysis.calibration.fit_noise_rate`) is.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stickslip.campaigns.crosscheck import constant_draws, model_runs
from stickslip.continuum.parameters import ContinuumParameters
from stickslip.core.calibration_file import Calibration
from stickslip.core.validation import in_range, positive, raise_problems

RATES = tuple(float(r) for r in np.logspace(-4.0, -1.0, 7))
"""The rates tried [per unit time]: 1e-4 (the paper's 1e-6 per step of 0.01) to 0.1, half a
decade apart; stronger noise makes a run much slower (docs/results.md)."""
LEAD = "precursor_lead"
SHOWN = (LEAD, "period", "onset_stress_ratio")
"""What each run measures: the lead, and the period and onset, which the rate moves too."""


@dataclass(frozen=True)
class CurvePoint:
    """The model's precursor lead at one noise rate: mean over the draws, their standard
    deviation, how many draws gave a lead (of ``draws``), and the mean period and onset."""

    rate: float
    lead: float
    lead_sd: float
    n: int
    draws: int
    period: float
    onset_stress_ratio: float
    regimes: str


@dataclass(frozen=True)
class RateFit:
    """The fitted rate: ``value`` with the interval [``low``, ``high``] (nan where the
    curve does not reach; a one-sided bound then has only ``low`` or ``high``), and how."""

    value: float
    low: float
    high: float
    note: str

    def as_dict(self) -> dict:
        return {"value": self.value, "low": self.low, "high": self.high, "note": self.note}


def precursor_curve(
    calibration: Calibration | Mapping[str, float] | None,
    V0: float,
    kappa: float,
    *,
    model: str = "pde",
    rates: Sequence[float] = RATES,
    draws: int = 10,
    slips: int = 3,
    max_t_end: float = 4000.0,
    stop_above: float = math.inf,
    jobs: int = 1,
    store: Path | None = None,
    say: Callable[[str], None] = lambda text: None,
) -> list[CurvePoint]:
    """The model's precursor lead at each of ``rates`` at (V0, kappa) (module docstring),
    rate by rate in increasing order, stopping after the first whose mean lead exceeds
    ``stop_above`` (the stronger noises, which cost the most, cannot meet a lead below it);
    ``calibration`` None: the paper's constants. With a ``store`` folder each run's
    estimates are kept there and read when asked again (as the cross-check's)."""
    raise_problems(
        [in_range("draws", draws, 2, 10_000), in_range("rates", len(rates), 1, 1000)]
        + [positive("rate", r) for r in rates]
    )
    sets = [{}] * draws if calibration is None else constant_draws(calibration, draws)
    scene = ContinuumParameters(V0=V0, kappa=kappa)
    curve: list[CurvePoint] = []
    for rate in sorted(rates):
        column = f"R = {rate:.3g}"
        work = {
            ((V0, kappa), column, k): (model, scene.replace(**constants), k, None, rate)
            for k, constants in enumerate(sets)
        }
        found = model_runs(work, slips, max_t_end, jobs, store, say, SHOWN)
        curve.append(_point(rate, list(found.values())))
        say(f"V0 = {V0:g}, kappa = {kappa:g}, {column}: lead {curve[-1].lead:.3g}")
        if curve[-1].lead > stop_above:
            break
    return curve


def _point(rate: float, runs: list) -> CurvePoint:
    """The curve's point at ``rate`` from its draws' estimates."""
    leads = np.array([r[LEAD].mean for r in runs if math.isfinite(r[LEAD].mean)])
    return CurvePoint(
        rate=float(rate),
        lead=float(leads.mean()) if leads.size else math.nan,
        lead_sd=float(leads.std(ddof=1)) if leads.size > 1 else math.nan,
        n=int(leads.size),
        draws=len(runs),
        period=float(np.nanmean([r["period"].mean for r in runs])),
        onset_stress_ratio=float(np.nanmean([r["onset_stress_ratio"].mean for r in runs])),
        regimes="/".join(sorted({r[LEAD].regime for r in runs if r[LEAD].regime})),
    )


def _rate_at(curve: Sequence[CurvePoint], lead: float) -> float:
    """The rate at which the curve's mean lead (increasing in log R, as measured) first
    reaches ``lead``, interpolated in log R; nan where it does not on the grid."""
    log_rate = np.log([p.rate for p in curve])
    leads = np.array([p.lead for p in curve])
    for k in range(1, len(curve)):
        a, b = leads[k - 1], leads[k]
        if math.isfinite(a) and math.isfinite(b) and min(a, b) <= lead <= max(a, b) and a != b:
            step = log_rate[k] - log_rate[k - 1]
            return float(np.exp(log_rate[k - 1] + (lead - a) / (b - a) * step))
    return math.nan


def rate_from_precursor(curve: Sequence[CurvePoint], md_lead: float, md_sem: float) -> RateFit:
    """The rate whose lead is the MD's, with the interval where the curve is within the
    combined error sqrt(md_sem^2 + sd^2) of it (sd: the model's spread where it meets the
    MD's lead); one-sided where the MD's lead lies beyond the curve (module docstring)."""
    raise_problems([positive("md_sem", md_sem), in_range("curve points", len(curve), 2, 1000)])
    usable = [p for p in curve if p.n >= 2 and math.isfinite(p.lead)]
    if len(usable) < 2:
        return RateFit(math.nan, math.nan, math.nan, "fewer than two rates gave slips")
    value = _rate_at(usable, md_lead)
    spreads = np.array([p.lead_sd for p in usable])
    if math.isfinite(value):
        sd = float(np.interp(np.log(value), np.log([p.rate for p in usable]), spreads))
    else:
        sd = float(np.nanmax(spreads))
    error = math.hypot(md_sem, sd)
    low, high = _rate_at(usable, md_lead - error), _rate_at(usable, md_lead + error)
    top, bottom = max(p.lead for p in usable), min(p.lead for p in usable)
    lo_rate, hi_rate = usable[0].rate, usable[-1].rate
    if md_lead - error > top:
        return RateFit(math.nan, hi_rate, math.nan, f"lead above the curve's {top:.3g}")
    if md_lead + error < bottom:
        return RateFit(math.nan, math.nan, lo_rate, f"lead below the curve's {bottom:.3g}")
    note = f"MD lead {md_lead:.3g} +- {md_sem:.2g}, model spread {sd:.2g}"
    if not math.isfinite(low):
        note += f"; lower end below the grid (< {lo_rate:g})"
    if not math.isfinite(high):
        note += f"; upper end beyond the grid (> {hi_rate:g})"
    return RateFit(value, low, high, note)
