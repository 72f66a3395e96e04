r"""Variable-step BDF for the reduced front model, written out for its three variables.

The reduced model (:mod:`stickslip.continuum.reduced`) is an ODE in (Delta, V, z): in stick (Eqs. 5,
6) Delta and z, with V and sigma following from them; in slip (Eqs. 1, 4) all three. z is
ln xi below the cut-off xi_c (the linear regime) and xi at the front (Eq. 9).

The method follows :mod:`stickslip.continuum.bdf2` (steps that cross a switch are taken again,
shorter, until they end on it, :func:`stickslip.continuum.stepping.land_on_first_switch`; a step
whose Newton iteration fails is retried at a quarter of its length; steps are accepted or
rejected, and the next one sized, by the same
:class:`stickslip.continuum.stepping.StepSizeController`, with the error's power the number
of the predictor's points and the growth cap of the next step's order), with three
differences:

* the order rises to ``order`` (3 by default; 2 is the PDE's BDF2) as points accumulate
  after a switch, the first step being backward Euler over h and over two halves,
  extrapolated (2 y_half - y_full: L-stable, local error O(h^3), so that fixed steps
  converge at order 3; the difference of the two is that step's error estimate);
* the local error is the distance between the step's result and the polynomial through
  the last k + 1 points (k the step's order), which also starts Newton,

  .. math::

      \mathrm{LTE} \approx \frac{h_\beta}{t_{n+1} - t_{n-k}}\,
      \lVert y_{n+1} - P_k(t_{n+1}) \rVert ,

  with h_beta the step's implicit coefficient (for constant steps, the BDF-k error
  constant beta_k/(k+1) times h^{k+1} y^{(k+1)});
* history times count from the last switch (near a switch steps are short, and
  differences of times of order t would lose the digits the weights need).

It keeps the state in local floats, and each step's equations reduce to one equation in z
(see :func:`_newton_solver`): the generic integrator's per-step bookkeeping (tuples,
history lists, one call per protocol method) costs several times the arithmetic of a
three-variable step, and this model's point is to be cheap. The PDE keeps the generic loop
(its steps are numpy work).

Watched variables and their reference scales: Delta (0.01 m/kappa), V (V_tr; slip only) and
z (1). The error of each is |LTE| / (rtol (|value| + scale)).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from operator import mul
from typing import Protocol

from stickslip.continuum.plate import SLIP, STICK
from stickslip.continuum.stepping import (
    LANDED,
    Stats,
    StepControl,
    StepFailure,
    StepSizeController,
    land_on_first_switch,
)
from stickslip.core.validation import one_of, raise_problems

LINEAR, FRONT = 0, 1
DEFAULT_ORDER = 3
NEWTON_ITERATIONS = 30
# Newton converges quadratically (the Jacobian is exact): a correction below this fraction
# of its variable's scale leaves an error of order its square
NEWTON_TOLERANCE = 1e-7


class FrontModel(Protocol):
    """What the stepper reads of the model (:class:`stickslip.continuum.reduced.
    ReducedFrontModel`): its constants, its cut-off and xi from the state variable z."""

    step_constants: tuple
    xi_c: float

    def depth(self, z: float, regime: int) -> float: ...


def integrate_reduced(
    model: FrontModel,
    y0: tuple,
    mode: tuple[int, int],
    t0: float,
    t_end: float,
    control: StepControl,
    progress: Callable[[float, float], None] | None = None,
    order: int = DEFAULT_ORDER,
) -> tuple[float, tuple, tuple[int, int], Stats, list]:
    """Step the reduced model from (t0, y0 = (Delta, V, z, sigma), mode) to t_end.

    ``model`` is a :class:`stickslip.continuum.reduced.ReducedFrontModel`; ``order`` the
    highest BDF order (2 or 3). Fixed steps (``control.dt``) use it too.

    Returns the final (t, y, mode), the step counts, and the accepted points as rows
    (t, Delta, V, sigma, phase, xi), the first one the start. A step that ends on a switch
    is recorded in the mode it was taken in; the next step starts in the new one.
    """
    raise_problems([one_of("order", order, (2, 3))])
    kappa, mu_f, m, _, V_tr, fluidity, *_ = model.step_constants
    xi_c = model.xi_c
    a_stick = kappa * fluidity / mu_f  # V = a_stick Delta xi in stick (Eq. 6)
    b_slip = mu_f / fluidity  # sigma = -b_slip V / xi in slip (Eq. 4)
    scale_D = 1e-2 * m / kappa
    adaptive, rtol = control.adaptive, control.rtol
    controller = StepSizeController(control)
    # how close a step must end to a switch: adaptive steps, a tenth of rtol (a switch value
    # off by that moves the switch by a time far below the steps' own error); fixed steps,
    # LANDED (their convergence is measured to small errors)
    landing = 0.1 * rtol if adaptive else LANDED
    newton = _newton_solver(model)
    exp = math.exp

    def history(*point):
        """The history (times, Delta, V, z) holding ``point``, order + 1 points at most."""
        return tuple(deque([value], maxlen=order + 1) for value in point)

    phase, regime = mode

    # the accepted points since the last switch, newest last, their times counted from
    # that switch (t_base)
    t = t_base = t0
    Delta, V, z, sigma = y0
    ts, Ds, Vs, zs = history(0.0, Delta, V, z)
    # the last step's predictor of (Delta, V, z), its error factor and number of points (the
    # error's power), and the BDF order of the step after it
    P_D = P_V = P_z = 0.0
    err_factor, err_points, next_order = 1.0, 2, 2

    def start(h_try: float) -> tuple:
        """The first step after a switch: backward Euler over h and over two halves,
        extrapolated (2 y_half - y_full, local error O(h^3), L-stable); the difference of the
        two is the error estimate."""
        nonlocal P_D, P_V, P_z, err_factor, err_points, next_order
        D, V, z = Ds[0], Vs[0], zs[0]
        full = newton(h_try, D, V, z, D, V, z, phase, regime)
        half = newton(0.5 * h_try, D, V, z, D, V, z, phase, regime)
        half = newton(0.5 * h_try, half[0], half[1], half[2], *half[:3], phase, regime)
        P_D, P_V, P_z = full[:3]
        err_factor, err_points, next_order = 1.0, 2, 2
        return consistent(2.0 * half[0] - full[0], 2.0 * half[1] - full[1], 2.0 * half[2] - full[2])

    def consistent(D, V, z) -> tuple:
        """(Delta, V, z, sigma, xi) with V (stick, Eq. 6), sigma (Eqs. 4, 5) from the state."""
        if regime == FRONT:
            if z <= 0.0:
                raise StepFailure("the front left its domain (xi <= 0)")
            xi = z
        else:
            xi = exp(z)
        if phase == STICK:
            return D, a_stick * xi * D, z, -kappa * D, xi
        return D, V, z, -b_slip * V / xi, xi

    def solve(h_try: float) -> tuple:
        """A step of length h_try from the history; keeps the predictor for the error."""
        nonlocal P_D, P_V, P_z, err_factor, err_points, next_order
        n = len(ts)
        if n == 1:
            return start(h_try)
        T = ts[-1] + h_try
        if n == 4:  # the common step of order 3, written out (as the general branch below)
            t0, t1, t2, t3 = ts
            d0, d1, d2 = T - t0, T - t1, T - t2
            t01, t02, t03, t12, t13, t23 = t0 - t1, t0 - t2, t0 - t3, t1 - t2, t1 - t3, t2 - t3
            bh = 1.0 / (1.0 / d1 + 1.0 / d2 + 1.0 / h_try)
            c1 = d2 * h_try / (d1 * t12 * t13) * bh
            c2 = -d1 * h_try / (d2 * t12 * t23) * bh
            c3 = d1 * d2 / (h_try * t13 * t23) * bh
            w0 = d1 * d2 * h_try / (t01 * t02 * t03)
            w1 = -d0 * d2 * h_try / (t01 * t12 * t13)
            w2 = d0 * d1 * h_try / (t02 * t12 * t23)
            w3 = -d0 * d1 * d2 / (t03 * t13 * t23)
            D0, D1, D2, D3 = Ds
            V0_, V1, V2, V3 = Vs
            z0, z1, z2, z3 = zs
            PD = w0 * D0 + w1 * D1 + w2 * D2 + w3 * D3
            PV = w0 * V0_ + w1 * V1 + w2 * V2 + w3 * V3
            Pz = w0 * z0 + w1 * z1 + w2 * z2 + w3 * z3
            P_D, P_V, P_z = PD, PV, Pz
            err_factor, err_points, next_order = bh / d0, 4, 3
            return newton(
                bh,
                c1 * D1 + c2 * D2 + c3 * D3,
                c1 * V1 + c2 * V2 + c3 * V3,
                c1 * z1 + c2 * z2 + c3 * z3,
                PD,
                PV,
                Pz,
                phase,
                regime,
            )
        k = n if n < order else order  # BDF order of this step
        q = n if n < k + 1 else k + 1  # the predictor's points
        times, Dh, Vh, zh = list(ts), list(Ds), list(Vs), list(zs)
        bh, cs = _bdf_weights(times[n - k :], T)
        ws = _extrapolation_weights(times[n - q :], T)
        HD = sum(map(mul, cs, Dh[n - k :]))
        HV = sum(map(mul, cs, Vh[n - k :]))
        Hz = sum(map(mul, cs, zh[n - k :]))
        PD = sum(map(mul, ws, Dh[n - q :]))
        PV = sum(map(mul, ws, Vh[n - q :]))
        Pz = sum(map(mul, ws, zh[n - q :]))
        P_D, P_V, P_z = PD, PV, Pz
        err_factor, err_points = bh / (T - times[n - q]), q
        next_order = n + 1 if n < order else order
        return newton(bh, HD, HV, Hz, PD, PV, Pz, phase, regime)

    def stick_slip(D: float, V: float, xi: float) -> float:
        """The stick/slip switch value of :mod:`stickslip.continuum.plate` in the current
        phase: |V| - V_tr in stick, max(|V|, |V_held|) - V_tr in slip, with the velocity the
        layer would hold the plate at, V_held = a_stick xi Delta (Eq. 6)."""
        if phase == STICK:
            return abs(V) - V_tr
        return max(abs(V), abs(a_stick * xi * D)) - V_tr

    def switches_of(y: tuple) -> tuple[float, float]:
        return (stick_slip(y[0], y[1], y[4]), y[4] - xi_c)

    xi = model.depth(z, regime)
    rows = [(t, Delta, V, sigma, phase, xi)]
    stats = Stats()
    g_V, g_xi = stick_slip(Delta, V, xi), xi - xi_c
    h = controller.restart()
    judge = controller.judge
    quick = 0  # switches in a row after steps of almost no length
    t_stop = t_end - 1e-12 * max(1.0, abs(t_end))
    while t < t_stop:
        if h > t_end - t:
            h = t_end - t
        try:  # a Newton failure, in the step or in landing it, retries it shorter
            D_new, V_new, z_new, sigma_new, xi_new = solve(h)
            err = None
            if adaptive:  # the module's LTE over the tolerance, the largest of the watched
                f = err_factor / rtol
                err = abs(f * (D_new - P_D)) / (abs(D_new) + scale_D)
                e = abs(f * (z_new - P_z)) / (abs(z_new) + 1.0)
                if not e <= err:  # also catches nan
                    err = e
                if phase == SLIP:
                    e = abs(f * (V_new - P_V)) / (abs(V_new) + V_tr)
                    if not e <= err:
                        err = e
                if not math.isfinite(err):
                    err = math.inf
            accepted, h_next = judge(h, err, err_points, next_order)
            if not accepted:
                stats.rejected += 1
                h = h_next
                continue
            g_V_new = stick_slip(D_new, V_new, xi_new)
            g_xi_new = xi_new - xi_c
            crossed = None
            h_taken = h
            if (
                (g_V_new > 0.0) != (g_V > 0.0)
                or (g_xi_new > 0.0) != (g_xi > 0.0)
                or not (g_V_new and g_xi_new)
            ):
                landed = land_on_first_switch(
                    lambda theta, h=h: solve(theta * h),
                    switches_of,
                    (g_V, g_xi),
                    (D_new, V_new, z_new, sigma_new, xi_new),
                    (g_V_new, g_xi_new),
                    h,
                    landing,
                )
                if landed is not None:
                    (D_new, V_new, z_new, sigma_new, xi_new), theta, crossed = landed
                    h_taken = theta * h
        except StepFailure as failure:
            h = controller.retry(h, t, failure)
            stats.rejected += 1
            continue
        stats.steps += 1
        tau = ts[-1] + h_taken
        t = t_base + tau
        rows.append((t, D_new, V_new, sigma_new, phase, xi_new))
        Delta, V, z, sigma, xi = D_new, V_new, z_new, sigma_new, xi_new
        if crossed is not None:
            stats.switches += 1
            quick = quick + 1 if h_taken < 1e-9 * max(1.0, abs(t)) else 0
            if quick > 100:
                raise StepFailure(f"the switches chatter at t = {t:g} (mode {(phase, regime)})")
            phase, regime, z = _cross(phase, regime, z, crossed)
            t_base = t
            ts, Ds, Vs, zs = history(0.0, Delta, V, z)
            g_V, g_xi = stick_slip(Delta, V, xi), xi - xi_c
            h = controller.restart()
        else:
            ts.append(tau)  # the deques drop their oldest point when full
            Ds.append(Delta)
            Vs.append(V)
            zs.append(z)
            g_V, g_xi = g_V_new, g_xi_new
            h = h_next
        if progress is not None and stats.steps % 1000 == 0:
            progress(t, t_end)
    return t, (Delta, V, z, sigma), (phase, regime), stats, rows


def _cross(phase: int, regime: int, z: float, crossed: list[int]) -> tuple[int, int, float]:
    """(phase, regime, z) after the switches ``crossed``, in order (0: stick <-> slip; 1:
    the cut-off xi_c, z = ln xi <-> xi)."""
    for k in crossed:
        if k == 0:
            phase = SLIP if phase == STICK else STICK
        else:
            z = math.exp(z) if regime == LINEAR else math.log(z)
            regime = FRONT if regime == LINEAR else LINEAR
    return phase, regime, z


def _newton_solver(model: FrontModel) -> Callable[..., tuple]:
    """The Newton solve of one step of ``model`` in the mode (phase, regime),
    ``newton(bh, H_Delta, H_V, H_z, Delta, V, z, phase, regime)``, its constants bound."""
    kappa, mu_f, m, V0, V_tr, fluidity, nu, C0, C1, lam_a, lam_b = model.step_constants
    a_stick = kappa * fluidity / mu_f  # V = a_stick Delta xi in stick (Eq. 6)
    b_slip = mu_f / fluidity  # sigma = -b_slip V / xi in slip (Eq. 4)
    two_over_m = 2.0 / m
    newton_tolerance = NEWTON_TOLERANCE
    exp = math.exp

    def newton(bh, HD, HV, Hz, D, V, z, phase, regime):
        """Solve y - H = bh F(y) from the guess (D, V, z); returns (D, V, z, sigma, xi).

        Delta and V enter the step's equations linearly once z (hence xi) is given: in stick
        Delta = (H_Delta + bh V0) / (1 + bh a xi) with V = a xi Delta (Eq. 6); in slip
        V = (m H_V + bh kappa (H_Delta + bh V0)) / (m + bh^2 kappa + bh b / xi) (Eqs. 1, 4,
        sigma = -b V / xi) and Delta = H_Delta + bh (V0 - V). What is left is one equation
        for z, solved by Newton with its derivative in closed form. It stops when the
        correction and what it implies for Delta and V fall below NEWTON_TOLERANCE of their
        scales; NaN never stops it (the loop then runs out). ``D`` and ``V`` of the guess
        set those scales only.
        """
        stick, front = phase == STICK, regime == FRONT
        tol_D = newton_tolerance * (1.0 + abs(D))
        tol_V = newton_tolerance * (abs(V) + V_tr)
        tol_z = newton_tolerance * (1.0 + abs(z))
        D_free = HD + bh * V0
        V_free = m * HV + bh * kappa * D_free
        den_base = m + bh * bh * kappa
        bh_a = bh * a_stick
        converged = False
        for _ in range(NEWTON_ITERATIONS):
            # xi and dxi/dz from z
            if front:
                if z <= 0.0:  # the front left its domain
                    break
                xi, dxi = z, 1.0
            else:
                if z > 700.0 or (z < -700.0 and (nu or not stick)):  # ran off: exp over-
                    break  # or underflows (without noise, z = -1e300 holds xi = 0 in stick)
                xi = dxi = exp(z)
            # Delta, V, sigma given z (returned once the last correction was small), and
            # their derivatives in z
            if stick:
                hold = 1.0 / (1.0 + bh_a * xi)
                D = D_free * hold
                sigma = -kappa * D
                if converged:
                    return D, a_stick * xi * D, z, sigma, xi
                dsigma = kappa * D * bh_a * dxi * hold  # -kappa dDelta/dz
                dD = -dsigma / kappa
            else:
                b_xi = b_slip / xi
                den = den_base + bh * b_xi
                V = V_free / den
                sigma = -b_xi * V
                if converged:
                    return HD + bh * (V0 - V), V, z, sigma, xi
                dlnxi = dxi / xi
                dV = V * bh * b_xi * dlnxi / den
                dsigma = -b_xi * dV - sigma * dlnxi
            # z's rate (Eq. 9, or the linear regime with the noise source) and its derivative
            if front:
                c0s = C0 * sigma
                taper = 1.0 - two_over_m * z
                G = c0s * sigma * taper - C1
                dG = 2.0 * c0s * taper * dsigma - two_over_m * c0s * sigma
            else:
                nu_xi = nu / xi if nu else 0.0  # without noise xi = 0 stays 0
                G = lam_a * sigma * sigma - lam_b + nu_xi
                dG = 2.0 * lam_a * sigma * dsigma - nu_xi
            step = (Hz + bh * G - z) / (1.0 - bh * dG)
            z += step
            if stick:
                converged = -tol_z <= step <= tol_z and -tol_D <= dD * step <= tol_D
            else:
                dV *= step
                converged = (
                    -tol_z <= step <= tol_z and -tol_V <= dV <= tol_V and -tol_D <= bh * dV <= tol_D
                )
        raise StepFailure(f"Newton did not converge (bh={bh:g}, mode {(phase, regime)})")

    return newton


def _bdf_weights(nodes: list, T: float) -> tuple[float, tuple]:
    """BDF with the points ``nodes`` (2 or 3, oldest first) and the new time T, as
    y(T) - sum_j c_j y_j = bh y'(T): returns (bh, (c_j)).

    From the Lagrange basis on (nodes, T): y'(T) = alpha_T y(T) + sum_j alpha_j y_j, with
    bh = 1/alpha_T and c_j = -alpha_j bh.
    """
    if len(nodes) == 2:
        t1, t2 = nodes
        d1, d2 = T - t1, T - t2
        bh = 1.0 / (1.0 / d1 + 1.0 / d2)
        return bh, (d2 / (d1 * (t1 - t2)) * bh, d1 / (d2 * (t2 - t1)) * bh)
    t1, t2, t3 = nodes
    d1, d2, d3 = T - t1, T - t2, T - t3
    bh = 1.0 / (1.0 / d1 + 1.0 / d2 + 1.0 / d3)
    return bh, (
        d2 * d3 / (d1 * (t1 - t2) * (t1 - t3)) * bh,
        d1 * d3 / (d2 * (t2 - t1) * (t2 - t3)) * bh,
        d1 * d2 / (d3 * (t3 - t1) * (t3 - t2)) * bh,
    )


def _extrapolation_weights(nodes: list, T: float) -> tuple:
    """Weights w_j of the polynomial through the points ``nodes`` (2 to 4), at T."""
    if len(nodes) == 2:
        t0, t1 = nodes
        w0 = (T - t1) / (t0 - t1)
        return w0, 1.0 - w0
    if len(nodes) == 3:
        t0, t1, t2 = nodes
        d0, d1, d2 = T - t0, T - t1, T - t2
        return (
            d1 * d2 / ((t0 - t1) * (t0 - t2)),
            d0 * d2 / ((t1 - t0) * (t1 - t2)),
            d0 * d1 / ((t2 - t0) * (t2 - t1)),
        )
    t0, t1, t2, t3 = nodes
    d0, d1, d2, d3 = T - t0, T - t1, T - t2, T - t3
    return (
        d1 * d2 * d3 / ((t0 - t1) * (t0 - t2) * (t0 - t3)),
        d0 * d2 * d3 / ((t1 - t0) * (t1 - t2) * (t1 - t3)),
        d0 * d1 * d3 / ((t2 - t0) * (t2 - t1) * (t2 - t3)),
        d0 * d1 * d2 / ((t3 - t0) * (t3 - t1) * (t3 - t2)),
    )
