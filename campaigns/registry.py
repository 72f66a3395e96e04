"""Every model, described once: its name, its parameters, how it runs into a run file, what
it answers, and its options. The command line, sweeps, the trade table, scenes and figure
runs look models up here (:func:`get`, :func:`names`) instead of comparing names.

A model is a :class:`Model`; the last block of this module registers them. A new model is a
module of its own (under ``continuum/`` or ``orchestrate/``) and one :func:`register` call
here. Every in-process model runs as ``run(p, noise, settings, t_end=..., seed=...,
initial=..., progress=...)`` with ``p`` the :class:`ContinuumParameters` (the plate's m,
kappa, V0 and, for the continuum, the theory's constants) and ``settings`` the model's own
options (:meth:`Model.settings` fills their defaults); the MD runs the same way in a process
of its own and needs ``out``, the run file to write.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from stickslip.analysis.observables import GRAINS, SLIDING, STICK_SLIP
from stickslip.continuum import pde, reduced, roots, saddle_node, sliding
from stickslip.continuum.order_parameter import DEFAULT_DY
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.continuum.reduced_steps import DEFAULT_ORDER
from stickslip.continuum.stepping import StepControl
from stickslip.core.runformat import Run
from stickslip.core.validation import ParameterError
from stickslip.orchestrate.jobs import MDJob, run_job
from stickslip.orchestrate.parameters import MDParameters, settable_fields


@dataclass(frozen=True)
class Option:
    """One setting of a model: its name (``--name-with-dashes`` on the command line), type,
    default and help text (with units)."""

    name: str
    type: type
    default: object
    help: str

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")


@dataclass(frozen=True)
class Model:
    """A registered model.

    Attributes
    ----------
    name : str
        What runs of it are called (the run file's ``model``).
    summary : str
        One line: the model and its equations.
    parameters : type
        Its parameter class (:class:`ContinuumParameters`, :class:`MDParameters`).
    answers : frozenset of str
        What it can answer: :data:`STICK_SLIP`, :data:`SLIDING`, :data:`GRAINS`.
    run : callable or None
        ``run(p, noise, settings, *, t_end, seed=0, initial=None, progress=None, out=None)``
        -> :class:`Run`: a time run into the run format (None: the model has no time run).
    options : tuple of Option
        Its settings (resolution and model-specific constants).
    steady_state : callable or None
        ``steady_state(p, noise, settings)`` -> the steady-sliding state (``Delta``, ``V``
        and the model's own variables) without a time run, or None where there is none.
    sliding_start : str or None
        The model whose ``steady_state`` starts this one's down sweeps (None: from rest).
    noise_per_step : bool
        The noise is drawn per time step (the paper's xi per step then fixes the step).
    separate_process : bool
        Each run is a process of its own (LAMMPS: contact history), continued from its file:
        the MD, whose answers a scene asking for it takes (no trade table).
    sliding_threshold : callable or None
        ``sliding_threshold(p, settings)`` -> the V0 above which its steady sliding is
        linearly stable, without time runs (None: found from time runs, where needed).
    eq2_constants : bool
        Its constants are those of Eq. 2 (and Eqs. 3-4), so every calibration of them runs
        it as it is (the cross-check's columns).
    paper_model : bool
        One of the paper's own models (Eqs. 1-6, its footnote's variant): the cross-check
        runs it at the paper's constants too.
    """

    name: str
    summary: str
    parameters: type
    answers: frozenset[str]
    run: Callable[..., Run] | None = None
    options: tuple[Option, ...] = ()
    steady_state: Callable[[ContinuumParameters, Noise, dict], dict | None] | None = None
    sliding_start: str | None = None
    noise_per_step: bool = False
    separate_process: bool = False
    sliding_threshold: Callable[[ContinuumParameters, dict], float] | None = None
    eq2_constants: bool = False
    paper_model: bool = False
    option_names: frozenset[str] = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "option_names", frozenset(o.name for o in self.options))

    def settings(self, given: Mapping | None = None) -> dict:
        """Its settings: ``given`` (refused if unknown) over the defaults."""
        given = dict(given or {})
        unknown = sorted(set(given) - self.option_names)
        if unknown:
            valid = ", ".join(sorted(self.option_names)) or "none"
            raise ParameterError(
                [
                    f"{name} = {given[name]!r}: model {self.name!r} has no such setting (valid: "
                    f"{valid})"
                    for name in unknown
                ]
            )
        return {o.name: given.get(o.name, o.default) for o in self.options}


MODELS: dict[str, Model] = {}


def register(model: Model) -> Model:
    """Add ``model`` to the registry (its name must be new)."""
    if model.name in MODELS:
        raise ValueError(f"a model named {model.name!r} is registered already")
    MODELS[model.name] = model
    return model


def get(name: str) -> Model:
    """The model of that name (ParameterError naming the registered ones)."""
    if name not in MODELS:
        raise ParameterError([f"model = {name!r} is not one of {', '.join(MODELS)}"])
    return MODELS[name]


def names(answering: str | None = None, *, time_run: bool = False) -> tuple[str, ...]:
    """Registered names, those that answer ``answering`` (and have a time run) if given."""
    return tuple(
        name
        for name, m in MODELS.items()
        if (answering is None or answering in m.answers) and (not time_run or m.run)
    )


# ---------------------------------------------------------------- adapters
def _control(default: StepControl, settings: dict) -> StepControl:
    """Fixed steps of ``dt`` if set, else ``default`` with ``rtol`` if set."""
    if settings.get("dt") is not None:
        return StepControl(dt=settings["dt"])
    if settings.get("rtol") is not None:
        return dataclasses.replace(default, rtol=settings["rtol"])
    return default


def _in_process(solver: Callable[..., Run], default_control: StepControl) -> Callable[..., Run]:
    """A continuum solver ``solver(p, noise, *, t_end, control, seed, initial, progress,
    **settings)`` as a registered ``run``."""

    def run(p, noise, settings, *, t_end, seed=0, initial=None, progress=None, out=None):
        own = {k: v for k, v in settings.items() if k not in ("rtol", "dt")}
        control = _control(default_control, settings)
        return solver(
            p,
            noise,
            t_end=t_end,
            control=control,
            seed=seed,
            initial=initial,
            progress=progress,
            **own,
        )

    return run


def md_parameters(p: ContinuumParameters, settings: Mapping, t_end: float) -> MDParameters:
    """The MD run's parameters: ``settings`` (MDParameters fields; the cache and unset ones
    left out) with the plate's m, kappa, V0 and the run's ``t_end``."""
    fields = {k: v for k, v in settings.items() if v is not None and k != "cache"}
    return MDParameters(**{**fields, "V0": p.V0, "kappa": p.kappa, "m": p.m, "t_end": t_end})


def _run_md(p, noise, settings, *, t_end, seed=0, initial=None, progress=None, out=None) -> Run:
    """One MD run in a process of its own (an MD job), into ``out``: from the prepared
    packing, or (``initial = {"run_file": RUN}``) from another run's final state."""
    if out is None:
        raise ValueError("an MD run needs out, the run file to write")
    cache = str(settings["cache"]) if settings.get("cache") else None
    if initial is None:
        job = MDJob(str(out), dataclasses.asdict(md_parameters(p, settings, t_end)), cache=cache)
    else:  # the packing, plate, spring and the rest of the parameters: the run's before
        given = {"V0": p.V0, "t_end": t_end}
        job = MDJob(str(out), given, cache=cache, from_state=str(initial["run_file"]))
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    return run_job(job, f"V0 = {p.V0:g}")


def _md_options() -> tuple[Option, ...]:
    """MDParameters' settable fields but the plate's and the run length, and the cache."""
    defaults = MDParameters()
    plate = {"V0", "kappa", "m", "t_end"}
    found = [
        Option(attr, kind, getattr(defaults, attr), text)
        for attr, kind, text in settable_fields()
        if attr not in plate
    ]
    return (*found, Option("cache", str, None, "the packing cache folder"))


def _direct_sliding_state(
    solve: Callable[[ContinuumParameters, dict], sliding.SteadySliding],
) -> Callable[[ContinuumParameters, Noise, dict], dict | None]:
    """A ``steady_state`` hook from a direct steady-sliding solver ``solve(p, settings)``:
    the state where it finds one, None where it fails."""

    def state(p: ContinuumParameters, noise: Noise, settings: dict) -> dict | None:
        try:
            s = solve(p, settings)
        except sliding.SlidingSolveError:
            return None
        return {"rho": s.rho, "Delta": -s.sigma / p.kappa, "V": p.V0}

    return state


_sliding_state = _direct_sliding_state(lambda p, s: sliding.steady_sliding(p, s["dy"]))
"""The PDE's steady sliding from the direct solver."""


def _front_sliding_state(p: ContinuumParameters, noise: Noise, settings: dict) -> dict | None:
    """The reduced model's steady sliding (closed form)."""
    return reduced.ReducedFrontModel(p, noise.rate, settings["xi_c"]).sliding_state()


ROOTS_TERM = ("fluid_rho0", "fluid_slope", "freeze_edge", "yield_edge")
"""The settings of the roots variant's local term (:mod:`stickslip.continuum.roots`)."""


def _roots_term(settings: dict) -> dict:
    return {name: settings[name] for name in ROOTS_TERM}


_roots_sliding_state = _direct_sliding_state(
    lambda p, s: roots.roots_sliding(p, s["dy"], **_roots_term(s))
)
"""The roots variant's steady sliding from the direct solver."""


RTOL = Option("rtol", float, None, "adaptive steps: relative local error (default: the model's)")
DT = Option("dt", float, None, "fixed time step [sqrt(d_p/g)] (default: adaptive)")
DY = Option("dy", float, DEFAULT_DY, "grid spacing of Eq. 2 [d_p]")
PROFILE_INTERVAL = Option(
    "profile_interval", float, 0.5, "time between stored profiles [sqrt(d_p/g)]"
)

# ---------------------------------------------------------------- the models
register(
    Model(
        name="reduced",
        summary="reduced front model, Eqs. 1, 9 (ms per slip)",
        parameters=ContinuumParameters,
        answers=frozenset({STICK_SLIP, SLIDING}),
        run=_in_process(reduced.run_reduced, reduced.DEFAULT_CONTROL),
        options=(
            RTOL,
            DT,
            Option("xi_c", float, reduced.DEFAULT_XI_C, "linear-growth/front cut-off [d_p]"),
            Option("order", int, DEFAULT_ORDER, "highest BDF order, 3 or 2"),
        ),
        steady_state=_front_sliding_state,
        sliding_start="reduced",
        eq2_constants=True,
    )
)
register(
    Model(
        name="pde",
        summary="continuum order-parameter theory, Eqs. 1-6 (s per slip)",
        parameters=ContinuumParameters,
        answers=frozenset({STICK_SLIP, SLIDING}),
        run=_in_process(pde.run_pde, pde.DEFAULT_CONTROL),
        options=(RTOL, DT, DY, PROFILE_INTERVAL),
        sliding_start="sliding",
        noise_per_step=True,
        sliding_threshold=lambda p, settings: sliding.stability_threshold(p, dy=settings["dy"]),
        eq2_constants=True,
        paper_model=True,
    )
)
register(
    Model(
        name="sliding",
        summary="steady sliding of Eqs. 1-6 by a direct solve (ms)",
        parameters=ContinuumParameters,
        answers=frozenset({SLIDING}),
        options=(DY,),
        steady_state=_sliding_state,
    )
)
register(
    Model(
        name="md",
        summary="LAMMPS molecular dynamics of grains under the plate (hours per slip series)",
        parameters=MDParameters,
        answers=frozenset({STICK_SLIP, GRAINS}),
        run=_run_md,
        options=_md_options(),
        separate_process=True,
    )
)
register(
    Model(
        name=saddle_node.MODEL,
        summary="Eqs. 1-6 with the footnote's saddle-node Eq. 2: slips without noise",
        parameters=ContinuumParameters,
        answers=frozenset({STICK_SLIP}),
        run=_in_process(saddle_node.run_pde_saddle_node, pde.DEFAULT_CONTROL),
        options=(
            RTOL,
            DT,
            DY,
            PROFILE_INTERVAL,
            Option("solid_shift", float, saddle_node.SOLID_SHIFT, "beta: f(1) = beta"),
        ),
        noise_per_step=True,
        eq2_constants=True,
        paper_model=True,
    )
)
register(
    Model(
        name=roots.MODEL,
        summary="Eqs. 1-6 with Eq. 2 written by its measured roots (fluid branch, edges)",
        parameters=ContinuumParameters,
        answers=frozenset({STICK_SLIP, SLIDING}),
        run=_in_process(roots.run_pde_roots, pde.DEFAULT_CONTROL),
        options=(
            RTOL,
            DT,
            DY,
            PROFILE_INTERVAL,
            Option("fluid_rho0", float, roots.FLUID_RHO0, "fluid branch rho_1 = rho0 - s delta"),
            Option("fluid_slope", float, roots.FLUID_SLOPE, "its slope s"),
            Option("freeze_edge", float, roots.FREEZE_EDGE, "where the fluid freezes (delta)"),
            Option("yield_edge", float, roots.YIELD_EDGE, "where the solid fails (delta)"),
        ),
        steady_state=_roots_sliding_state,
        sliding_start=roots.MODEL,
        noise_per_step=True,
        sliding_threshold=lambda p, settings: roots.roots_threshold(p, **_roots_term(settings)),
    )
)
