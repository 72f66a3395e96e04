"""The parameters of an MD run, as one validated object, and the numbers derived from them.

Units are the paper's: lengths d_p (mean grain diameter), masses m_p (mass of a grain of
diameter d_p), times sqrt(d_p/g), so g = 1; stresses and forces per unit plate length are in
m_p g/d_p. Per-length plate quantities follow Eq. 1: m = M/Lx, kappa = K/Lx.

Contact defaults (``pair gran/hooke/history``) are those of Silbert et al., Phys. Rev. E 64,
051302 (2001), the calibration the paper's MD work (its Ref. [7], Volfson et al. 2003) builds
on: kn = 2e5 m_p g/d_p, kt = 2/7 kn, gamma_n = 50 sqrt(g/d_p), mu = 0.5. The tangential
damping default gamma_t = gamma_n/2 is LAMMPS's (its ``NULL`` value), not a number of those
papers. The time step is the binary collision time t_c of the lightest pair of grains divided
by ``dt_factor`` = 50 (Silbert et al. use dt = 1e-4 with t_c ~ 5e-3 for unit grains, i.e.
t_c/50); a dt above t_c/25 is refused, the bound on the energy error that
``studies/md_energy_drift.py`` measures (docs/md.md, "Energy conservation and the time-step
bound"). The same resolution is asked of the plate on its spring: a period 2 pi sqrt(m/kappa)
of at least 2 x 25 steps.

These rules keep the preparation (:mod:`stickslip.orchestrate.packing`) from failing after it
has started; each was found by the search of ``tests/orchestrate/test_md_extremes.py``, and
the measurements behind them are in docs/md.md ("What the preparation's limits rest on"):

* the plate mass m is at most 400 (heavier plates did not settle);
* the contacts must hold the load: the bottom row carries the plate and the layer, m plus
  the grains' weight per length W, so its contacts overlap by about (m + W)/kn, which must
  be at most 5 % of the smallest grain diameter (deeper overlaps pressed grains through the
  bottom row or kept the plate from settling);
* the plate must settle within the checks allowed, settle_chunk x settle_chunks, against the
  estimate 20 + 250 (m/200)^0.8 (kn/2e4)^-0.27 of the time it takes, taken 6 times below
  mu = 0.001 (frictionless grains in a thin layer keep sliding after the plate stopped);
  undamped contacts (gamma_n = 0) are outside the estimate, and with neither damping nor
  friction (gamma_n = mu = 0) nothing dissipates and the grains never settle: refused.

A friction coefficient between 0 and 1e-12 is refused too: LAMMPS caps a contact's tangential
force at mu |F_n| by rescaling its stored tangential displacement, which at such mu is
round-off, so the restart file does not give back the tangential forces.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
from dataclasses import asdict, dataclass, field, fields

from stickslip.core.grains import WALL_DIAMETER
from stickslip.core.paper import PLATE_MASS, PULLING_SPEED, SPRING_CONSTANT
from stickslip.core.validation import in_range, positive, raise_problems

GRAIN_DISC_DENSITY = 4.0 / math.pi  # mass per area giving a unit-diameter disk unit mass
DT_LIMIT_FACTOR = 25.0  # dt above t_c / DT_LIMIT_FACTOR is refused (energy bound, docs/md.md)
SETTLED_FRACTION = 0.8  # area fraction of a settled layer (measured, docs/md.md)
MIN_LAYER_DEPTH = 2.0  # a thinner layer leaves the plate on the bottom row [d_p]
T_END_MAX = 1e6  # longest run [sqrt(d_p/g)]
PLATE_MASS_MAX = 400.0  # heavier plates did not settle (m = 800, mu = 5; module docstring)
MAX_OVERLAP = 0.05  # largest static overlap of the bottom row, (m + W)/kn, over d_lo
# the plate's settling time, 20 + 250 (m/200)^0.8 (kn/2e4)^-0.27 (module docstring)
SETTLE_BASE, SETTLE_SCALE, SETTLE_M_EXP, SETTLE_KN_EXP = 20.0, 250.0, 0.8, -0.27
MU_MIN = 1e-12  # smallest friction coefficient above 0 (docstring: round-off in the history)
FRICTIONLESS_SETTLING = 6.0  # at mu = 0 the layer settled up to 5.2 times slower (docstring)
FRICTIONLESS_MU = 1e-3  # below this mu the layer counts as frictionless (measured at 0, 1e-3)
# numbers derived from the parameters that the decks are written with
DECK_NUMBERS = ("dt", "kt", "gamma_t", "M", "K", "Delta0", "d_lo", "d_hi")


def collision_time(kn: float, gamma_n: float, m_eff: float) -> float:
    """Duration of a binary collision of the damped Hookean contact.

    The overlap delta obeys ``delta'' + gamma_n delta' + (kn/m_eff) delta = 0`` (LAMMPS's
    ``gran/hooke`` damping force is ``m_eff gamma_n v_n``), so a collision lasts half a
    period of the damped oscillation, ``t_c = pi / sqrt(kn/m_eff - gamma_n^2/4)``.

    Parameters
    ----------
    kn : float
        Normal stiffness. Units: m_p g/d_p.
    gamma_n : float
        Normal damping rate. Units: sqrt(g/d_p).
    m_eff : float
        Reduced mass m1 m2/(m1 + m2) of the pair. Units: m_p.

    Returns
    -------
    float
        t_c in sqrt(d_p/g); ``inf`` if the contact is overdamped (no rebound).
    """
    omega_sq = kn / m_eff - 0.25 * gamma_n**2
    if omega_sq <= 0:
        return math.inf
    return math.pi / math.sqrt(omega_sq)


def _help(text: str) -> dict:
    """A field's metadata: its help text (with units), which makes it a setting users give
    (:func:`settable_fields`: the command line's options are made from these)."""
    return {"help": text}


BOX_LENGTH = 100.0
"""The default box length Lx [d_p], periodic in x: with the default 3000 grains, the
paper's size (a layer about 30 grains deep)."""


@dataclass(frozen=True)
class MDParameters:
    """Everything that defines one MD run of the spring-pulled plate (validated on creation).

    Parameters
    ----------
    V0 : float
        Pulling speed of the spring's far end. Units: sqrt(g d_p). Default 0.01.
    m : float
        Plate mass per unit length, M/Lx. Units: m_p/d_p. Default 20 (the paper); at most
        400, and only as heavy as the contacts hold and the settling checks allow (module
        docstring).
    kappa : float
        Spring stiffness per unit length, K/Lx. Units: m_p g/d_p^2. Default 2.7 (the paper).
    preload : float
        Spring force at t = 0 as a fraction of the plate weight (0: unloaded). Default 0.
    grains : int
        Number of grains. Default 3000 (the paper's largest system).
    Lx : float
        Box length, periodic in x. Units: d_p. Default 100 (the paper).
    polydispersity : float
        Grain diameters are uniform in [1 - w, 1 + w]. Default 0.2.
    kn, gamma_n, mu : float
        Normal stiffness [m_p g/d_p], normal damping [sqrt(g/d_p)], friction coefficient.
    kt_ratio, gamma_t_ratio : float
        kt = kt_ratio kn (default 2/7), gamma_t = gamma_t_ratio gamma_n (default 1/2).
    dt : float or None
        Time step [sqrt(d_p/g)]; None: t_c/``dt_factor``. At most t_c/25 (the energy bound).
    dt_factor : float
        Default time step t_c/dt_factor, in [25, 1e4]. Default 50.
    t_end : float
        Length of the sheared run. Units: sqrt(d_p/g).
    seed : int
        Seed of the pouring (the packing) in [1, 2^31 - 2].
    V_tr : float
        Slip threshold the analysis uses [sqrt(g d_p)]. Default 0.02, from MD runs here
        (docs/md.md): at rest the plate's velocity noise stays below 1e-4; while the spring
        loads at V0 = 0.01 the plate creeps in small precursor events of up to 0.016; slips
        reach 0.1 and more. So 0.02 counts slips and not creep (the continuum models' 1e-3
        would count each creep event as a slip).
    V_tr_off : float
        The analysis's end-of-slip threshold [sqrt(g d_p)], <= V_tr. Default 0.005: a slip
        that slows and re-accelerates (aftershocks at V ~ 0.04 were seen) stays one slip.
    series_interval, sample_interval, profile_interval : float
        Time between series samples, contact/velocity samples, and stored profiles (each a
        whole number of the one before). Units: sqrt(d_p/g).
    bin_width : float
        Height of the profile bins. Units: d_p.
    dump_interval : float
        Write the atoms (id, type, mass, radius, position, velocity) to a LAMMPS ``dump
        custom`` trajectory every this much time, rounded to a whole number of contact
        samples (on the steps where the profiles are sampled; read by
        :mod:`stickslip.analysis.trajectory`). Units: sqrt(d_p/g). Default 0: none.
    pour_fraction : float
        Area fraction of the cloud of poured grains (preparation).
    ke_tol : float
        Settled when the kinetic energy per grain falls below this [m_p g d_p].
    settle_chunk, settle_chunks : float, int
        Time between settling checks [sqrt(d_p/g)], and the most checks per stage; their
        product must exceed the plate's estimated settling time (:attr:`plate_settling_time`).
    Delta_start : float or None
        Spring deflection at t = 0 carried over from another run's final state
        (``stickslip md --from-state``) [d_p]; None: set by ``preload``, which must then be 0.
    """

    V0: float = field(default=PULLING_SPEED, metadata=_help("pulling speed [sqrt(g d_p)]"))
    m: float = field(
        default=PLATE_MASS, metadata=_help("plate mass per unit length M/Lx [m_p/d_p]")
    )
    kappa: float = field(
        default=SPRING_CONSTANT,
        metadata=_help("spring stiffness per unit length K/Lx [m_p g/d_p^2]"),
    )
    preload: float = field(
        default=0.0, metadata=_help("initial spring force, fraction of the plate weight")
    )
    grains: int = field(default=3000, metadata=_help("number of grains"))
    Lx: float = field(default=BOX_LENGTH, metadata=_help("box length, periodic in x [d_p]"))
    polydispersity: float = field(default=0.2, metadata=_help("diameters uniform in [1-w, 1+w]"))
    kn: float = field(default=2.0e5, metadata=_help("normal contact stiffness [m_p g/d_p]"))
    kt_ratio: float = field(default=2.0 / 7.0, metadata=_help("kt/kn"))
    gamma_n: float = field(default=50.0, metadata=_help("normal damping [sqrt(g/d_p)]"))
    gamma_t_ratio: float = field(default=0.5, metadata=_help("gamma_t/gamma_n"))
    mu: float = field(default=0.5, metadata=_help("Coulomb friction coefficient"))
    dt: float | None = field(
        default=None,
        metadata=_help("time step [sqrt(d_p/g)]; above t_c/25 (the energy bound) refused"),
    )
    dt_factor: float = field(
        default=50.0, metadata=_help("default time step t_c/dt-factor, dt-factor >= 25")
    )
    t_end: float = field(default=100.0, metadata=_help("length of the sheared run [sqrt(d_p/g)]"))
    seed: int = field(default=1, metadata=_help("seed of the pouring"))
    V_tr: float = field(
        default=0.02, metadata=_help("slip threshold stored for the analysis [sqrt(g d_p)]")
    )
    V_tr_off: float = field(
        default=0.005, metadata=_help("end-of-slip threshold stored for the analysis")
    )
    series_interval: float = field(default=0.01, metadata=_help("time between series samples"))
    sample_interval: float = field(default=0.08, metadata=_help("time between contact samples"))
    profile_interval: float = field(default=0.4, metadata=_help("time between stored profiles"))
    bin_width: float = field(default=1.0, metadata=_help("profile bin height [d_p]"))
    dump_interval: float = field(
        default=0.0,
        metadata=_help(
            "write the atoms to a LAMMPS dump trajectory every this much time, a whole number "
            "of sample intervals (md: RUN.lammpsdump beside --out; deck: "
            "trajectory.lammpsdump; read with stickslip analyze RUN.h5 --trajectory); 0: none"
        ),
    )
    pour_fraction: float = field(default=0.2, metadata=_help("area fraction of the poured cloud"))
    ke_tol: float = field(
        default=1.0e-6, metadata=_help("settled below this kinetic energy per grain [m_p g d_p]")
    )
    settle_chunk: float = field(default=2.0, metadata=_help("time between settling checks"))
    settle_chunks: int = field(default=100, metadata=_help("most settling checks per stage"))
    Delta_start: float | None = None

    def __post_init__(self) -> None:
        raise_problems(self.problems())

    # ------------------------------------------------------------ validation
    def problems(self) -> list[str]:
        """Every out-of-range parameter, one line each (empty list: all valid)."""
        found = [_subnormal(name, value) for name, value in asdict(self).items()]
        found = [p for p in found if p] + self._range_problems()
        if not found:  # the numbers the decks are written with, derived from these
            derived = self.run_parameters()
            found = [_subnormal(name, derived[name], derived=True) for name in DECK_NUMBERS]
        return [p for p in found if p]

    def _range_problems(self) -> list[str]:
        """The parameters outside their ranges, and combinations that cannot run."""
        contact_inputs = [
            in_range("polydispersity", self.polydispersity, 0.0, 0.5, high_open=True),
            in_range("kn", self.kn, 0.0, 1e9, low_open=True),
            in_range("gamma_n", self.gamma_n, 0.0, 1e6),
        ]
        intervals = [
            positive("series_interval", self.series_interval),
            positive("sample_interval", self.sample_interval),
            positive("profile_interval", self.profile_interval),
        ]
        plate_inputs = [
            in_range("m", self.m, 0.0, PLATE_MASS_MAX, low_open=True),
            in_range("kappa", self.kappa, 0.0, 1e6, low_open=True),
            in_range("Lx", self.Lx, 5 * WALL_DIAMETER, 1e4),
            in_range("dt_factor", self.dt_factor, DT_LIMIT_FACTOR, 1e4),
        ]
        found = (
            contact_inputs
            + intervals
            + plate_inputs
            + [
                in_range("V0", self.V0, 0.0, 10.0),
                in_range("preload", self.preload, 0.0, 1.0),
                _integer("grains", self.grains, 10, 100_000),
                in_range("kt_ratio", self.kt_ratio, 0.0, 1.0),
                in_range("gamma_t_ratio", self.gamma_t_ratio, 0.0, 1.0),
                in_range("mu", self.mu, 0.0, 10.0),
                _tiny_friction(self.mu),
                in_range("t_end", self.t_end, 0.0, T_END_MAX, low_open=True),
                _integer("seed", self.seed, 1, 2**31 - 2),
                positive("V_tr", self.V_tr),
                in_range("V_tr_off", self.V_tr_off, 0.0, self.V_tr, low_open=True),
                in_range("bin_width", self.bin_width, 0.1, 10.0),
                in_range("dump_interval", self.dump_interval, 0.0, T_END_MAX),
                in_range("pour_fraction", self.pour_fraction, 0.0, 0.4, low_open=True),
                positive("ke_tol", self.ke_tol),
                positive("settle_chunk", self.settle_chunk),
                _integer("settle_chunks", self.settle_chunks, 1, 100_000),
            ]
        )
        if self.Delta_start is not None:
            found.append(in_range("Delta_start", self.Delta_start, -1e6, 1e6))
            if self.preload != 0:
                found.append(
                    f"preload = {self.preload!r} with a carried-over deflection Delta_start = "
                    f"{self.Delta_start!r}; valid range [0, 0] (the state sets the spring)"
                )
        found += self._layer_problems()
        if any(contact_inputs) or any(plate_inputs):
            return [p for p in found if p]
        found += self._settling_problems()
        t_c = self.collision_time
        if math.isinf(t_c):
            critical = 2 * math.sqrt(self.kn / self.m_eff_min)
            found.append(
                f"gamma_n = {self.gamma_n!r} overdamps the lightest contact (kn = {self.kn:g}, "
                f"m_eff = {self.m_eff_min:g}); valid range [0, {critical:g})"
            )
            return [p for p in found if p]
        limit = t_c / DT_LIMIT_FACTOR
        if self.dt is not None and in_range("dt", self.dt, 0.0, limit, low_open=True):
            found.append(
                f"dt = {self.dt!r} is outside the valid range (0, {limit:.4g}]: a step above "
                f"t_c/{DT_LIMIT_FACTOR:g} is refused, the measured energy bound (t_c = "
                f"{t_c:.4g}, the collision time of the lightest pair)"
            )
        found.append(self._spring_problem())
        if any(intervals):
            return [p for p in found if p]
        if self.series_interval > self.sample_interval:
            found.append(
                f"series_interval = {self.series_interval!r} is above sample_interval = "
                f"{self.sample_interval!r}; valid range (0, {self.sample_interval!r}]"
            )
        if self.sample_interval > self.profile_interval:
            found.append(
                f"sample_interval = {self.sample_interval!r} is above profile_interval = "
                f"{self.profile_interval!r}; valid range (0, {self.profile_interval!r}]"
            )
        return [p for p in found if p]

    def _layer_problems(self) -> list[str | None]:
        """Too few grains to hold the plate off the bottom row."""
        if (
            _integer("grains", self.grains, 10, 100_000)
            or in_range("Lx", self.Lx, 5 * WALL_DIAMETER, 1e4)
            or in_range("polydispersity", self.polydispersity, 0.0, 0.5, high_open=True)
        ):
            return []
        if self.layer_depth_estimate >= MIN_LAYER_DEPTH:
            return []
        fewest = math.ceil(MIN_LAYER_DEPTH * self.Lx * SETTLED_FRACTION / self.grain_area)
        return [
            f"grains = {self.grains!r} make a layer about {self.layer_depth_estimate:.2g} d_p "
            f"deep over Lx = {self.Lx:g} (settled area fraction {SETTLED_FRACTION:g}); the "
            f"plate needs {MIN_LAYER_DEPTH:g} d_p of grains under it: valid range "
            f"[{fewest}, 100000] for this Lx"
        ]

    def _settling_problems(self) -> list[str | None]:
        """A layer that cannot settle: no dissipation, contacts too soft for the load, or a
        plate slower to settle than the checks allow (the module docstring's rules, measured
        in docs/md.md)."""
        found: list[str | None] = []
        if self.gamma_n == 0 and self.mu == 0:
            found.append(
                f"gamma_n = {self.gamma_n!r} with mu = {self.mu!r}: neither damping nor "
                "friction dissipates energy, so the grains never settle; valid range "
                "(0, 1e6] for gamma_n when mu = 0"
            )
        if self._layer_problems() or in_range("mu", self.mu, 0.0, 10.0):
            return found
        budget = [
            positive("settle_chunk", self.settle_chunk),
            _integer("settle_chunks", self.settle_chunks, 1, 100_000),
        ]
        load = self.m + self.layer_weight
        kn_min = load / (MAX_OVERLAP * self.d_lo)
        if self.kn < kn_min:
            found.append(
                f"kn = {self.kn!r} under the plate and the layer (m + W = {load:.4g} m_p g/d_p) "
                f"overlaps the bottom row's contacts by about {load / self.kn:.2g} d_p, over "
                f"{MAX_OVERLAP:g} of the smallest grain diameter {self.d_lo:g} (grains are "
                f"pressed through the floor from ~0.3 d_p); valid range [{kn_min:.4g}, 1e9] "
                "for this m and layer"
            )
        elif not any(budget):
            allowed = self.settle_chunk * self.settle_chunks
            needed = self.plate_settling_time
            if needed > allowed:
                found.append(self._settling_text(needed, allowed))
        return found

    def _settling_text(self, needed: float, allowed: float) -> str:
        """The problem of a plate that would not settle within ``allowed`` time units."""
        factor = FRICTIONLESS_SETTLING if self.mu < FRICTIONLESS_MU else 1.0
        room = (allowed / factor - SETTLE_BASE) / SETTLE_SCALE
        m_max = 200.0 * (room / (self.kn / 2e4) ** SETTLE_KN_EXP) ** (1 / SETTLE_M_EXP)
        valid = (
            f"valid range (0, {min(m_max, PLATE_MASS_MAX):.4g}] for this kn"
            if room > 0
            else "no m settles within that"
        )
        frictionless = f" and mu = {self.mu!r}" if self.mu < FRICTIONLESS_MU else ""
        return (
            f"m = {self.m!r} with kn = {self.kn:g}{frictionless}: the plate takes about "
            f"{needed:.3g} time units to settle on the layer (measured estimate, "
            f"stickslip.orchestrate.parameters), beyond settle_chunk x settle_chunks = "
            f"{allowed:g}; {valid}, or raise settle_chunks"
        )

    def _spring_problem(self) -> str | None:
        """The plate on its spring resolved by fewer than 2 DT_LIMIT_FACTOR steps a period."""
        period = 2 * math.pi * math.sqrt(self.m / self.kappa)
        steps = 2 * DT_LIMIT_FACTOR
        if period >= steps * self.time_step:
            return None
        kappa_max = self.m * (2 * math.pi / (steps * self.time_step)) ** 2
        return (
            f"kappa = {self.kappa!r} with m = {self.m!r} makes the plate-spring period "
            f"2 pi sqrt(m/kappa) = {period:.3g}, under {steps:g} steps of dt = "
            f"{self.time_step:.3g}; valid range (0, {kappa_max:.4g}] for this m and dt"
        )

    # ------------------------------------------------------------ grains and walls
    @property
    def d_lo(self) -> float:
        """Smallest grain diameter [d_p]."""
        return 1.0 - self.polydispersity

    @property
    def d_hi(self) -> float:
        """Largest grain diameter [d_p]."""
        return 1.0 + self.polydispersity

    @property
    def grain_area(self) -> float:
        """Mean area of a grain, pi <d^2>/4 with <d^2> = 1 + w^2/3 [d_p^2]."""
        return 0.25 * math.pi * (1.0 + self.polydispersity**2 / 3.0)

    @property
    def layer_depth_estimate(self) -> float:
        """Depth of the settled layer, grains x grain area / (Lx x SETTLED_FRACTION) [d_p]."""
        return self.grains * self.grain_area / (self.Lx * SETTLED_FRACTION)

    @property
    def layer_weight(self) -> float:
        """Weight of the grains per unit length, grains x <d^2> / Lx [m_p g/d_p] (a grain of
        diameter d has mass d^2)."""
        return self.grains * (1.0 + self.polydispersity**2 / 3.0) / self.Lx

    @property
    def plate_settling_time(self) -> float:
        """Estimated time the plate and the layer under it take to settle in the preparation
        [sqrt(d_p/g)]: 20 + 250 (m/200)^0.8 (kn/2e4)^-0.27, 6 times that below mu = 0.001
        (measured: docs/md.md, "What the preparation's limits rest on")."""
        core = SETTLE_SCALE * (self.m / 200.0) ** SETTLE_M_EXP * (self.kn / 2e4) ** SETTLE_KN_EXP
        return (SETTLE_BASE + core) * (FRICTIONLESS_SETTLING if self.mu < FRICTIONLESS_MU else 1.0)

    @property
    def m_eff_min(self) -> float:
        """The lightest contact's reduced mass [m_p]: two of the lightest grains, d_lo^2/2,
        or one of them against a plate disk (mass M/n_wall) if the plate is lighter still."""
        grain = self.d_lo**2
        plate_disk = self.M / self.n_wall
        return min(0.5 * grain, grain * plate_disk / (grain + plate_disk))

    @property
    def n_wall(self) -> int:
        """Disks per wall row (bottom, plate): as many of diameter ~2 as fill Lx."""
        return max(1, round(self.Lx / WALL_DIAMETER))

    @property
    def M(self) -> float:
        """Plate mass M = m Lx [m_p]."""
        return self.m * self.Lx

    @property
    def K(self) -> float:
        """Spring stiffness K = kappa Lx [m_p g/d_p]."""
        return self.kappa * self.Lx

    @property
    def Delta0(self) -> float:
        """Spring deflection at t = 0: ``Delta_start`` if carried over, else from the preload,
        kappa Delta0 = preload m g [d_p]."""
        if self.Delta_start is not None:
            return self.Delta_start
        return self.preload * self.m / self.kappa

    # ------------------------------------------------------------ contacts and time
    @property
    def kt(self) -> float:
        """Tangential stiffness [m_p g/d_p]."""
        return self.kt_ratio * self.kn

    @property
    def gamma_t(self) -> float:
        """Tangential damping [sqrt(g/d_p)]."""
        return self.gamma_t_ratio * self.gamma_n

    @property
    def collision_time(self) -> float:
        """t_c of two of the lightest grains [sqrt(d_p/g)] (see :func:`collision_time`)."""
        return collision_time(self.kn, self.gamma_n, self.m_eff_min)

    @property
    def time_step(self) -> float:
        """The time step used: ``dt`` if given, else t_c/dt_factor [sqrt(d_p/g)]."""
        return self.dt if self.dt is not None else self.collision_time / self.dt_factor

    @property
    def n_series(self) -> int:
        """Steps between series samples."""
        return max(1, round(self.series_interval / self.time_step))

    @property
    def n_sample(self) -> int:
        """Steps between contact samples: a whole number of series steps."""
        per_sample = round(self.sample_interval / (self.n_series * self.time_step))
        return self.n_series * max(1, per_sample)

    @property
    def samples_per_profile(self) -> int:
        """Contact samples averaged into one stored profile."""
        return max(1, round(self.profile_interval / (self.n_sample * self.time_step)))

    @property
    def dump_steps(self) -> int:
        """Steps between trajectory frames: ``dump_interval`` in whole contact samples (at
        least one), 0 for no trajectory."""
        if self.dump_interval == 0:
            return 0
        return self.n_sample * max(1, round(self.dump_interval / (self.n_sample * self.time_step)))

    @property
    def n_steps(self) -> int:
        """Steps of the sheared run: t_end rounded up to whole series intervals."""
        return self.n_series * math.ceil(self.t_end / (self.n_series * self.time_step) - 1e-9)

    # ------------------------------------------------------------ identity
    PACKING_FIELDS = (
        "grains",
        "Lx",
        "polydispersity",
        "m",
        "kn",
        "kt_ratio",
        "gamma_n",
        "gamma_t_ratio",
        "mu",
        "dt",
        "dt_factor",
        "seed",
        "pour_fraction",
        "ke_tol",
        "settle_chunk",
        "settle_chunks",
    )

    def packing_key(self) -> dict:
        """The parameters that determine the prepared packing (V0, kappa, t_end do not)."""
        return {name: getattr(self, name) for name in self.PACKING_FIELDS}

    def packing_hash(self, extra: str = "") -> str:
        """A short hash of :meth:`packing_key` (plus ``extra``, e.g. the deck template)."""
        text = json.dumps(self.packing_key(), sort_keys=True) + extra
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def contact_and_sampling(self) -> dict:
        """The derived numbers every MD run file records: the time step and collision time,
        the contact model's kt and gamma_t, the grain and wall sizes, and the sampling's
        step counts."""
        return {
            "dt": self.time_step,
            "collision_time": self.collision_time,
            "kt": self.kt,
            "gamma_t": self.gamma_t,
            "d_lo": self.d_lo,
            "d_hi": self.d_hi,
            "d_wall": WALL_DIAMETER,
            "n_wall": self.n_wall,
            "n_series": self.n_series,
            "n_sample": self.n_sample,
            "samples_per_profile": self.samples_per_profile,
        }

    def run_parameters(self) -> dict:
        """Every parameter and derived number, for the run file (``m``, ``kappa``, ``V0``,
        ``V_tr`` as ``analysis.slips`` reads them)."""
        return {
            **asdict(self),
            **self.contact_and_sampling(),
            "M": self.M,
            "K": self.K,
            "Delta0": self.Delta0,
            "n_steps": self.n_steps,
            "dump_steps": self.dump_steps,
        }


def _subnormal(name: str, value: object, derived: bool = False) -> str | None:
    """Problem text if ``value`` is a float too small to be a normal double (0 < |value| <
    2.2e-308): LAMMPS reads deck numbers with std::stod, which throws on them, and the
    process aborts (found by tests/orchestrate/test_md_extremes.py: V0 = 2.2e-311)."""
    if not isinstance(value, float) or value == 0 or not abs(value) < sys.float_info.min:
        return None
    what = " (derived from the parameters)" if derived else ""
    return (
        f"{name} = {value!r}{what} is a subnormal number, which LAMMPS cannot read; valid "
        f"range: 0 or a magnitude of at least {sys.float_info.min!r}"
    )


def _tiny_friction(mu: object) -> str | None:
    """Problem text if 0 < ``mu`` < MU_MIN, where the contact history is round-off."""
    if not isinstance(mu, float | int) or not 0 < mu < MU_MIN:
        return None
    return (
        f"mu = {mu!r}: a friction coefficient this small leaves the contacts' tangential "
        f"history to round-off, which the restart files do not give back; valid range: 0 "
        f"or [{MU_MIN:g}, 10]"
    )


def _integer(name: str, value: object, low: int, high: int) -> str | None:
    """Problem text unless ``value`` is an int in [low, high]."""
    if isinstance(value, bool) or not isinstance(value, int):
        return f"{name} = {value!r} is not an integer; valid range [{low}, {high}]"
    return in_range(name, value, low, high)


def settable_fields() -> list[tuple[str, type, str]]:
    """The :class:`MDParameters` fields a user sets, in order: (name, type, help text), the
    type int or float (None allowed where the default is None)."""
    found = []
    for f in fields(MDParameters):
        if "help" in f.metadata:
            kind = int if str(f.type).split("|")[0].strip() == "int" else float
            found.append((f.name, kind, f.metadata["help"]))
    return found
