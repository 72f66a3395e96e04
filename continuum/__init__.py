"""The paper's continuum theory of the sheared layer under a spring-pulled plate.

Modules, one equation family each:

* :mod:`stickslip.continuum.parameters` – the physical parameters and the noise.
* :mod:`stickslip.continuum.order_parameter` – Eq. 2 (the Ginzburg-Landau equation) and its grid.
* :mod:`stickslip.continuum.plate` – Eqs. 1, 3–6 (plate, spring, constitutive relation, stick/slip).
* :mod:`stickslip.continuum.pde` – the implicit solver of Eqs. 1–6.
* :mod:`stickslip.continuum.reduced` – the reduced front model, Eqs. 1 and 9.
* :mod:`stickslip.continuum.bdf2`, :mod:`stickslip.continuum.reduced_steps` – their time steppers
  (BDF2 for the
  PDE; BDF up to order 3, written out, for the reduced model), with
  :mod:`stickslip.continuum.stepping` (step control, landing on switches).
* :mod:`stickslip.continuum.analytic` – closed forms: C0, C1, sigma_slip, Eq. 10, growth rates.
* :mod:`stickslip.continuum.sliding` – steady sliding and its linear stability (Fig. 1).
* :mod:`stickslip.continuum.stuck_state` – linear stability of the stuck state rho = 1.
* :mod:`stickslip.continuum.recording` – collects a run into the common run format.
"""
