r"""Calibration of the continuum constants (Eqs. 2–4) on MD runs, as the paper's Ref. [7] did.

The fits, each a weighted least-squares problem on arrays, and the extraction of those arrays
from run files (:class:`stickslip.core.runformat.Run`):

* :func:`fit_fluid_branch` – rho_*, delta_*, A from the steady rho at uniform stress ratio
  delta = |sigma|/p: the fluid root of Eq. 2's last term,
  rho_1(delta) = rho_* (1 - sqrt(1 - exp(-A (delta^2 - delta_*^2)))), with the form's edges of
  bistability, optionally jointly with the measured edges; :func:`compare_forms` sets other
  forms beside it, :func:`fit_linear_branch` the line the roots variant takes.
* :func:`fit_constitutive_law` – mu_f, q of Eq. 3, (1 - rho)^q |sigma| = mu_f dv/dy, from the
  depth profiles of steady sliding under a plate driven at a controlled speed.
* :func:`fit_diffusion` – D from the stationary rho(y) of Eq. 2 under the sliding plate,
  D rho'' = f(rho, |sigma|/(m - y)).
* :func:`fit_relaxation` – eps from the relaxation of rho after a step of the applied stress at
  uniform delta, the uniform Eq. 2, eps d(rho)/dt = -f(rho, delta).
* :func:`fit_noise_rate` – the continuum's noise rate from the stuck layer's deficit below the
  plate (:func:`stuck_surface_deficit`), eps held.

Units are the paper's: lengths d_p, masses m_p, times sqrt(d_p/g), velocities sqrt(g d_p),
stresses per unit length m_p g/d_p; rho, delta and q are dimensionless.

Standard errors
    Every fit weights its residuals by the data's standard errors and takes the parameters'
    covariance as (J^T J)^-1 of the weighted residuals' Jacobian, multiplied by the reduced
    chi^2 where that exceeds 1 (:data:`COVARIANCE_RULE`): absolute where the error bars
    account for the scatter, inflated where they do not (misfit, or error bars too small).
    The errors of D and eps are conditional on the constants held fixed in their fits.

Steady parts and their errors (the MD side follows these)
    A step of the applied stress, or a sliding run, is steady from its start plus
    ``settling_time`` to its end; by default (``settling_time=None``) its last half. The mean
    of a quantity over the steady part and its standard error come from ``n_blocks`` (10)
    contiguous blocks of equal length: the error is the standard deviation of the block
    means over sqrt(n_blocks), which allows for the samples' correlation as long as a block
    is longer than the correlation time (:func:`block_mean`).

Fields read from run files
    Uniform-delta runs (:func:`stress_steps`, :func:`relaxation_after_step`): the parameters
    ``p`` (normal load per unit length on the top wall, m_p g/d_p) and ``delta_schedule``
    (a list of ``[t_start, delta]``, the applied stress ratios in the order applied, times
    in sqrt(d_p/g)); the series ``t`` and ``sigma`` (shear stress on the top wall, < 0
    resisting); the profiles ``t``, ``y`` (bin centres, depth below the top wall, <= 0) and
    ``rho`` (t, y). Sliding runs at controlled V (:func:`sliding_profile`): the parameters
    ``m`` (plate mass per length, the normal load) and ``V0`` (the plate speed); the series
    ``t``, ``sigma``; the profiles ``t``, ``y``, ``rho``, ``v`` (bins of equal height, the
    first just below the plate).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import solve_banded
from scipy.optimize import least_squares

from stickslip.analysis.statistics import block_means
from stickslip.continuum.order_parameter import (
    DEFAULT_DY,
    bistability_edge,
)
from stickslip.continuum.parameters import ContinuumParameters
from stickslip.continuum.sliding import SteadySliding, steady_sliding
from stickslip.core.calibration_file import CalibratedConstant
from stickslip.core.runformat import Run
from stickslip.core.validation import (
    ParameterError,
    in_range,
    non_negative,
    positive,
    raise_problems,
)

COVARIANCE_RULE = (
    "covariance (J^T J)^-1 of the residuals weighted by the data's standard errors, "
    "times max(1, reduced chi^2)"
)
SOLID_RHO = 0.95
"""Steady states with rho above this are the solid branch (rho = 1), left out of the fluid
fit (the fluid root rho_1 never exceeds rho_* < 1)."""
N_BLOCKS = 10
"""Blocks of a steady part whose means give the standard error (:func:`block_mean`)."""
MEASURABLE_SE = 3.0
"""Bins enter the fit of Eq. 3 where dv/dy and 1 - rho both exceed this many standard
errors."""
CLEARLY_BETTER_AIC = 10.0
"""A form fits clearly better than another when its QAIC (chi^2/c + 2 k) is lower by more than
this (Burnham and Anderson: the other then has essentially no support)."""
FINE_PER_BIN = 40
"""Points per bin of the fine grid on which the constitutive fit integrates Eq. 3."""
MAX_DIFFUSION_CHI2 = 10.0
"""A fit of D (:func:`fit_diffusion`) measures D only where the stationary profile at the
measured stress follows the data: reduced chi^2 at most this (the data's errors leave out the
bins' correlation, so well-fitted MD profiles reach 3-5, not 1)."""


# ------------------------------------------------------------------ common results
@dataclass(frozen=True)
class FitResult:
    """A weighted least-squares fit (see :data:`COVARIANCE_RULE` for the errors).

    Attributes
    ----------
    names : tuple of str
        The fitted parameters, in order.
    values, standard_errors : dict
        Each parameter's estimate and standard error.
    covariance : ndarray
        Covariance of the estimates, in the order of ``names``.
    reduced_chi2 : float
        chi^2 of the weighted residuals over the degrees of freedom.
    rms : float
        Root mean square of the residuals data - model, in the data's units.
    dof : int
        Points used less parameters fitted.
    residuals : ndarray
        data - model at each point used (data units).
    normalized_residuals : ndarray
        ``residuals`` over their standard errors.
    on_bound : dict
        Parameters that ended on a bound of the fit: name -> "lower" or "upper". Their
        ``standard_errors`` mean nothing (the minimum is not interior): see ``interval_95``.
    interval_95 : dict
        For each parameter on a bound, its one-sided 95 % interval (bound and limit, in
        ascending order) from the profile of chi^2 (:func:`_one_sided_limit`).
    """

    names: tuple[str, ...]
    values: dict[str, float]
    standard_errors: dict[str, float]
    covariance: np.ndarray
    reduced_chi2: float
    rms: float
    dof: int
    residuals: np.ndarray
    normalized_residuals: np.ndarray
    on_bound: dict[str, str] = field(default_factory=dict)
    interval_95: dict[str, tuple[float, float]] = field(default_factory=dict)


def _weighted_fit(
    residual: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    x0: Sequence[float],
    names: Sequence[str],
    bounds: tuple[Sequence[float], Sequence[float]],
    log_names: Sequence[str] = (),
    diff_step: float | None = None,
) -> FitResult:
    """Minimise the weighted residuals; ``residual(x)`` -> (raw residuals, their errors).

    Parameters named in ``log_names`` are fitted as their logarithms (x holds ln of them) and
    reported as values, with their errors by the delta method.
    """
    x0 = np.asarray(x0, dtype=float)

    def weighted(x):
        raw, err = residual(x)
        return raw / err

    sol = least_squares(weighted, x0, bounds=bounds, x_scale="jac", diff_step=diff_step)
    raw, err = residual(sol.x)
    n, k = raw.size, x0.size
    dof = n - k
    chi2 = float(np.sum((raw / err) ** 2))
    reduced = chi2 / dof
    cov = np.linalg.pinv(sol.jac.T @ sol.jac) * max(1.0, reduced)
    values = sol.x.copy()
    scale = np.ones(k)
    for i, name in enumerate(names):
        if name in log_names:
            values[i] = math.exp(sol.x[i])
            scale[i] = values[i]
    cov = cov * np.outer(scale, scale)
    se = np.sqrt(np.diag(cov))
    on_bound, interval = {}, {}
    for i in np.flatnonzero(sol.active_mask):
        side = "lower" if sol.active_mask[i] < 0 else "upper"
        limit = _one_sided_limit(weighted, sol.x, i, bounds, chi2, max(1.0, reduced), diff_step)
        ends = sorted((float(sol.x[i]), limit))
        if names[i] in log_names:
            ends = [math.exp(e) for e in ends]
        on_bound[names[i]] = side
        interval[names[i]] = (ends[0], ends[1])
    return FitResult(
        names=tuple(names),
        values={nm: float(v) for nm, v in zip(names, values, strict=True)},
        standard_errors={nm: float(s) for nm, s in zip(names, se, strict=True)},
        covariance=cov,
        reduced_chi2=reduced,
        rms=float(np.sqrt(np.mean(raw**2))),
        dof=dof,
        residuals=raw,
        normalized_residuals=raw / err,
        on_bound=on_bound,
        interval_95=interval,
    )


ONE_SIDED_95 = 2.706
"""Rise of chi^2 (one parameter) at a one-sided 95 % limit: the 90 % two-sided quantile."""


def _one_sided_limit(weighted, x, i, bounds, chi2_min, scale, diff_step) -> float:
    """Where chi^2, minimised over the other parameters with parameter ``i`` held, rises by
    :data:`ONE_SIDED_95` times ``scale`` (the reduced chi^2 where above 1, as the covariance
    rule) from the fit's minimum at the bound: the one-sided 95 % limit of a parameter that
    ended on its bound. Searched away from the bound in growing steps, then bisected; the
    far bound itself where chi^2 never rises so far (the data do not bound it)."""
    lower, upper = (np.asarray(b, dtype=float) for b in bounds)
    at_lower = abs(x[i] - lower[i]) <= abs(x[i] - upper[i])
    far = upper[i] if at_lower else lower[i]
    others = np.array([j for j in range(x.size) if j != i])
    target = chi2_min + ONE_SIDED_95 * scale
    guess = {"x": x[others]}

    def chi2_at(value: float) -> float:
        if others.size == 0:
            return float(np.sum(weighted(np.array([value])) ** 2))

        def held(y):
            full = x.copy()
            full[others], full[i] = y, value
            return weighted(full)

        start = np.clip(guess["x"], lower[others] + 1e-12, upper[others] - 1e-12)
        sol = least_squares(
            held, start, bounds=(lower[others], upper[others]), x_scale="jac", diff_step=diff_step
        )
        guess["x"] = sol.x
        return float(np.sum(sol.fun**2))

    step = 1e-3 * max(abs(x[i]), 1e-3)
    inside, outside = float(x[i]), None
    for _ in range(60):
        trial = x[i] + (step if at_lower else -step)
        if not math.isfinite(far) or (trial < far if at_lower else trial > far):
            if chi2_at(trial) >= target:
                outside = trial
                break
            inside, step = trial, 2.0 * step
        else:
            return float(far)
    if outside is None:
        return float(far) if math.isfinite(far) else inside
    for _ in range(40):
        middle = 0.5 * (inside + outside)
        if chi2_at(middle) >= target:
            outside = middle
        else:
            inside = middle
    return 0.5 * (inside + outside)


def calibrated_constants(
    fit: FitResult, fit_name: str, runs: Sequence[str], names: Sequence[str] | None = None
) -> list[CalibratedConstant]:
    """The entries of the calibration file for constants of ``fit`` (all, or ``names``)."""
    return [
        CalibratedConstant(
            name=name,
            value=fit.values[name],
            standard_error=fit.standard_errors[name],
            fit=fit_name,
            reduced_chi2=fit.reduced_chi2,
            rms=fit.rms,
            runs=tuple(str(r) for r in runs),
        )
        for name in (fit.names if names is None else names)
    ]


def _arrays(**named) -> dict[str, np.ndarray]:
    """Named inputs as float arrays of one length; a ParameterError lists what is wrong."""
    arrays = {k: np.atleast_1d(np.asarray(v, dtype=float)) for k, v in named.items()}
    first, n = next(iter(arrays)), next(iter(arrays.values())).size
    problems = [
        f"{k} has {a.size} values; valid: as many as {first} ({n})"
        for k, a in arrays.items()
        if a.size != n
    ]
    problems += [
        f"{k} has values that are not finite numbers"
        for k, a in arrays.items()
        if not np.all(np.isfinite(a))
    ]
    raise_problems(problems)
    return arrays


def _positive_errors(name: str, err: np.ndarray) -> str | None:
    return positive(f"smallest {name}", float(err.min())) if err.size else None


# ------------------------------------------------------------------ the fluid branch, Eq. 2
def fluid_branch_rho(
    delta: np.ndarray | float, rho_star: float, delta_star: float, A: float
) -> np.ndarray:
    r"""The fluid root of Eq. 2's last term, rho_1(delta).

    .. math:: \rho_1 = \rho_*\left(1 - \sqrt{1 - e^{-A(\delta^2 - \delta_*^2)}}\right)

    Below delta_* (no fluid root) it is continued as rho_*, its value at delta_*.
    """
    s = 1.0 - np.exp(-A * (np.square(delta) - delta_star**2))
    return rho_star * (1.0 - np.sqrt(np.maximum(s, 0.0)))


@dataclass(frozen=True)
class FluidBranchFit:
    """The fit of rho_1(delta) (Eq. 2) to the steady fluid states, with the edges.

    Attributes
    ----------
    fit : FitResult
        rho_star, delta_star, A.
    fluid : ndarray of bool
        Which input points were on the fluid branch (rho <= ``solid_rho``) and fitted.
    delta_c, delta_c_se : float
        The form's upper edge of bistability, where the solid loses stability (rho_2 = 1):
        delta_c^2 = delta_*^2 + ln(rho_*^2/(2 rho_* - 1))/A (0.2933 at the paper's
        constants), and its standard error (nan where rho_* <= 1/2: no bistability).
    failure_edges : tuple of (float, float)
        Measured brackets (delta before, delta after) of each step up at which the solid
        failed (solid -> fluid); the form puts delta_c inside.
    refreeze_edges : tuple of (float, float)
        Measured brackets (delta after, delta before) of each step down at which the fluid
        froze (fluid -> solid); the form puts delta_* inside.
    """

    fit: FitResult
    fluid: np.ndarray
    delta_c: float
    delta_c_se: float
    failure_edges: tuple[tuple[float, float], ...]
    refreeze_edges: tuple[tuple[float, float], ...]

    def curve(self, delta: np.ndarray | float) -> np.ndarray:
        """The fitted rho_1(delta)."""
        v = self.fit.values
        return fluid_branch_rho(delta, v["rho_star"], v["delta_star"], v["A"])


def _upper_edge(rho_star: float, delta_star: float, A: float) -> float:
    """delta_c of :func:`bistability_edge` for these constants (nan outside its range)."""
    try:
        p = ContinuumParameters(rho_star=rho_star, delta_star=delta_star, A=A)
    except ParameterError:
        return math.nan
    return bistability_edge(p)


def _edge_with_error(fit: FitResult) -> tuple[float, float]:
    """delta_c and its standard error by the delta method (central differences)."""
    x = np.array([fit.values[n] for n in ("rho_star", "delta_star", "A")])
    edge = _upper_edge(*x)
    if not math.isfinite(edge):
        return math.nan, math.nan
    grad = np.empty(3)
    for i in range(3):
        h = 1e-6 * max(abs(x[i]), 1e-3)
        up, down = x.copy(), x.copy()
        up[i] += h
        down[i] -= h
        grad[i] = (_upper_edge(*up) - _upper_edge(*down)) / (2 * h)
    return edge, float(math.sqrt(grad @ fit.covariance @ grad))


def measured_edges(delta: np.ndarray, solid: np.ndarray):
    """Brackets of the solid's failure (steps up) and the fluid's freezing (steps down)."""
    failure, refreeze = [], []
    for i in range(1, delta.size):
        if solid[i - 1] and not solid[i] and delta[i] > delta[i - 1]:
            failure.append((float(delta[i - 1]), float(delta[i])))
        if not solid[i - 1] and solid[i] and delta[i] < delta[i - 1]:
            refreeze.append((float(delta[i]), float(delta[i - 1])))
    return tuple(failure), tuple(refreeze)


def _fluid_points(delta, rho, rho_sem, solid_rho: float, minimum: int):
    a = _arrays(delta=delta, rho=rho, rho_sem=rho_sem)
    fluid = a["rho"] <= solid_rho
    raise_problems(
        [
            _positive_errors("rho_sem on the fluid branch", a["rho_sem"][fluid]),
            in_range("solid_rho", solid_rho, 0.0, 1.0, low_open=True, high_open=True),
            None
            if fluid.sum() >= minimum
            else f"points on the fluid branch (rho <= {solid_rho:g}) = {int(fluid.sum())} "
            f"is outside the valid range [{minimum}, inf)",
        ]
    )
    return a["delta"], a["rho"], a["rho_sem"], fluid


def fit_fluid_branch(
    delta: np.ndarray,
    rho: np.ndarray,
    rho_sem: np.ndarray,
    solid_rho: float = SOLID_RHO,
    *,
    failure: tuple[float, float] | None = None,
    refreeze: tuple[float, float] | None = None,
) -> FluidBranchFit:
    r"""Fit rho_*, delta_*, A of Eq. 2 to steady states at uniform stress ratio.

    The steady uniform states of Eq. 2 are the roots of its last term: the solid rho = 1 and,
    above delta_*, the fluid root

    .. math:: \rho_1(\delta) = \rho_*\left(1 - \sqrt{1 - e^{-A(\delta^2-\delta_*^2)}}\right).

    Points with rho > ``solid_rho`` are the solid branch and are left out; the rest are fitted
    by weighted nonlinear least squares (errors: :data:`COVARIANCE_RULE`), from eight starts
    in (rho_*, delta_*), the lowest chi^2 kept, with delta_* at most the lowest fluid delta
    (the form has no fluid root below delta_*). rho_* is reached only at delta_*, where the
    fluid freezes, so it and the form's upper edge delta_c that hangs on it are the least
    certain: with 25 points of error 0.005 on a sweep 0.20–0.40–0.20 in steps of 0.01, rho_*
    is known to about 0.05 and delta_c to about 0.02, where the measured failure step
    brackets delta_c to the step.

    Parameters
    ----------
    delta : array_like
        Applied stress ratios |sigma|/p of the steps, in the order applied (the order gives
        the measured edges).
    rho, rho_sem : array_like
        Steady mean order parameter of each step and its standard error.
    solid_rho : float
        Threshold between the solid branch and the fluid one.
    failure, refreeze : (float, float), optional
        Measured edges of bistability with their standard errors, as data of the fit (the
        joint fit): the solid's failure is where the form's upper edge delta_c lies, the
        fluid's freezing where its lower edge delta_* lies. Eq. 2 ties the fluid branch to
        both (rho_1(delta_c) = 2 rho_* - 1), so fitting the branch alone and moving one
        constant to an edge afterwards bends the branch away from the data.

    Returns
    -------
    FluidBranchFit
        The constants with their errors, the residuals, and the measured and fitted edges.

    Raises
    ------
    ParameterError
        Inputs of different lengths or not finite, errors not positive, or fewer than five
        points on the fluid branch.
    """
    delta, rho, rho_sem, fluid = _fluid_points(delta, rho, rho_sem, solid_rho, 5)
    d, r, e = delta[fluid], rho[fluid], rho_sem[fluid]
    raise_problems(
        positive(f"{name} edge's standard error", edge[1])
        for name, edge in (("failure", failure), ("refreeze", refreeze))
        if edge is not None
    )

    def residual(x):
        raw, err = [r - fluid_branch_rho(d, *x)], [e]
        if failure is not None:  # an edge the form cannot have (rho_* <= 1/2) is far off
            edge = _upper_edge(*x)
            raw.append([failure[0] - (edge if math.isfinite(edge) else 10.0)])
            err.append([failure[1]])
        if refreeze is not None:
            raw.append([refreeze[0] - x[1]])
            err.append([refreeze[1]])
        return np.concatenate(raw), np.concatenate(err)

    # the square root makes rho_1 fall steeply just above delta_*, so rho_* may lie well
    # above the highest fluid point: start from several (rho_*, delta_*), keep the best;
    # the form has no fluid root below delta_*, which is bounded by the lowest fluid point
    fits = []
    for rho_star0 in (min(0.99, float(r.max()) + 0.02), 0.5 * (1.0 + float(r.max()))):
        for fraction in (0.7, 0.85, 0.95, 0.99):
            delta_star0 = fraction * float(d.min())
            ratio = np.clip(1.0 - r / rho_star0, 1e-6, 1 - 1e-6)
            A0 = float(np.median(-np.log1p(-(ratio**2)) / (d**2 - delta_star0**2)))
            fits.append(
                _weighted_fit(
                    residual,
                    [rho_star0, delta_star0, A0],
                    ("rho_star", "delta_star", "A"),
                    ([1e-3, 1e-4, 1e-3], [1.0, float(d.min()), np.inf]),
                )
            )
    fit = min(fits, key=lambda f: f.reduced_chi2)
    edge, edge_se = _edge_with_error(fit)
    return FluidBranchFit(fit, fluid, edge, edge_se, *measured_edges(delta, ~fluid))


def power_law_rho(
    delta: np.ndarray | float, rho_0: float, c: float, delta_0: float, b: float
) -> np.ndarray:
    """The alternative form rho = rho_0 - c (delta - delta_0)^b (rho_0 below delta_0)."""
    return rho_0 - c * np.maximum(np.asarray(delta) - delta_0, 0.0) ** b


def linear_rho(delta: np.ndarray | float, rho_0: float, slope: float) -> np.ndarray:
    """The alternative form rho = rho_0 - slope delta."""
    return rho_0 - slope * np.asarray(delta)


FORMS = {
    "eq2": (fluid_branch_rho, ("rho_star", "delta_star", "A")),
    "power_law": (power_law_rho, ("rho_0", "c", "delta_0", "b")),
    "linear": (linear_rho, ("rho_0", "slope")),
}
"""The forms :func:`compare_forms` fits: name -> (function of delta, parameter names)."""


@dataclass(frozen=True)
class FormComparison:
    """Forms of the fluid branch fitted to the same points.

    Attributes
    ----------
    fits : dict
        Form name (:data:`FORMS`) -> its :class:`FitResult`.
    best : str
        The form of lowest QAIC.
    clearly_better : str or None
        A form other than "eq2" whose QAIC is lower than Eq. 2's by more than
        :data:`CLEARLY_BETTER_AIC`, or None.
    verdict : str
        One line: the residuals of each form and the conclusion.
    """

    fits: dict[str, FitResult]
    best: str
    clearly_better: str | None
    verdict: str


def fit_linear_branch(
    delta: np.ndarray, rho: np.ndarray, rho_sem: np.ndarray, solid_rho: float = SOLID_RHO
) -> FitResult:
    """The fluid branch as a straight line, rho = rho_0 - slope delta (:func:`linear_rho`),
    by weighted least squares over the fluid points (rho <= ``solid_rho``; errors:
    :data:`COVARIANCE_RULE`): the measured branch as the roots variant of Eq. 2 takes it
    (:mod:`stickslip.continuum.roots`).

    Raises
    ------
    ParameterError
        As :func:`fit_fluid_branch`, with at least three fluid points.
    """
    delta, rho, rho_sem, fluid = _fluid_points(delta, rho, rho_sem, solid_rho, 3)
    d, r, e = delta[fluid], rho[fluid], rho_sem[fluid]
    slope0 = -float(np.polyfit(d, r, 1)[0])
    return _weighted_fit(
        lambda x: (r - linear_rho(d, *x), e),
        [float(r.mean() + slope0 * d.mean()), slope0],
        FORMS["linear"][1],
        ([-np.inf, -np.inf], [np.inf, np.inf]),
    )


def compare_forms(
    delta: np.ndarray, rho: np.ndarray, rho_sem: np.ndarray, solid_rho: float = SOLID_RHO
) -> FormComparison:
    """Fit the fluid branch by Eq. 2's form and by the alternatives of :data:`FORMS`.

    The same points as :func:`fit_fluid_branch` (rho <= ``solid_rho``) and the same weights.
    The forms are compared by the quasi-likelihood AIC, QAIC = chi^2/c + 2 k (k parameters),
    c the reduced chi^2 of the richest form (the power law) where above 1: with error bars
    that do not account for the scatter, the unscaled chi^2 would count every misfit c times
    over. One fits clearly better when its QAIC is lower by more than
    :data:`CLEARLY_BETTER_AIC`.

    Raises
    ------
    ParameterError
        As :func:`fit_fluid_branch`, with at least six fluid points (the power law has four
        parameters).
    """
    delta, rho, rho_sem, fluid = _fluid_points(delta, rho, rho_sem, solid_rho, 6)
    d, r, e = delta[fluid], rho[fluid], rho_sem[fluid]
    fits = {"eq2": fit_fluid_branch(d, r, e, solid_rho).fit}
    fits["linear"] = fit_linear_branch(d, r, e, solid_rho)
    span = float(d.max() - d.min())
    starts = []
    for delta_0 in (d.min() - 0.5 * span, d.min() - 0.1 * span, d.min() - 0.01 * span):
        for b in (0.5, 1.0, 2.0):
            x = (d - delta_0) ** b  # rho = rho_0 - c x is linear: its weighted solve
            coef = np.linalg.lstsq(
                np.column_stack([np.ones_like(x), -x]) / e[:, None], r / e, rcond=None
            )[0]
            starts.append([coef[0], max(coef[1], 1e-6), delta_0, b])
    fits["power_law"] = min(
        (
            _weighted_fit(
                lambda x: (r - power_law_rho(d, *x), e),
                start,
                FORMS["power_law"][1],
                ([-np.inf, 0.0, -np.inf, 0.05], [np.inf, np.inf, float(d.min()), 10.0]),
            )
            for start in starts
        ),
        key=lambda f: f.reduced_chi2,
    )
    scale = max(1.0, fits["power_law"].reduced_chi2)
    aic = {
        name: float(np.sum(f.normalized_residuals**2)) / scale + 2 * len(f.names)
        for name, f in fits.items()
    }
    best = min(aic, key=aic.get)
    better = [n for n in fits if n != "eq2" and aic["eq2"] - aic[n] > CLEARLY_BETTER_AIC]
    clearly = min(better, key=aic.get) if better else None
    parts = [
        f"{n}: reduced chi2 {f.reduced_chi2:.3g}, rms {f.rms:.3g}, QAIC {aic[n]:.1f}"
        for n, f in fits.items()
    ]
    conclusion = (
        f"{clearly} fits clearly better than Eq. 2 (QAIC lower by "
        f"{aic['eq2'] - aic[clearly]:.1f}, chi^2 scaled by {scale:.3g})"
        if clearly
        else f"no form fits clearly better than Eq. 2 (chi^2 scaled by {scale:.3g})"
    )
    return FormComparison(fits, best, clearly, "; ".join(parts) + "; " + conclusion)


# ------------------------------------------------------------------ the constitutive law, Eq. 3
@dataclass(frozen=True)
class SlidingProfile:
    """Steady-sliding depth profiles of one run, averaged over its steady part.

    Bins of equal height w, bin k spanning [-(k+1) w, -k w] below the plate.

    Attributes
    ----------
    y : ndarray
        Bin centres, depth below the plate (<= 0, descending). Units: d_p.
    rho, rho_sem : ndarray
        Mean order parameter per bin and its standard error.
    strain_rate, strain_rate_sem : ndarray
        dv/dy per bin, central differences of the bin-mean v over the neighbouring bins,
        (v_{k-1} - v_{k+1})/(2 w), and its standard error; nan in the first and last bin.
        Units: 1/sqrt(d_p/g).
    sigma, sigma_sem : float
        |sigma|, the shear stress on the plate per unit length, and its standard error.
        Units: m_p g/d_p.
    m : float
        Plate mass per unit length, the normal load at y = 0 (p(y) = m - y). Units: m_p/d_p.
    V0 : float
        The plate's speed. Units: sqrt(g d_p).
    source : str
        The run file it came from.
    """

    y: np.ndarray
    rho: np.ndarray
    rho_sem: np.ndarray
    strain_rate: np.ndarray
    strain_rate_sem: np.ndarray
    sigma: float
    sigma_sem: float
    m: float
    V0: float
    source: str = ""

    @property
    def bin_width(self) -> float:
        """Height of the bins. Units: d_p."""
        return float(self.y[0] - self.y[1])


class _KernelModel:
    r"""Eq. 3 on the bins of one profile: the central difference of the bin-mean v.

    rho(y) is reconstructed from the bin means as the piecewise-linear function through
    values at the bin centres whose bin means are the data (flat above the first centre and
    below the last), so that the model's bins hold the measured means; v(y) follows from
    Eq. 3 integrated from the bottom on a fine grid, and is averaged over the bins and
    differenced as the data are. The model is linear in the fluidity (1 - rho)^q, so
    g_model = (|sigma|/mu_f) K (1 - L rho_bins)^q with fixed matrices K and L.
    """

    def __init__(self, n: int, w: float):
        h = w / FINE_PER_BIN
        u = -(np.arange(n * FINE_PER_BIN) + 0.5) * h  # fine midpoints, top down
        centres = -(np.arange(n) + 0.5) * w
        means = np.zeros((3, n))  # bin means of the linear interpolant of centre values
        means[1] = 0.75
        means[1, [0, -1]] = 0.875
        means[0, 1:] = 0.125
        means[2, :-1] = 0.125
        interp = np.array([np.interp(u, centres[::-1], e[::-1]) for e in np.eye(n)]).T
        self.L = interp @ solve_banded((1, 1), means, np.eye(n))
        # bin means of v at the fine midpoints, v_j = h (sum of phi_i below j + phi_j / 2):
        # phi_i counts once for each midpoint of bin k above it, half for its own
        i = np.arange(u.size)
        first = (np.arange(n) * FINE_PER_BIN)[:, None]
        own = (i >= first) & (i < first + FINE_PER_BIN)
        vbar = (h / FINE_PER_BIN) * (np.clip(i - first, 0, FINE_PER_BIN) + 0.5 * own)
        self.K = (vbar[:-2] - vbar[2:]) / (2 * w)

    def rates(self, rho: np.ndarray, scale: float, q: float):
        """Model strain rates at the interior bins and their derivatives in rho (matrix)."""
        deficit = np.clip(1.0 - self.L @ rho, 0.0, 1.0)
        g = scale * (self.K @ deficit**q)
        dg_drho = -scale * q * (self.K * deficit ** (q - 1.0)) @ self.L
        return g, dg_drho


@dataclass(frozen=True)
class ConstitutiveFit:
    """The fit of Eq. 3 to steady-sliding profiles.

    Attributes
    ----------
    fit : FitResult
        mu_f and q; its residuals are those of the strain rates at the bins used, in the
        order of ``profiles`` and depth.
    used : tuple of ndarray
        Per profile, a mask of its bins that entered the fit (interior bins where
        :func:`measurable_bins`).
    model_rate : tuple of ndarray
        Per profile, the fitted strain rate at the bins used.
    """

    fit: FitResult
    used: tuple[np.ndarray, ...]
    model_rate: tuple[np.ndarray, ...]


def measurable_bins(profile: SlidingProfile) -> np.ndarray:
    """Bins where both dv/dy and 1 - rho are measured: each above ``MEASURABLE_SE`` errors."""
    g, se = profile.strain_rate, profile.strain_rate_sem
    with np.errstate(invalid="ignore"):
        rate_ok = np.isfinite(g) & (se > 0) & (g > MEASURABLE_SE * se)
    fluid_ok = (1.0 - profile.rho) > MEASURABLE_SE * profile.rho_sem
    return rate_ok & fluid_ok


def _check_profile(i: int, prof: SlidingProfile) -> list[str | None]:
    n = prof.y.size
    problems: list[str | None] = [in_range(f"profile {i}: bins", n, 4, math.inf)]
    if n >= 4:
        steps = -np.diff(prof.y)
        uniform = np.allclose(steps, steps[0], rtol=1e-6) and steps[0] > 0
        problems.append(None if uniform else f"profile {i}: bins not of one height, descending")
        problems += [
            positive(f"profile {i}: sigma", prof.sigma),
            non_negative(f"profile {i}: sigma_sem", prof.sigma_sem),
            non_negative(f"profile {i}: smallest rho_sem", float(np.min(prof.rho_sem))),
        ]
    return problems


def fit_constitutive_law(profiles: Sequence[SlidingProfile]) -> ConstitutiveFit:
    r"""Fit mu_f and q of the local law, Eq. 3, to steady-sliding depth profiles.

    .. math:: (1 - \rho)^q |\sigma| = \mu_f \, dv/dy

    The data are the strain rates of each profile's interior bins, central differences of the
    bin-mean v(y); the model is Eq. 3 differenced the same way (:class:`_KernelModel`). The
    local law evaluated at the bin means is biased at 1 d_p bins, the shear layer being a few
    bins deep: on the continuum's own profiles the log-linear fit of ln(dv/dy) against
    ln(1 - rho) gives q 3–4 % low and mu_f 5–10 % high, so it only gives the starting values.
    Weighted nonlinear least squares over the interior bins where dv/dy and 1 - rho are both
    measured (:func:`measurable_bins`); each strain rate's variance adds, to its own, those of
    the model from the errors of rho (all bins) and of |sigma| (effective variance,
    re-evaluated at the estimate once). The errors leave out the correlation of the strain
    rates of bins two apart (they share a bin's v) and of neighbours (they share rho): on the
    continuum's profiles the estimates scatter by 0.7–1.0 of their stated errors.

    Parameters
    ----------
    profiles : sequence of SlidingProfile
        One or more runs, of any plate speeds and masses (mu_f and q are common to all).

    Returns
    -------
    ConstitutiveFit
        mu_f (units m_p sqrt(g/d_p), per unit length as sigma) and q, with errors
        (:data:`COVARIANCE_RULE`), the bins used and the fitted rates.

    Raises
    ------
    ParameterError
        No profiles, profiles of fewer than four bins or of unequal bins, errors not
        positive, or fewer than four measurable bins in all.
    """
    problems: list[str | None] = [in_range("profiles", len(profiles), 1, math.inf)]
    for i, prof in enumerate(profiles):
        problems += _check_profile(i, prof)
    raise_problems(problems)
    used = []
    for prof in profiles:
        u = measurable_bins(prof)
        u[[0, -1]] = False  # the model differences over neighbours: interior bins only
        used.append(u)
    total = int(sum(u.sum() for u in used))
    raise_problems([in_range("measurable bins", total, 4, math.inf)])
    models = [_KernelModel(p.y.size, p.bin_width) for p in profiles]

    def evaluate(x):
        mu_f, q = x
        out = []
        for prof, model, u in zip(profiles, models, used, strict=True):
            g, dg = model.rates(prof.rho, prof.sigma / mu_f, q)
            out.append((prof, u, g[u[1:-1]], dg[u[1:-1]]))
        return out

    def effective_errors(x):
        errs = []
        for prof, u, g, dg in evaluate(x):
            var = prof.strain_rate_sem[u] ** 2 + (dg**2) @ prof.rho_sem**2
            var += (g * prof.sigma_sem / prof.sigma) ** 2
            errs.append(np.sqrt(var))
        return np.concatenate(errs)

    data = np.concatenate([p.strain_rate[u] for p, u in zip(profiles, used, strict=True)])
    # start from the local law at the bin means, ln(dv/dy/|sigma|) = -ln mu_f + q ln(1 - rho)
    q0, intercept = np.polyfit(
        np.concatenate([np.log(1.0 - p.rho[u]) for p, u in zip(profiles, used, strict=True)]),
        np.concatenate(
            [np.log(p.strain_rate[u] / p.sigma) for p, u in zip(profiles, used, strict=True)]
        ),
        1,
    )
    x = np.array([math.exp(-intercept), float(np.clip(q0, 0.1, 19.0))])
    fit = None
    for _ in range(2):
        errors = effective_errors(x)

        def residual(x, errors=errors):
            return data - np.concatenate([g for _, _, g, _ in evaluate(x)]), errors

        fit = _weighted_fit(residual, x, ("mu_f", "q"), ([1e-6, 0.0], [np.inf, 20.0]))
        x = np.array([fit.values["mu_f"], fit.values["q"]])
    rates = tuple(g for _, _, g, _ in evaluate(x))
    return ConstitutiveFit(fit=fit, used=tuple(used), model_rate=rates)


# ------------------------------------------------------------------ diffusion, stationary Eq. 2
def bin_means(y: np.ndarray, values: np.ndarray, centres: np.ndarray, width: float) -> np.ndarray:
    """Means over bins [c - w/2, c + w/2] of the piecewise-linear function (y, values).

    Exact for the interpolant: its cumulative integral, interpolated at the bin edges.
    """
    order = np.argsort(y)
    ys, vs = y[order], values[order]
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (vs[1:] + vs[:-1]) * np.diff(ys))])

    def integral(z):
        z = np.clip(z, ys[0], ys[-1])
        k = np.clip(np.searchsorted(ys, z) - 1, 0, ys.size - 2)
        frac = z - ys[k]
        slope = (vs[k + 1] - vs[k]) / (ys[k + 1] - ys[k])
        return cum[k] + vs[k] * frac + 0.5 * slope * frac**2

    return (integral(centres + width / 2) - integral(centres - width / 2)) / width


@dataclass(frozen=True)
class DiffusionFit:
    """The fit of D to a stationary rho(y) under the sliding plate (Eq. 2).

    Attributes
    ----------
    fit : FitResult
        D (units d_p^2) and V, the plate speed of Eqs. 2–4 that places the front; its
        residuals are the bins' (those ``used``) and, last, the measured stress's.
    sigma, sigma_se : float
        |sigma| of the fitted profile and its standard error (a check on the measured one).
        Units: m_p g/d_p.
    sigma_measured : float
        The measured |sigma| given to the fit.
    used : ndarray of bool
        The bins fitted: those with rho_sem > 0 (a bin whose rho never varied, a solid one
        whose contacts all stayed stuck, has no measured error and is left out).
    y, rho : ndarray
        The fitted stationary profile on the model's grid.
    rho_bins : ndarray
        Its bin means at the data's bins.
    """

    fit: FitResult
    sigma: float
    sigma_se: float
    sigma_measured: float
    used: np.ndarray
    y: np.ndarray
    rho: np.ndarray
    rho_bins: np.ndarray


def fit_diffusion(
    y: np.ndarray,
    rho: np.ndarray,
    rho_sem: np.ndarray,
    sigma: float,
    m: float,
    rho_star: float,
    delta_star: float,
    A: float,
    *,
    sigma_sem: float,
    V0: float,
    mu_f: float = 12.0,
    q: float = 2.5,
    Ly: float | None = None,
    dy: float = DEFAULT_DY,
    D0: float = 1.0,
) -> DiffusionFit:
    r"""Fit D of Eq. 2 to the depth over which rho recovers below the sliding plate.

    The model is the stationary profile of Eq. 2 under the plate,

    .. math:: D\rho'' = f(\rho, |\sigma|/(m - y)), \qquad \rho'(0) = \rho'(-L_y) = 0,

    with the fitted rho_*, delta_*, A held fixed, averaged over the data's bins
    (:func:`bin_means`) and matched to the bin means by weighted least squares in ln D
    (over the bins with rho_sem > 0).
    The front's depth is about |sigma|/delta_M - m (delta_M the stress ratio at which the
    phases balance), so the measured |sigma| fixes it, given rho_*, delta_*, A: D is set by
    the front's width and shape. The measured |sigma| is therefore held, as one more datum
    with its standard error, not left free: left free, the fit moves the front to the data
    by moving |sigma| (by 2.4-4.8x on the committed MD runs), and then D measures the
    misfit of the fluid-branch constants, not the front's width. At fixed stress the
    profile is ill-conditioned (|sigma| hardly changes as the front deepens) and can be an
    unstable state, so the profiles are traced by the plate speed V instead, as steady
    sliding at controlled V, :func:`stickslip.continuum.sliding.steady_sliding` with Eq. 4
    (given mu_f and q: they only label the profiles by V), and the fit is in (ln D, ln V);
    |sigma| follows, with its error by the delta method. Where the stationary profile at the
    measured stress cannot follow the data (a reduced chi^2 far above 1), D is not measured
    by this run: :data:`MAX_DIFFUSION_CHI2` is the campaign's line.

    Parameters
    ----------
    y : array_like
        Bin centres, depth below the plate (<= 0), of equal height. Units: d_p.
    rho, rho_sem : array_like
        Mean order parameter per bin and its standard error.
    sigma : float
        Measured |sigma| on the plate. Units: m_p g/d_p.
    sigma_sem : float
        Its standard error (the weight of the stress as a datum). Units: m_p g/d_p.
    m : float
        Normal load at the plate, p(y) = m - y. Units: m_p g/d_p.
    rho_star, delta_star, A : float
        The constants of Eq. 2 from :func:`fit_fluid_branch`.
    V0 : float
        The run's plate speed, the starting value of V. Units: sqrt(g d_p).
    mu_f, q : float
        Eq. 3's constants, which set the speed a profile is labelled by.
    Ly : float, optional
        Depth of the modelled layer (default: to the bottom of the deepest bin). Units: d_p.
    dy : float
        Grid spacing of the model. Units: d_p.
    D0 : float
        Starting value of D. Units: d_p^2.

    Returns
    -------
    DiffusionFit
        D and V with errors (:data:`COVARIANCE_RULE`; conditional on rho_*, delta_*, A),
        the residuals, the fitted |sigma| and profile.

    Raises
    ------
    ParameterError
        Inputs of different lengths, negative errors, bins not of one height, fewer than
        four bins with errors, or constants outside their ranges.
    """
    a = _arrays(y=y, rho=rho, rho_sem=rho_sem)
    y, rho, rho_sem = a["y"], a["rho"], a["rho_sem"]
    problems = [
        in_range("bins", y.size, 4, math.inf),
        non_negative("smallest rho_sem", float(rho_sem.min())),
        in_range("bins with rho_sem > 0", int((rho_sem > 0).sum()), 4, math.inf),
        positive("sigma", abs(sigma)),
        positive("sigma_sem", sigma_sem),
        positive("V0", V0),
        positive("D0", D0),
    ]
    if y.size >= 2:
        steps = -np.diff(y)
        if not (np.allclose(steps, steps[0], rtol=1e-6) and steps[0] > 0):
            problems.append("y: bins not of one height, descending")
    raise_problems(problems)
    width = float(y[0] - y[1])
    depth = float(-y[-1] + width / 2) if Ly is None else float(Ly)
    base = ContinuumParameters(
        rho_star=rho_star, delta_star=delta_star, A=A, m=m, mu_f=mu_f, q=q, Ly=depth, V0=V0
    )
    last: dict[str, SteadySliding | None] = {"state": None}

    def state(x) -> SteadySliding:
        p = base.replace(D=math.exp(x[0]), V0=math.exp(x[1]))
        last["state"] = steady_sliding(p, dy, last["state"])
        return last["state"]

    used = rho_sem > 0

    def residual(x):
        s = state(x)
        raw = np.append((rho - bin_means(s.y, s.rho, y, width))[used], abs(sigma) + s.sigma)
        return raw, np.append(rho_sem[used], sigma_sem)

    fit = _weighted_fit(
        residual,
        [math.log(D0), math.log(V0)],
        ("D", "V"),
        ([-10.0, -15.0], [10.0, 10.0]),
        log_names=("D", "V"),
        diff_step=1e-6,
    )
    x = np.log([fit.values["D"], fit.values["V"]])
    grad = np.empty(2)
    for i in range(2):
        h = np.zeros(2)
        h[i] = 1e-5
        grad[i] = (-state(x + h).sigma + state(x - h).sigma) / 2e-5
    cov_log = fit.covariance / np.outer(np.exp(x), np.exp(x))
    s = state(x)
    return DiffusionFit(
        fit=fit,
        sigma=-s.sigma,
        sigma_se=float(math.sqrt(grad @ cov_log @ grad)),
        sigma_measured=abs(float(sigma)),
        used=used,
        y=s.y,
        rho=s.rho,
        rho_bins=bin_means(s.y, s.rho, y, width),
    )


# ------------------------------------------------------------------ relaxation, uniform Eq. 2
@dataclass(frozen=True)
class RelaxationFit:
    """The fit of eps to the relaxation of rho after a stress step (uniform Eq. 2).

    Attributes
    ----------
    fit : FitResult
        eps (units sqrt(d_p/g)), rho_start (rho at the step) and rho_end (the new fluid
        state rho_1).
    rho_star : float
        The rho_* held fixed (rho_2 = 2 rho_* - rho_1).
    tau : float
        The linear relaxation time at the end, eps/f_rho(rho_1), f_rho(rho_1) =
        (1 - rho_1)(rho_2 - rho_1). Units: sqrt(d_p/g).
    t_step : float
        Time of the step. Units: sqrt(d_p/g).
    """

    fit: FitResult
    rho_star: float
    tau: float
    t_step: float

    def curve(self, t: np.ndarray) -> np.ndarray:
        """The fitted rho(t), for t >= t_step."""
        v = self.fit.values
        return _relaxation(
            np.asarray(t, dtype=float) - self.t_step,
            v["eps"],
            v["rho_start"],
            v["rho_end"],
            self.rho_star,
        )


def _relaxation(
    t: np.ndarray, eps: float, rho_start: float, rho_end: float, rho_star: float
) -> np.ndarray:
    """rho(t) of eps rho' = -(rho - 1)(rho - rho_1)(rho - rho_2), rho(0) = rho_start."""
    r2 = 2.0 * rho_star - rho_end

    def rate(_, rho):
        return -(rho - 1.0) * (rho - rho_end) * (rho - r2) / eps

    tt = np.maximum(t, 0.0)
    sol = solve_ivp(
        rate,
        (0.0, float(tt.max())),
        [rho_start],
        t_eval=np.sort(np.unique(tt)),
        method="LSODA",
        rtol=1e-10,
        atol=1e-12,
    )
    return np.interp(tt, sol.t, sol.y[0])


def fit_relaxation(
    t: np.ndarray,
    rho: np.ndarray,
    rho_sem: np.ndarray,
    rho_star: float,
    t_step: float | None = None,
    eps0: float | None = None,
) -> RelaxationFit:
    r"""Fit eps of Eq. 2 to the relaxation of rho after a step of the stress at uniform delta.

    Uniform and stationary in depth, Eq. 2 is the ordinary differential equation

    .. math::

        \epsilon\,\dot\rho = -(\rho - 1)(\rho - \rho_1)(\rho - \rho_2),
        \qquad \rho_1 + \rho_2 = 2\rho_*,

    (the quadratic of Eq. 2 written by its roots, as in Eq. 7), rho_1 the new fluid state.
    This nonlinear equation is fitted, not its linearisation eps rho' = -f_rho (rho - rho_1),
    an exponential of time constant tau = eps/f_rho: a step of the stress moves rho by a
    sizeable part of rho_2 - rho_1, and f_rho changes along the way, so an exponential biases
    eps by the departure's relative size. The free parameters are eps, rho at the step and
    the end state rho_1 (fitting rho_1 keeps a small misfit of the fluid-branch form out of
    eps); rho_* comes from :func:`fit_fluid_branch`.

    Parameters
    ----------
    t : array_like
        Sample times, from the step on. Units: sqrt(d_p/g).
    rho, rho_sem : array_like
        Layer-mean order parameter at each sample and its standard error.
    rho_star : float
        rho_* of Eq. 2.
    t_step : float, optional
        Time of the step (default: the first sample).
    eps0 : float, optional
        Starting value of eps (default: from the time rho takes to cover 63 % of the change).

    Returns
    -------
    RelaxationFit
        eps with its error (:data:`COVARIANCE_RULE`; conditional on rho_*), the residuals,
        and tau, the linear relaxation time at the end.

    Raises
    ------
    ParameterError
        Inputs of different lengths, errors not positive, fewer than six samples, rho_*
        outside (1/2, 1), or samples before the step.
    """
    a = _arrays(t=t, rho=rho, rho_sem=rho_sem)
    t, rho, rho_sem = a["t"], a["rho"], a["rho_sem"]
    t_step = float(t[0]) if t_step is None else float(t_step)
    raise_problems(
        [
            in_range("samples", t.size, 6, math.inf),
            _positive_errors("rho_sem", rho_sem),
            in_range("rho_star", rho_star, 0.5, 1.0, low_open=True, high_open=True),
            in_range("first sample time - t_step", float(t.min()) - t_step, 0.0, math.inf),
        ]
    )
    tail = rho[-max(3, t.size // 5) :]
    rho_end0, rho_start0 = float(np.mean(tail)), float(rho[0])
    if eps0 is None:
        reached = np.abs(rho - rho_start0) >= 0.63 * abs(rho_end0 - rho_start0)
        tau0 = float(t[np.argmax(reached)] - t_step) if reached.any() else float(np.ptp(t)) / 3
        tau0 = max(tau0, float(np.ptp(t)) / (10 * t.size))
        slope = (1.0 - rho_end0) * 2.0 * max(rho_star - rho_end0, 1e-3)
        eps0 = tau0 * slope
    raise_problems([positive("eps0", eps0)])

    def residual(x):
        return rho - _relaxation(t - t_step, math.exp(x[0]), x[1], x[2], rho_star), rho_sem

    fit = _weighted_fit(
        residual,
        [math.log(eps0), rho_start0, rho_end0],
        ("eps", "rho_start", "rho_end"),
        ([-20.0, 0.0, 0.0], [5.0, 1.0, rho_star]),
        log_names=("eps",),
    )
    r1 = fit.values["rho_end"]
    tau = fit.values["eps"] / ((1.0 - r1) * (2.0 * rho_star - 2.0 * r1))
    return RelaxationFit(fit=fit, rho_star=float(rho_star), tau=float(tau), t_step=t_step)


# ------------------------------------------------------------------ extraction from run files
def block_mean(x: np.ndarray, n_blocks: int = N_BLOCKS) -> tuple[np.ndarray, np.ndarray]:
    """Mean along axis 0 and its standard error from contiguous block means.

    The error is the standard deviation of the ``n_blocks`` block means
    (:func:`stickslip.analysis.statistics.block_means`) over sqrt(n_blocks). For correlated
    samples it is right when a block is longer than the correlation time.

    Raises
    ------
    ParameterError
        Fewer samples than blocks, or fewer than two blocks.
    """
    x = np.asarray(x, dtype=float)
    raise_problems(
        [
            in_range("n_blocks", n_blocks, 2, math.inf),
            in_range("samples in the steady part", x.shape[0], n_blocks, math.inf),
        ]
    )
    blocks = block_means(x, n_blocks)
    return x.mean(axis=0), blocks.std(axis=0, ddof=1) / math.sqrt(n_blocks)


def _steady(t: np.ndarray, start: float, end: float, settling_time: float | None) -> np.ndarray:
    """Samples of [start, end) after settling (default: the last half)."""
    begin = start + (0.5 * (end - start) if settling_time is None else settling_time)
    return (t >= begin) & (t < end)


def _parameter(run: Run, name: str, source: str):
    if name not in run.parameters:
        raise ParameterError([f"{source or 'run'}: parameter {name} missing"])
    return run.parameters[name]


def _schedule(run: Run, source: str) -> tuple[np.ndarray, np.ndarray]:
    """Start times and applied delta of the steps of ``delta_schedule``."""
    raw = _parameter(run, "delta_schedule", source)
    try:
        sched = np.asarray(raw, dtype=float).reshape(-1, 2)
    except (TypeError, ValueError):
        raise ParameterError(
            [f"{source or 'run'}: delta_schedule = {raw!r}; valid: a list of [t_start, delta]"]
        ) from None
    if sched.shape[0] == 0 or np.any(np.diff(sched[:, 0]) <= 0):
        raise ParameterError(
            [f"{source or 'run'}: delta_schedule's start times must rise; got {raw!r}"]
        )
    return sched[:, 0], sched[:, 1]


def layer_rho(run: Run, wall_bins: int, source: str) -> np.ndarray:
    """rho(t) averaged over the bins, less ``wall_bins`` at each wall."""
    if run.profiles is None:
        raise ParameterError([f"{source or 'run'}: no profiles"])
    n = run.profiles.y.size
    raise_problems([in_range("wall_bins", wall_bins, 0, (n - 1) / 2)])
    rho = run.profiles.rho
    return rho[:, wall_bins : n - wall_bins].mean(axis=1)


@dataclass(frozen=True)
class StressSteps:
    """Steady states of each step of a uniform-delta run (the input of the fluid fit).

    Attributes
    ----------
    t_start, t_end : ndarray
        Each step's span. Units: sqrt(d_p/g).
    delta : ndarray
        Applied stress ratio |sigma|/p of each step (the schedule's).
    rho, rho_sem : ndarray
        Steady mean layer rho and its standard error.
    delta_measured, delta_measured_sem : ndarray
        Steady mean |sigma|/p measured on the wall and its error (a check of the control).
    source : str
        The run file.
    """

    t_start: np.ndarray
    t_end: np.ndarray
    delta: np.ndarray
    rho: np.ndarray
    rho_sem: np.ndarray
    delta_measured: np.ndarray
    delta_measured_sem: np.ndarray
    source: str = ""


def stress_steps(
    run: Run,
    *,
    settling_time: float | None = None,
    n_blocks: int = N_BLOCKS,
    wall_bins: int = 1,
    source: str = "",
) -> StressSteps:
    """The steady rho of each step of a uniform-delta run, for :func:`fit_fluid_branch`.

    Reads the parameters ``p`` and ``delta_schedule``, the series ``t``, ``sigma`` and the
    profiles ``t``, ``rho``. The layer's rho at each snapshot is the mean over the bins, less
    ``wall_bins`` at each wall (the grains there are layered by the wall); each step runs
    from its start to the next step's (the last to the last sample) and is steady after
    ``settling_time`` (default: its last half); means and errors by :func:`block_mean`.

    Raises
    ------
    ParameterError
        A parameter or the profiles missing, a malformed schedule, or a step with fewer
        steady samples than ``n_blocks``.
    """
    starts, deltas = _schedule(run, source)
    p = float(_parameter(run, "p", source))
    raise_problems([positive("p", p)])
    rho_t = layer_rho(run, wall_bins, source)
    tp, ts = run.profiles.t, run.series.t
    last = max(float(tp[-1]), float(ts[-1]))
    ends = np.append(starts[1:], np.nextafter(last, math.inf))
    rows = []
    for k, (start, end) in enumerate(zip(starts, ends, strict=True)):
        try:
            rho, rho_se = block_mean(rho_t[_steady(tp, start, end, settling_time)], n_blocks)
            sig = np.abs(run.series.sigma[_steady(ts, start, end, settling_time)]) / p
            dm, dm_se = block_mean(sig, n_blocks)
        except ParameterError as err:
            raise ParameterError([f"step {k} (t = {start:g}): {e}" for e in err.problems]) from None
        rows.append((rho, rho_se, dm, dm_se))
    rho, rho_se, dm, dm_se = (np.array(c, dtype=float) for c in zip(*rows, strict=True))
    return StressSteps(starts, ends, deltas, rho, rho_se, dm, dm_se, source)


@dataclass(frozen=True)
class RelaxationData:
    """rho(t) over one step of a uniform-delta run (the input of :func:`fit_relaxation`).

    Attributes
    ----------
    t, rho, rho_sem : ndarray
        Sample times over the step, the layer rho and its error per sample.
    t_step : float
        The step's start. Units: sqrt(d_p/g).
    delta_before, delta_after : float
        Applied stress ratio before and after the step.
    source : str
        The run file.
    """

    t: np.ndarray
    rho: np.ndarray
    rho_sem: np.ndarray
    t_step: float
    delta_before: float
    delta_after: float
    source: str = ""


def relaxation_after_step(
    run: Run,
    step: int,
    *,
    settling_time: float | None = None,
    wall_bins: int = 1,
    source: str = "",
) -> RelaxationData:
    """rho(t) after step ``step`` (>= 1) of a uniform-delta run, for :func:`fit_relaxation`.

    Reads the parameter ``delta_schedule`` and the profiles ``t``, ``rho``. Every snapshot of
    the step is taken; each sample's error is the standard deviation of the layer rho over
    the step's steady part (after ``settling_time``, default its last half), the noise level
    taken as the same through the relaxation. The profiles must be stored often enough to
    resolve the relaxation: at the paper's eps = 0.02, tau = eps/f_rho is 0.02–0.05
    sqrt(d_p/g), so profiles every 0.005 or less after the step.

    Raises
    ------
    ParameterError
        ``step`` outside the schedule (or 0: no step before it), the profiles missing, or
        fewer than three steady samples.
    """
    starts, deltas = _schedule(run, source)
    raise_problems([in_range("step", step, 1, starts.size - 1)])
    rho_t = layer_rho(run, wall_bins, source)
    tp = run.profiles.t
    end = starts[step + 1] if step + 1 < starts.size else np.nextafter(float(tp[-1]), math.inf)
    inside = (tp >= starts[step]) & (tp < end)
    steady = _steady(tp, starts[step], end, settling_time)
    raise_problems([in_range("steady samples of the step", int(steady.sum()), 3, math.inf)])
    noise = float(np.std(rho_t[steady], ddof=1))
    return RelaxationData(
        t=tp[inside],
        rho=rho_t[inside],
        rho_sem=np.full(int(inside.sum()), noise),
        t_step=float(starts[step]),
        delta_before=float(deltas[step - 1]),
        delta_after=float(deltas[step]),
        source=source,
    )


def sliding_profile(
    run: Run,
    *,
    settling_time: float | None = None,
    n_blocks: int = N_BLOCKS,
    source: str = "",
) -> SlidingProfile:
    """The steady-sliding profiles of a run at controlled plate speed, for Eqs. 2 and 3.

    Reads the parameters ``m`` and ``V0``, the series ``t``, ``sigma`` and the profiles
    ``t``, ``y``, ``rho``, ``v``. The steady part is from ``settling_time`` on (default: the
    last half of the run). Per snapshot, the strain rate at each interior bin is the central
    difference (v_{k-1} - v_{k+1})/(y_{k-1} - y_{k+1}); rho, the strain rate and |sigma| are
    averaged over the steady part with errors from the time scatter (:func:`block_mean`).

    Raises
    ------
    ParameterError
        A parameter or the profiles missing, fewer than four bins, or fewer steady samples
        than ``n_blocks``.
    """
    m = float(_parameter(run, "m", source))
    V0 = float(_parameter(run, "V0", source))
    prof = run.profiles
    if prof is None:
        raise ParameterError([f"{source or 'run'}: no profiles"])
    raise_problems([in_range("bins", prof.y.size, 4, math.inf)])
    end = np.nextafter(max(float(prof.t[-1]), float(run.series.t[-1])), math.inf)
    start = min(float(prof.t[0]), float(run.series.t[0]))
    keep = _steady(prof.t, start, end, settling_time)
    rate = np.full(prof.v.shape, np.nan)
    rate[:, 1:-1] = (prof.v[:, :-2] - prof.v[:, 2:]) / (prof.y[:-2] - prof.y[2:])
    rho, rho_se = block_mean(prof.rho[keep], n_blocks)
    g, g_se = block_mean(rate[keep], n_blocks)
    sig, sig_se = block_mean(
        np.abs(run.series.sigma[_steady(run.series.t, start, end, settling_time)]), n_blocks
    )
    return SlidingProfile(
        y=np.asarray(prof.y, dtype=float),
        rho=rho,
        rho_sem=rho_se,
        strain_rate=g,
        strain_rate_sem=g_se,
        sigma=float(sig),
        sigma_sem=float(sig_se),
        m=m,
        V0=V0,
        source=source,
    )


# ------------------------------------------------------------------ the noise, stuck layer
def solid_stability(delta: np.ndarray | float, rho_star: float, delta_star: float, A: float):
    """lambda_s(delta) = df/drho at rho = 1 of Eq. 2, 1 - 2 rho_* + rho_*^2 e^{-A(delta^2 -
    delta_*^2)}: the rate (times eps) at which a stuck layer's deficit 1 - rho decays; it
    vanishes at the edge delta_c."""
    return 1.0 - 2.0 * rho_star + rho_star**2 * np.exp(-A * (np.square(delta) - delta_star**2))


@dataclass(frozen=True)
class StuckDeficit:
    """The deficit u = 1 - rho of the top profile bin while the plate is stuck, binned in
    the surface stress ratio delta(0) = |sigma|/m.

    Attributes
    ----------
    delta : ndarray
        Bin centres of delta(0).
    u, u_sem : ndarray
        Mean deficit per bin and its standard error (block means over each bin's samples in
        time order, :data:`N_BLOCKS` blocks where they hold two samples each, else the
        scatter over the samples).
    n : ndarray of int
        Samples per bin.
    """

    delta: np.ndarray
    u: np.ndarray
    u_sem: np.ndarray
    n: np.ndarray


def stuck_surface_deficit(
    runs: Sequence[Run], events: Sequence[Sequence], bin_width: float = 0.02, minimum: int = 20
) -> StuckDeficit:
    """The top bin's deficit 1 - rho at each profile of the stick phases of stick-slip runs,
    binned in delta(0) (bins with at least ``minimum`` samples).

    A profile counts as stuck when it lies between a slip's end (or the run's start) and the
    next slip's onset less that slip's precursor lead (the deficit before the layer starts to
    fail), with the plate slower than the run's ``V_tr_off`` there. ``events``: each run's
    slips (:func:`stickslip.analysis.slips.detect_slips`).
    """
    deltas, deficits = [], []
    for run, found in zip(runs, events, strict=True):
        prof, s = run.profiles, run.series
        m, v_off = float(run.parameters["m"]), float(run.parameters.get("V_tr_off", 0.005))
        starts = [float(s.t[0])] + [e.end for e in found if e.complete]
        ends = [
            e.onset - (e.precursor_lead if math.isfinite(e.precursor_lead) else 0.0) for e in found
        ]
        ends += [float(s.t[-1])] * (len(starts) - len(ends))
        speed = np.interp(prof.t, s.t, np.abs(s.V))
        stress = np.interp(prof.t, s.t, np.abs(s.sigma)) / m
        stuck = np.zeros(prof.t.size, dtype=bool)
        for a, b in zip(starts, ends, strict=False):
            stuck |= (prof.t > a) & (prof.t < b)
        stuck &= speed < v_off
        deltas.append(stress[stuck])
        deficits.append(1.0 - prof.rho[stuck, 0].astype(float))
    delta, u = np.concatenate(deltas), np.concatenate(deficits)
    edges = np.arange(0.0, float(delta.max(initial=0.0)) + bin_width, bin_width)
    rows = []
    for lo in edges[:-1]:
        inside = (delta >= lo) & (delta < lo + bin_width)
        k = int(inside.sum())
        if k < minimum:
            continue
        blocks = N_BLOCKS if k >= 2 * N_BLOCKS else 2
        mean, sem = block_mean(u[inside], blocks)
        rows.append((lo + 0.5 * bin_width, float(mean), float(sem), k))
    table = np.array(rows, dtype=float).reshape(-1, 4)
    return StuckDeficit(table[:, 0], table[:, 1], table[:, 2], table[:, 3].astype(int))


def fit_noise_rate(
    deficit: StuckDeficit, rho_star: float, delta_star: float, A: float, eps: float
) -> FitResult:
    r"""The noise rate R of the continuum's perturbation of rho (a rate per unit time,
    :class:`stickslip.continuum.parameters.Noise`) from the stuck layer's deficit.

    In stick, Eq. 2 linearised about the solid with the perturbation's mean rate R/2 is
    eps du/dt = -lambda_s(delta) u + eps R/2 (u = 1 - rho, :func:`solid_stability`), whose
    quasi-static deficit is

    .. math:: u = \frac{\epsilon R}{2 \lambda_s(\delta)},

    linear in R: fitted by weighted least squares over the bins where the solid is stable
    (lambda_s > 0), with eps held (the data fix eps R, not each: R's error is conditional
    on eps, whose relative error adds to R's). The diffusion term is left out: a deficit
    uniform over the stuck layer (the MD's top bins stuck alike).

    Raises
    ------
    ParameterError
        Fewer than two bins where the solid is stable, or eps not positive.
    """
    raise_problems([positive("eps", eps)])
    lam = solid_stability(deficit.delta, rho_star, delta_star, A)
    stable = lam > 0
    raise_problems([in_range("bins where the solid is stable", int(stable.sum()), 2, math.inf)])
    a = eps / (2.0 * lam[stable])
    u, e = deficit.u[stable], deficit.u_sem[stable]

    def residual(x):
        return u - a * x[0], e

    start = float(np.sum(a * u / e**2) / np.sum(a * a / e**2))
    return _weighted_fit(residual, [start], ("noise_rate",), ([0.0], [np.inf]))
