"""The paper's numbers that every model and campaign takes as its defaults, written once.

Dimensionless, in the paper's units (lengths d_p, masses m_p, times sqrt(d_p/g)); per unit
plate length as in Eq. 1.
"""

PLATE_MASS = 20.0
"""m = M/Lx, the 10 g plate of the experiment (Eq. 1) [m_p/d_p]."""
SPRING_CONSTANT = 2.7
"""kappa = K/Lx, the 135 N/m spring of the experiment (Eq. 1) [m_p g/d_p^2]."""
PULLING_SPEED = 0.01
"""V0 of the relaxation oscillations of Fig. 2 [sqrt(g d_p)]."""

NOISE_PER_STEP = 1e-6
"""xi: the largest value subtracted from rho per node and time step."""
NOISE_STEP = 0.01
"""The time step at which ``NOISE_PER_STEP`` is taken (the paper states none)."""
NOISE_RATE = NOISE_PER_STEP / NOISE_STEP
"""The paper's noise as a rate per unit time, xi/dt = 1e-4 [1/sqrt(d_p/g)]."""

FIGURE_KAPPAS = (2.7, 10.0, 20.0)
"""The spring constants of Fig. 1's insets."""
FIGURE_NOISES = (1e-8, 1e-7, 1e-6, 1e-5, 1e-4)
"""The noise magnitudes xi (per step of ``NOISE_STEP``) of Fig. 1's inset a."""
