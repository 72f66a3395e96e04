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
t_c/50); a dt above t_c/10 is refused.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass

from stickslip.validation import in_range, positive, raise_problems

WALL_DIAMETER = 2.0  # bottom and plate disks: twice the mean grain diameter (the paper) [d_p]
GRAIN_DISC_DENSITY = 4.0 / math.pi  # mass per area giving a unit-diameter disk unit mass
DT_LIMIT_FACTOR = 10.0  # dt above t_c / DT_LIMIT_FACTOR is refused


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


@dataclass(frozen=True)
class MDParameters:
    """Everything that defines one MD run of the spring-pulled plate (validated on creation).

    Parameters
    ----------
    V0 : float
        Pulling speed of the spring's far end. Units: sqrt(g d_p). Default 0.01.
    m : float
        Plate mass per unit length, M/Lx. Units: m_p/d_p. Default 20 (the paper).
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
        Time step [sqrt(d_p/g)]; None: t_c/``dt_factor``.
    dt_factor : float
        Default time step t_c/dt_factor. Default 50.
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
    pour_fraction : float
        Area fraction of the cloud of poured grains (preparation).
    ke_tol : float
        Settled when the kinetic energy per grain falls below this [m_p g d_p].
    settle_chunk, settle_chunks : float, int
        Time between settling checks [sqrt(d_p/g)], and the most checks per stage.
    """

    V0: float = 0.01
    m: float = 20.0
    kappa: float = 2.7
    preload: float = 0.0
    grains: int = 3000
    Lx: float = 100.0
    polydispersity: float = 0.2
    kn: float = 2.0e5
    kt_ratio: float = 2.0 / 7.0
    gamma_n: float = 50.0
    gamma_t_ratio: float = 0.5
    mu: float = 0.5
    dt: float | None = None
    dt_factor: float = 50.0
    t_end: float = 100.0
    seed: int = 1
    V_tr: float = 0.02
    V_tr_off: float = 0.005
    series_interval: float = 0.01
    sample_interval: float = 0.08
    profile_interval: float = 0.4
    bin_width: float = 1.0
    pour_fraction: float = 0.2
    ke_tol: float = 1.0e-6
    settle_chunk: float = 2.0
    settle_chunks: int = 100

    def __post_init__(self) -> None:
        raise_problems(self.problems())

    # ------------------------------------------------------------ validation
    def problems(self) -> list[str | None]:
        """Every out-of-range parameter, one line each (empty list: all valid)."""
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
        found = (
            contact_inputs
            + intervals
            + [
                in_range("V0", self.V0, 0.0, 10.0),
                in_range("m", self.m, 0.0, 1e6, low_open=True),
                in_range("kappa", self.kappa, 0.0, 1e6, low_open=True),
                in_range("preload", self.preload, 0.0, 1.0),
                _integer("grains", self.grains, 10, 100_000),
                in_range("Lx", self.Lx, 5 * WALL_DIAMETER, 1e4),
                in_range("kt_ratio", self.kt_ratio, 0.0, 1.0),
                in_range("gamma_t_ratio", self.gamma_t_ratio, 0.0, 1.0),
                in_range("mu", self.mu, 0.0, 10.0),
                in_range("dt_factor", self.dt_factor, DT_LIMIT_FACTOR, 1e4),
                positive("t_end", self.t_end),
                _integer("seed", self.seed, 1, 2**31 - 2),
                positive("V_tr", self.V_tr),
                in_range("V_tr_off", self.V_tr_off, 0.0, self.V_tr, low_open=True),
                in_range("bin_width", self.bin_width, 0.1, 10.0),
                in_range("pour_fraction", self.pour_fraction, 0.0, 0.4, low_open=True),
                positive("ke_tol", self.ke_tol),
                positive("settle_chunk", self.settle_chunk),
                _integer("settle_chunks", self.settle_chunks, 1, 100_000),
            ]
        )
        if any(contact_inputs):
            return [p for p in found if p]
        t_c = self.collision_time
        if math.isinf(t_c):
            critical = 2 * math.sqrt(self.kn / self.m_eff_min)
            found.append(
                f"gamma_n = {self.gamma_n!r} overdamps the lightest contact (kn = {self.kn:g}, "
                f"m_eff = {self.m_eff_min:g}); valid range [0, {critical:g})"
            )
        elif self.dt is not None:
            limit = t_c / DT_LIMIT_FACTOR
            if in_range("dt", self.dt, 0.0, limit, low_open=True):
                found.append(
                    f"dt = {self.dt!r} is outside the valid range (0, {limit:.4g}]: a step above "
                    f"t_c/10 is refused (t_c = {t_c:.4g}, the collision time of the lightest "
                    "grains)"
                )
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
    def m_eff_min(self) -> float:
        """Reduced mass of two of the lightest grains, (d_lo^2)/2 [m_p]."""
        return 0.5 * self.d_lo**2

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
        """Spring deflection at t = 0: kappa Delta0 = preload m g [d_p]."""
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

    def run_parameters(self) -> dict:
        """Every parameter and derived number, for the run file (``m``, ``kappa``, ``V0``,
        ``V_tr`` as ``analysis.slips`` reads them)."""
        out = asdict(self)
        out.update(
            dt=self.time_step,
            collision_time=self.collision_time,
            kt=self.kt,
            gamma_t=self.gamma_t,
            M=self.M,
            K=self.K,
            Delta0=self.Delta0,
            d_lo=self.d_lo,
            d_hi=self.d_hi,
            d_wall=WALL_DIAMETER,
            n_wall=self.n_wall,
            n_steps=self.n_steps,
            n_series=self.n_series,
            n_sample=self.n_sample,
            samples_per_profile=self.samples_per_profile,
        )
        return out


def _integer(name: str, value: object, low: int, high: int) -> str | None:
    """Problem text unless ``value`` is an int in [low, high]."""
    if isinstance(value, bool) or not isinstance(value, int):
        return f"{name} = {value!r} is not an integer; valid range [{low}, {high}]"
    return in_range(name, value, low, high)
