"""The MD of the calibration scenes: LAMMPS runs that measure the continuum constants of
Eqs. 2-4 with the stick-slip MD's grains and contacts, each written as a run file.

Two scenes, each a deck template of ``lmp_inputs/`` read by :func:`render_deck`:

* :class:`StressCell` (``calibrate_stress.lmp.j2``, model ``"md-uniform-delta"``): the layer
  between two grain walls without gravity, the top wall held at a normal load P per unit
  length and pushed along x by a shear force delta P that follows a schedule of steps
  (up, then down). The steady rho of each step gives rho_*, delta_*, A (the fluid branch of
  Eq. 2 and its edges of bistability), the relaxation of rho after a step gives eps.
* :class:`SlidingScene` (``calibrate_sliding.lmp.j2``, model ``"md-sliding-V"``): the stick-slip
  system with the plate's x velocity prescribed at V0 (no spring), under gravity; its depth
  profiles give mu_f, q (Eq. 3) and D (the depth over which rho recovers).

Units are the paper's (:mod:`stickslip.orchestrate.parameters`): lengths d_p, masses m_p,
times sqrt(d_p/g), velocities sqrt(g d_p), forces and stresses per unit length m_p g/d_p.

Both start from a packing of :func:`stickslip.orchestrate.packing.ensure_packing` (the scene's
``md``, an :class:`~stickslip.orchestrate.parameters.MDParameters`, gives the grains, box,
contacts, time step, seed, the plate mass of the preparation and the sampling intervals; its
spring and run-length fields are not used) and run in this process in chunks of one contact
sample (``md.n_sample`` steps), with the same per-contact rho and v profiles as the stick-slip
runs (:mod:`stickslip.orchestrate.snapshot`, :mod:`stickslip.orchestrate.profiles`). LAMMPS
restores a restart file's contact history only into the first granular pair style of a
process, so a scene runs in a process of its own (a
:class:`~stickslip.orchestrate.jobs.SceneJob`, which :mod:`stickslip.campaigns.calibrate`
starts per run); its step 0 checks that the packing's
tangential forces came back.

**Restarting.** A calibration run writes its run file once, complete, at its end; it keeps
no checkpoints (the restart files of :mod:`stickslip.orchestrate.checkpoint` carry the
spring's offsets and the driver's motion, which these scenes lack). A run that was stopped
is run again from its packing (the cache keeps it): a run costs minutes (docs of
:mod:`stickslip.campaigns.calibrate`), and the campaign resumes by whole run files.

**Runaway** (the stress cell). A wall pushed above the largest stress ratio a dense flow
sustains accelerates without bound (measured: 200 grains under Lx = 20, P = 20, steps of 3
time units: steady flow up to delta = 0.5 at V ~ 2; at 0.6 the wall gained 1.7 in V over the
last half of the step, at 0.8 and 1 the whole layer rode as a plug on the bottom row at
V ~ 10-20). The rule, two tests, either of which marks the step as run away:

* at the end of a chunk the wall's speed |V| exceeds ``V_runaway = I_runaway H
  sqrt(P/rho_s)`` and has grown over the chunk. V_runaway is the speed of a uniform shear
  across the layer depth H at the inertial number I = (V/H) d_p/sqrt(P/rho_s) =
  ``I_runaway`` (default 0.5; rho_s = 4/pi, the grains' mass per area): dense steady flows
  of disks stay below I ~ 0.3 (GDR MiDi, Eur. Phys. J. E 14, 341 (2004); da Cruz et al.,
  Phys. Rev. E 72, 021309 (2005)), so a faster, still accelerating wall has left the dense
  regime. For the rest of the step the drive falls back to the last stress ratio that held
  (passed both tests), or the step's own if lower, 0 if none: the wall slows into that
  state's flow instead of gaining speed until its collisions outrun the time step (a wall
  still fast from a step before, but slowing, is not a runaway);
* over the step's steady part (its last ``steady_fraction``) the wall gained speed at a
  mean rate whose inertial term m_w dV/dt, the part of the applied stress that the grains
  do not take up, exceeds ``runaway_acceleration`` P (default 0.02): no steady flow within
  the step.

The step's index goes into ``runaway_steps``, the time its test fired into ``runaway_t``
(the step's end for the second test). The schedule goes on: the next step starts at its
planned time.
"""

from __future__ import annotations

import hashlib
import json
import math
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import jinja2
import numpy as np

from stickslip.core.atomic import write_text_atomic
from stickslip.core.grains import DepthBins
from stickslip.core.runformat import Profiles, Run, Series, write_run
from stickslip.core.validation import ParameterError, in_range, raise_problems
from stickslip.orchestrate.decks import TEMPLATES
from stickslip.orchestrate.engine import Engine, LammpsError
from stickslip.orchestrate.jobs import SceneJob, run_job
from stickslip.orchestrate.packing import Packing, ensure_packing, packing_key
from stickslip.orchestrate.parameters import (
    GRAIN_DISC_DENSITY,
    MAX_OVERLAP,
    WALL_DIAMETER,
    MDParameters,
)
from stickslip.orchestrate.profiles import ProfileAccumulator, ProfileRecord
from stickslip.orchestrate.shear import HISTORY_TOLERANCE
from stickslip.orchestrate.snapshot import take_snapshot
from stickslip.orchestrate.timing import RunTiming

STRESS_MODEL = "md-uniform-delta"
SLIDING_MODEL = "md-sliding-V"
TEMPLATE = {"stress": "calibrate_stress.lmp.j2", "sliding": "calibrate_sliding.lmp.j2"}
SERIES_COLUMNS = ("t", "x", "V", "sigma", "plate_height")
MIN_STEADY_PROFILES = 10
"""Profiles a steady part must hold: the fits' block means take 10 blocks
(``stickslip.analysis.calibration.N_BLOCKS``)."""
DENSE_FLOW_INERTIAL_NUMBER = 0.5  # default I_runaway (module docstring)
RUNAWAY_ACCELERATION = 0.02  # default runaway_acceleration (module docstring)

# the stress cell's default schedule: up through the solid's failure, then down in fine steps
# through the fluid branch and the fluid's freezing. In a first run with steps of 0.03 up to
# 0.46 the default layer held up to 0.34 and failed at 0.37, flowed densely (inertial number
# below 0.07) down from 0.34 and froze between 0.25 and 0.22, while above 0.4 the wall ran at
# V = 3-8 (inertial numbers 0.07-0.16, collisional flow, where rho rose again): so the steps
# stop at 0.40 and are 0.01 apart where the dense fluid branch and its edge lie
STEPS_UP = (0.1, 0.2, 0.25, 0.28, 0.3, 0.32, 0.34, 0.36, 0.38, 0.4)
STEPS_DOWN = (
    tuple(round(0.38 - 0.02 * k, 2) for k in range(3))
    + tuple(round(0.33 - 0.01 * k, 2) for k in range(12))
    + (0.2, 0.15)
)
DEFAULT_DELTAS = STEPS_UP + STEPS_DOWN


def _cell_md() -> MDParameters:
    """The stress cell's default packing and sampling: 400 grains under Lx = 30 (a layer
    ~13 d_p deep), a profile at every contact sample, every 0.04 (the relaxation after a
    step is resolved in time)."""
    return MDParameters(grains=400, Lx=30.0, sample_interval=0.04, profile_interval=0.04)


def _sliding_md() -> MDParameters:
    """The sliding scene's default packing: 600 grains under Lx = 30 (~20 d_p deep)."""
    return MDParameters(grains=600, Lx=30.0)


# ------------------------------------------------------------------ the scenes
@dataclass(frozen=True)
class StressCell:
    """The uniform-delta cell: a stress-controlled wall on a layer without gravity.

    Parameters
    ----------
    md : MDParameters
        The packing (grains, Lx, contacts, dt, seed, the plate mass m it is prepared under)
        and the sampling (``series_interval``, ``sample_interval``, ``profile_interval``,
        ``bin_width``). Default: 400 grains, Lx = 30, profiles every 0.04.
    deltas : tuple of float
        The applied stress ratios |sigma|/p of the steps, in order. Default: 0.1 up to 0.40
        and back down to 0.15 (:data:`DEFAULT_DELTAS`).
    step_time : float
        Length of each step, rounded up to whole profile intervals. Units: sqrt(d_p/g).
    P : float or None
        Normal load on the top wall per unit length. Units: m_p g/d_p. None: ``md.m``, so
        that p equals the stick-slip plate's surface stress.
    wall_mass : float or None
        The top wall's mass per unit length. Units: m_p/d_p. None: its disks at the grains'
        mass per area (4 each, diameter 2): a light wall reaches steady flow quickly and its
        acceleration term m_w dV/dt stays small beside delta P. Its disks may not be
        lighter than the lightest grain (the time step is set by the lightest pair).
    steady_fraction : float
        The last fraction of each step that the fits may average. Default 0.5.
    I_runaway : float
        Inertial number above which an accelerating wall runs away (module docstring).
        Default 0.5.
    runaway_acceleration : float
        The largest inertial term m_w dV/dt, over P, of a steady step's steady part (module
        docstring). Default 0.02.
    """

    md: MDParameters = field(default_factory=_cell_md)
    deltas: tuple[float, ...] = DEFAULT_DELTAS
    step_time: float = 15.0
    P: float | None = None
    wall_mass: float | None = None
    steady_fraction: float = 0.5
    I_runaway: float = DENSE_FLOW_INERTIAL_NUMBER
    runaway_acceleration: float = RUNAWAY_ACCELERATION

    kind = "stress"

    def __post_init__(self) -> None:
        object.__setattr__(self, "deltas", tuple(float(d) for d in self.deltas))
        raise_problems(self.problems())

    def problems(self) -> list[str | None]:
        """Every out-of-range parameter, one line each."""
        md = self.md
        found = [
            in_range("deltas (number of steps)", len(self.deltas), 1, 1000),
            *(in_range(f"deltas[{k}]", d, 0.0, 2.0) for k, d in enumerate(self.deltas)),
            in_range("step_time", self.step_time, 0.0, 1e5, low_open=True),
            in_range("steady_fraction", self.steady_fraction, 0.0, 1.0, low_open=True),
            in_range("I_runaway", self.I_runaway, 0.0, 10.0, low_open=True),
            in_range("runaway_acceleration", self.runaway_acceleration, 0.0, 1.0, low_open=True),
        ]
        if self.P is not None:
            bad = in_range("P", self.P, 0.0, MAX_OVERLAP * md.d_lo * md.kn, low_open=True)
            found.append(
                bad
                and f"{bad} (the contacts overlap by about P/kn, at most {MAX_OVERLAP:g} of "
                "the smallest grain diameter)"
            )
        if self.wall_mass is not None:
            bad = in_range("wall_mass", self.wall_mass, md.d_lo**2 * md.n_wall / md.Lx, 1e4)
            found.append(
                bad
                and f"{bad} (a wall disk no lighter than the lightest grain, "
                f"{md.d_lo**2:g} m_p: dt is set by that pair)"
            )
        if not any(found):
            found.append(_steady_profiles("step_time", self.step_steps, self.steady_fraction, md))
        return found

    @property
    def load(self) -> float:
        """The normal load P per unit length actually applied [m_p g/d_p]."""
        return self.md.m if self.P is None else self.P

    @property
    def wall_mass_value(self) -> float:
        """The top wall's mass per unit length m_w [m_p/d_p]."""
        if self.wall_mass is not None:
            return self.wall_mass
        return GRAIN_DISC_DENSITY * 0.25 * math.pi * WALL_DIAMETER**2 * self.md.n_wall / self.md.Lx

    @property
    def disk_mass(self) -> float:
        """Mass of one wall disk, m_w Lx/n_wall [m_p]."""
        return self.wall_mass_value * self.md.Lx / self.md.n_wall

    @property
    def step_steps(self) -> int:
        """Steps per stress step: ``step_time`` in whole profile intervals."""
        return _whole_profiles(self.step_time, self.md)

    @property
    def n_steps(self) -> int:
        """Steps of the whole schedule."""
        return self.step_steps * len(self.deltas)

    @property
    def schedule(self) -> list[list[float]]:
        """``[t_start, delta]`` of every step [sqrt(d_p/g), 1]."""
        span = self.step_steps * self.md.time_step
        return [[k * span, d] for k, d in enumerate(self.deltas)]

    def runaway_speed(self, layer_depth: float) -> float:
        """V_runaway = I_runaway H sqrt(P/rho_s) for a layer ``layer_depth`` H deep
        [sqrt(g d_p)] (module docstring)."""
        return self.I_runaway * layer_depth * math.sqrt(self.load / GRAIN_DISC_DENSITY)


@dataclass(frozen=True)
class SlidingScene:
    """Steady sliding under the plate at a prescribed speed, under gravity (p = m - y).

    Parameters
    ----------
    md : MDParameters
        The packing (grains, Lx, contacts, dt, seed, and ``m``, the plate mass per unit
        length [m_p/d_p], here the normal load at y = 0) and the sampling intervals.
        Default: 600 grains, Lx = 30, m = 20.
    V0 : float
        The plate's prescribed x velocity, in (0, 10]. Units: sqrt(g d_p).
    t_end : float
        Length of the run, rounded up to whole profile intervals. Units: sqrt(d_p/g).
    """

    md: MDParameters = field(default_factory=_sliding_md)
    V0: float = 0.3
    t_end: float = 40.0

    kind = "sliding"

    def __post_init__(self) -> None:
        raise_problems(self.problems())

    def problems(self) -> list[str | None]:
        """Every out-of-range parameter, one line each."""
        found = [
            in_range("V0", self.V0, 0.0, 10.0, low_open=True),
            in_range("t_end", self.t_end, 0.0, 1e6, low_open=True),
        ]
        if not any(found):
            found.append(_steady_profiles("t_end", self.n_steps, 0.5, self.md))
        return found

    @property
    def n_steps(self) -> int:
        """Steps of the run: ``t_end`` in whole profile intervals."""
        return _whole_profiles(self.t_end, self.md)


Scene = StressCell | SlidingScene


def _whole_profiles(duration: float, md: MDParameters) -> int:
    """Steps of ``duration`` rounded up to whole profile intervals (at least one)."""
    per_profile = md.n_sample * md.samples_per_profile
    return per_profile * max(1, math.ceil(duration / (per_profile * md.time_step) - 1e-9))


def _steady_profiles(name: str, steps: int, fraction: float, md: MDParameters) -> str | None:
    """Problem text unless ``fraction`` of ``steps`` holds MIN_STEADY_PROFILES profiles."""
    per_profile = md.n_sample * md.samples_per_profile
    held = math.floor(fraction * steps / per_profile)
    if held >= MIN_STEADY_PROFILES:
        return None
    value = steps * md.time_step
    needed = MIN_STEADY_PROFILES * per_profile * md.time_step / fraction
    return (
        f"{name} = {value:.4g} holds {held} profiles (every {per_profile * md.time_step:.4g}) in "
        f"its steady part, the fits need {MIN_STEADY_PROFILES}: valid range [{needed:.4g}, inf) "
        "for this profile_interval"
    )


def scene_to_json(scene: Scene) -> str:
    """The scene as JSON (its kind, its fields, ``md`` as MDParameters fields)."""
    return json.dumps({"kind": scene.kind, **asdict(scene)}, sort_keys=True)


def scene_from_json(text: str) -> Scene:
    """The scene of :func:`scene_to_json` (validated).

    Raises
    ------
    ParameterError
        Not a scene's JSON, an unknown kind or field, or parameters out of range.
    """
    try:
        data = json.loads(text)
        kind = data.pop("kind")
        md = MDParameters(**data.pop("md"))
    except ParameterError:
        raise
    except (ValueError, KeyError, TypeError, AttributeError) as err:
        raise ParameterError([f"scene: not a calibration scene's JSON ({err})"]) from None
    cls = {"stress": StressCell, "sliding": SlidingScene}.get(kind)
    if cls is None:
        raise ParameterError([f"scene kind = {kind!r} is not one of stress, sliding"])
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - names)
    raise_problems([f"scene: {kind} has no parameter {name!r}" for name in unknown])
    return cls(md=md, **data)


def scene_key(scene: Scene) -> str:
    """A short hash of what determines the scene's run: its parameters, its packing's key
    (the preparation template and LAMMPS version included) and its deck template's commands
    (comments and spacing left out, so that editing those keeps the runs)."""
    lines = (TEMPLATES / TEMPLATE[scene.kind]).read_text().splitlines()
    commands = [" ".join(ln.split("#", 1)[0].split()) for ln in lines]
    text = scene_to_json(scene) + packing_key(scene.md) + "\n".join(c for c in commands if c)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# ------------------------------------------------------------------ decks
def _deck_value(value: object) -> str:
    """A deck value: numbers with 10 significant digits, padded so the comments line up."""
    text = f"{value:.10g}" if isinstance(value, float) else str(value)
    return text.ljust(16)


def render_deck(scene: Scene, restart_path: str) -> str:
    """The scene's deck, reading the packing from ``restart_path``.

    Returns
    -------
    str
        A plain LAMMPS input (no template syntax left) that runs step 0; the orchestrator
        (:func:`run_stress_cell`, :func:`run_sliding`) runs the rest in chunks.
    """
    md = scene.md
    env = jinja2.Environment(
        loader=jinja2.FunctionLoader(lambda name: (TEMPLATES / name).read_text()),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        autoescape=False,
    )
    env.filters["g"] = _deck_value
    values = {
        "restart_path": restart_path,
        "Lx": md.Lx,
        "dt": md.time_step,
        "d_hi": md.d_hi,
        "kn": md.kn,
        "kt": md.kt,
        "gamma_n": md.gamma_n,
        "gamma_t": md.gamma_t,
        "mu": md.mu,
        "n_series": md.n_series,
        "n_sample": md.n_sample,
        "series_interval": md.n_series * md.time_step,
        "sample_interval": md.n_sample * md.time_step,
        "series_window": md.n_sample // md.n_series + 1,
        "n_steps": scene.n_steps,
    }
    if isinstance(scene, StressCell):
        values.update(
            n_wall=md.n_wall,
            P=scene.load,
            m_disk=scene.disk_mass,
            delta_start=scene.deltas[0],
            step_steps=scene.step_steps,
            step_time=scene.step_steps * md.time_step,
            schedule_text=", ".join(f"({t:g}, {d:g})" for t, d in scene.schedule),
        )
    else:
        values.update(V0=scene.V0, t_end=scene.n_steps * md.time_step)
    return env.get_template(TEMPLATE[scene.kind]).render(**values)


# ------------------------------------------------------------------ running
class _Sampler:
    """The series and profiles of a scene, gathered chunk by chunk from a running deck."""

    def __init__(self, eng: Engine, md: MDParameters, bins: DepthBins):
        self.eng, self.md, self.bins = eng, md, bins
        self.acc = ProfileAccumulator(bins)
        self.rows: list[np.ndarray] = []
        self.record = ProfileRecord(bins)
        self.done = eng.step
        self.timing = RunTiming()

    def chunk(self) -> None:
        """Run one contact sample's steps; keep its series rows, its snapshot and, when an
        interval is full, a profile."""
        md = self.md
        setup = "no" if self.timing.steps_run else "yes"
        with self.timing.chunk(md.n_sample):
            self.eng.command(f"run {md.n_sample} pre {setup} post no")
        self.done += md.n_sample
        # fix vector keeps one chunk's rows and the row before, oldest first (as shear.py)
        window = self.eng.fix_array("series", md.n_sample // md.n_series + 1, len(SERIES_COLUMNS))
        last = self.rows[-1][-1, 0] if self.rows else -np.inf
        new = window[window[:, 0] > last + 0.5 * md.time_step]
        expected = md.n_sample // md.n_series + (0 if self.rows else 1)
        if len(new) != expected:
            raise RuntimeError(
                f"fix vector gave {len(new)} new series rows, expected {expected}: LAMMPS's fix "
                "vector behaves differently than this module assumes"
            )
        self.rows.append(new)
        t = self.done * md.time_step
        self.acc.add_snapshot(take_snapshot(self.eng, t), md.mu)
        if len(self.acc.times) == md.samples_per_profile:
            self.record.close(self.acc.counts, self.acc.times)
            self.acc.reset()

    @property
    def V(self) -> float:
        """The wall's or plate's x velocity at the last series row (0 before the first
        chunk) [sqrt(g d_p)]."""
        return float(self.rows[-1][-1, 2]) if self.rows else 0.0

    def series(self) -> Series:
        data = np.concatenate(self.rows)
        col = dict(zip(SERIES_COLUMNS, data.T, strict=True))
        zero = np.zeros(len(data))
        return Series(
            t=col["t"],
            x=col["x"],
            V=col["V"],
            sigma=col["sigma"],
            F=zero,
            Delta=zero.copy(),
            extra={"plate_height": col["plate_height"]},
        )

    def profiles(self) -> Profiles:
        return self.record.profiles()


def _start(eng: Engine, scene: Scene, packing: Packing, folder: str) -> tuple[str, float]:
    """Render and run the deck's step 0; check the contact history. Returns the deck and the
    restored fraction of the packing's tangential contact force."""
    deck = render_deck(scene, str(packing.restart))
    path = Path(folder) / "in.calibrate"
    path.write_text(deck)
    eng.file(path)
    written = packing.summary["ft_sum"]
    restored = eng.global_scalar("ft_sum")
    fraction = restored / written if written > 0 else 1.0
    if abs(fraction - 1.0) > HISTORY_TOLERANCE:
        raise LammpsError(
            f"the contacts' tangential forces sum to {restored:.6g} after reading the packing "
            f"{packing.folder}, {written:.6g} when it was written: LAMMPS did not restore the "
            "contact history (it does so only into the first granular pair style of a "
            "process: run one calibration scene per process, as a SceneJob does)",
            "read_restart",
        )
    return deck, fraction


def _parameters(scene: Scene, layer_depth: float) -> dict:
    """The run file's parameters: the packing's and the sampling's (the contact model with
    its derived kt, gamma_t, dt, t_c), the scene's, and the derived step counts."""
    md = scene.md
    return {
        **md.packing_key(),
        **md.contact_and_sampling(),
        "series_interval": md.series_interval,
        "sample_interval": md.sample_interval,
        "profile_interval": md.profile_interval,
        "bin_width": md.bin_width,
        "n_steps": scene.n_steps,
        "t_end": scene.n_steps * md.time_step,
        "layer_depth": layer_depth,
    }


def _attrs(scene: Scene, packing: Packing, eng: Engine, deck: str, restored: float) -> dict:
    return {
        "deck": deck,
        "scene_json": scene_to_json(scene),
        "packing_key": packing.key,
        "packing_prepared_now": packing.prepared_now,
        "lammps_version": eng.version,
        "contact_history_restored": restored,
        "grains": scene.md.grains,
        "layer_depth": packing.layer_depth,
    }


def _run(model: str, parameters: dict, sampler, attrs: dict, seed: int, start: float) -> Run:
    """The complete run a calibration scene's sampler holds."""
    return Run(
        model=model,
        parameters=parameters,
        series=sampler.series(),
        profiles=sampler.profiles(),
        seed=seed,
        wall_time_s=time.perf_counter() - start,
        complete=True,
        attrs=attrs,
    )


def _bins(md: MDParameters, packing: Packing) -> DepthBins:
    return DepthBins(md.bin_width, max(1, math.ceil(packing.layer_depth / md.bin_width)))


def run_stress_cell(
    scene: StressCell,
    packing: Packing,
    *,
    progress: Callable[[float, float], None] | None = None,
    log: str | Path | None = None,
) -> Run:
    """Run the stress cell's schedule on ``packing`` and return the run (model
    ``"md-uniform-delta"``).

    Series per unit length: t, x and V (the top wall's position from its start and its x
    velocity), sigma (the grains' x force on the wall, negative resisting), F = Delta = 0
    (no spring), ``plate_height`` (the wall's centre of mass). Profiles of rho and v per
    depth bin below the wall. Parameters: those of the packing and the sampling, ``m`` (the
    plate mass of the preparation), ``p`` (the normal load P), ``wall_mass``,
    ``delta_schedule`` (``[t_start, delta]`` per step), ``steady_fraction``,
    ``runaway_steps``, ``runaway_t``, ``V_runaway`` (module docstring).

    Parameters
    ----------
    scene : StressCell
        The cell.
    packing : Packing
        Its packing (:func:`stickslip.orchestrate.packing.ensure_packing` of ``scene.md``).
    progress : callable or None
        ``progress(t, t_end)`` after each chunk.
    log : path or None
        LAMMPS log file.
    """
    start = time.perf_counter()
    md = scene.md
    t_end = scene.n_steps * md.time_step
    V_runaway = scene.runaway_speed(packing.layer_depth)
    runaway_steps: list[int] = []
    runaway_t: list[float] = []
    with tempfile.TemporaryDirectory(prefix="stickslip-cal-") as tmp, Engine(log=log) as eng:
        deck, restored = _start(eng, scene, packing, tmp)
        natoms = eng.lmp.get_natoms()
        sampler = _Sampler(eng, md, _bins(md, packing))
        holding = 0.0  # the last stress ratio that held (module docstring)
        for k, delta in enumerate(scene.deltas):
            eng.command(f"variable delta equal {delta!r}")
            t_start, ran_away = sampler.done * md.time_step, False
            t_steady = t_start + (1.0 - scene.steady_fraction) * scene.step_steps * md.time_step
            V_steady = None  # (t, V) where the steady part begins
            for _ in range(scene.step_steps // md.n_sample):
                t = sampler.done * md.time_step
                if V_steady is None and t >= t_steady - 0.5 * md.time_step:
                    V_steady = (t, sampler.V)
                before = abs(sampler.V)
                sampler.chunk()
                t = sampler.done * md.time_step
                if not ran_away and abs(sampler.V) > V_runaway and abs(sampler.V) > before:
                    ran_away = True
                    runaway_steps.append(k)
                    runaway_t.append(t)
                    eng.command(f"variable delta equal {min(holding, delta)!r}")
                if progress is not None:
                    progress(t, t_end)
            gain = scene.wall_mass_value * (abs(sampler.V) - abs(V_steady[1])) / (t - V_steady[0])
            if not ran_away and gain > scene.runaway_acceleration * scene.load:
                ran_away = True
                runaway_steps.append(k)
                runaway_t.append(t)
            if not ran_away:
                holding = delta
        if eng.lmp.get_natoms() != natoms:
            raise LammpsError(f"{natoms - eng.lmp.get_natoms()} atoms lost", "run")
        parameters = _parameters(scene, packing.layer_depth)
        parameters.update(
            m=md.m,
            p=scene.load,
            wall_mass=scene.wall_mass_value,
            wall_disk_mass=scene.disk_mass,
            deltas=list(scene.deltas),
            delta_schedule=scene.schedule,
            step_time=scene.step_steps * md.time_step,
            step_steps=scene.step_steps,
            steady_fraction=scene.steady_fraction,
            I_runaway=scene.I_runaway,
            V_runaway=V_runaway,
            runaway_acceleration=scene.runaway_acceleration,
            runaway_steps=runaway_steps,
            runaway_t=runaway_t,
        )
        attrs = _attrs(scene, packing, eng, deck, restored) | sampler.timing.attrs()
        return _run(STRESS_MODEL, parameters, sampler, attrs, md.seed, start)


def run_sliding(
    scene: SlidingScene,
    packing: Packing,
    *,
    progress: Callable[[float, float], None] | None = None,
    log: str | Path | None = None,
) -> Run:
    """Slide the plate at V0 over ``packing`` for ``t_end`` and return the run (model
    ``"md-sliding-V"``).

    Series per unit length: t, x (V0 t), V (V0 to round-off), sigma (the grains' x force on
    the plate, negative resisting), F = Delta = 0, ``plate_height``. Profiles of rho and v
    per depth bin below the plate. Parameters: those of the packing (``m``, the plate mass
    per length, the normal load at y = 0) and the sampling, and ``V0``.

    Parameters
    ----------
    scene : SlidingScene
        The run.
    packing : Packing
        Its packing (:func:`stickslip.orchestrate.packing.ensure_packing` of ``scene.md``).
    progress : callable or None
        ``progress(t, t_end)`` after each chunk.
    log : path or None
        LAMMPS log file.
    """
    start = time.perf_counter()
    md = scene.md
    t_end = scene.n_steps * md.time_step
    with tempfile.TemporaryDirectory(prefix="stickslip-cal-") as tmp, Engine(log=log) as eng:
        deck, restored = _start(eng, scene, packing, tmp)
        sampler = _Sampler(eng, md, _bins(md, packing))
        while sampler.done < scene.n_steps:
            sampler.chunk()
            if progress is not None:
                progress(sampler.done * md.time_step, t_end)
        parameters = _parameters(scene, packing.layer_depth)
        parameters.update(m=md.m, V0=scene.V0)
        attrs = _attrs(scene, packing, eng, deck, restored) | sampler.timing.attrs()
        return _run(SLIDING_MODEL, parameters, sampler, attrs, md.seed, start)


def run_scene_to_file(
    scene: Scene,
    out: str | Path,
    cache: Path | None = None,
    *,
    progress: Callable[[float, float], None] | None = None,
    say: Callable[[str], None] = lambda text: None,
    log: str | Path | None = None,
) -> Run:
    """Prepare (or reuse) the scene's packing, run the scene, write ``out`` atomically.

    The only granular run of this process (module docstring). ``say`` gets a line before a
    packing is prepared.
    """
    packing = ensure_packing(scene.md, cache, announce=say)
    runner = run_stress_cell if isinstance(scene, StressCell) else run_sliding
    run = runner(scene, packing, progress=progress, log=log)
    write_run(out, run)
    return run


def run_in_process(scene: Scene, out: str | Path, cache: str | None = None) -> float:
    """Run ``scene`` into ``out`` in a process of its own (a :class:`~stickslip.orchestrate.
    jobs.SceneJob`; the scene's JSON is also written beside the run file as
    ``OUT.scene.json``); returns the wall time [s].

    Raises
    ------
    RuntimeError
        If the process fails (:class:`~stickslip.orchestrate.jobs.JobFailed`); the message
        holds the end of its standard error.
    """
    out = Path(out)
    text = scene_to_json(scene)
    write_text_atomic(out.with_suffix(".scene.json"), text)
    start = time.perf_counter()
    run_job(SceneJob(text, str(out), cache), f"calibration scene {scene.kind} into {out}")
    return time.perf_counter() - start
