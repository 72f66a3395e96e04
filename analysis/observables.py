"""Every observable the analysis measures, named once: what tables, figures, comparisons,
trade studies, scenes and the cross-check call it, which per-event value of
:func:`stickslip.analysis.slips.per_event_values` it is the mean (or the distribution) of, or
which run statistic of :func:`stickslip.analysis.slips.slip_statistics`, its units, label and
table heading, the tolerance the MD's knobs are chosen at by default, and the kind of
question it answers. A model provides an observable when it answers that kind of question
(:attr:`stickslip.campaigns.registry.Model.answers`).

Who reads what: ``stickslip compare`` shows every observable (:data:`OBSERVABLES`, in its
order); the trade studies (continuum and MD) measure :data:`TRADEOFF` and scenes ask those and
the questions about grains (:func:`answering`); the cross-check sets :data:`CROSSCHECK` side by
side; the MD's answers and knob choice take each one's per-event value and tolerance; the
sweep table's statistic columns are slip statistics named by their keys, ``V_m`` by its name
(:mod:`stickslip.core.sweeptable`). A new observable is one entry here (its name in
:data:`TRADEOFF` or :data:`CROSSCHECK` if those should measure it) and, for a new per-event
value, one line in ``per_event_values``.

Units are the paper's: lengths d_p, times sqrt(d_p/g), velocities sqrt(g d_p).
"""

from __future__ import annotations

from dataclasses import dataclass

from stickslip.core.validation import ParameterError

STICK_SLIP = "stick-slip"
"""Statistics of the slip events: period, slip duration, onset stress, drops, V_m."""
SLIDING = "sliding"
"""The steady-sliding state and its stress."""
GRAINS = "grains"
"""Questions about the grains themselves: dilation, the distribution of slip sizes."""


@dataclass(frozen=True)
class Observable:
    """One observable.

    Attributes
    ----------
    name : str
        The name tables, scenes and the command line use (``V_m``).
    key : str
        The statistic it is: a per-event value (``v_max``, whose mean is ``v_max_mean`` in
        :func:`~stickslip.analysis.slips.slip_statistics`) when ``per_event``, else a key of
        that dict.
    units : str
        Its units.
    label : str
        Its label in figures (matplotlib mathtext).
    heading : str
        Its heading in the docs' Markdown tables (``|`` escaped).
    question : str
        What kind of question it answers (:data:`STICK_SLIP`, :data:`SLIDING`,
        :data:`GRAINS`).
    per_event : bool
        A mean over slips (with a standard error), not a value of the whole run.
    distribution : bool
        The distribution of the per-event values (their complementary CDF), not their mean:
        the tables measure it by the mean of the same value (:func:`measured_by`).
    tolerance : float or None
        The relative tolerance at which an MD knob setting must equal the finest for this
        statistic, unless a scene asks its own (None: no default). For the stick-slip
        statistics, the relative standard errors of the committed MD statistics at the
        paper's point (V0 = 0.01, kappa = 2.7, 27 slips: data/md_statistics), what the
        cross-check resolves there: a knob that moves a statistic by less moves no verdict of
        the cross-check by more than about one standard error. For the sliding stress, the
        gate's line (0.02 in sigma/m at sigma/m ~ 0.33, 0.06 relative) halved.
    """

    name: str
    key: str
    units: str
    label: str
    heading: str
    question: str
    per_event: bool = True
    distribution: bool = False
    tolerance: float | None = None

    @property
    def mean_key(self) -> str:
        """Its key in :func:`~stickslip.analysis.slips.slip_statistics`."""
        return f"{self.key}_mean" if self.per_event else self.key

    @property
    def sem_key(self) -> str | None:
        """The key of its standard error there (None for a value of the whole run)."""
        return f"{self.key}_sem" if self.per_event else None

    @property
    def n_key(self) -> str | None:
        """The key of its number of events there (None for a value of the whole run)."""
        return f"{self.key}_n" if self.per_event else None


OBSERVABLES: dict[str, Observable] = {
    o.name: o
    for o in (
        Observable(
            "period", "period", "sqrt(d_p/g)", r"period $T$", "period", STICK_SLIP, tolerance=0.10
        ),
        Observable(
            "slip_duration",
            "slip_duration",
            "sqrt(d_p/g)",
            r"$T_\mathrm{slip}$",
            "slip duration",
            STICK_SLIP,
            tolerance=0.07,
        ),
        Observable(
            "onset_stress_ratio",
            "onset_stress_ratio",
            "1",
            r"onset $|\sigma|/m$",
            "onset \\|sigma\\|/m",
            STICK_SLIP,
            tolerance=0.02,
        ),
        Observable(
            "deflection_max",
            "deflection_max",
            "d_p",
            r"$|\Delta|$ at onset",
            "\\|Delta\\| at onset",
            STICK_SLIP,
        ),
        Observable(
            "deflection_after_slip",
            "deflection_min",
            "d_p",
            r"$|\Delta|$ after a slip",
            "\\|Delta\\| after a slip",
            STICK_SLIP,
            tolerance=0.04,
        ),
        Observable(
            "deflection_drop",
            "deflection_drop",
            "d_p",
            r"drop of $|\Delta|$",
            "deflection drop",
            STICK_SLIP,
            tolerance=0.20,
        ),
        Observable(
            "stress_drop_ratio",
            "stress_drop_ratio",
            "1",
            r"stress drop $/m$",
            "stress drop / m",
            STICK_SLIP,
        ),
        Observable("V_m", "v_max", "sqrt(g d_p)", r"$V_m$", "V_m", STICK_SLIP, tolerance=0.14),
        Observable(
            "mean_velocity",
            "v_mean",
            "sqrt(g d_p)",
            r"$\langle V \rangle$",
            "mean V",
            SLIDING,
            per_event=False,
        ),
        Observable(
            "sliding_stress_ratio",
            "stress_ratio_mean",
            "1",
            r"$|\sigma|/m$ sliding",
            "sliding \\|sigma\\|/m",
            SLIDING,
            per_event=False,
            tolerance=0.03,
        ),
        Observable("dilation", "dilation", "d_p", "dilation", "dilation", GRAINS),
        Observable(
            "precursor_lead",
            "precursor_lead",
            "sqrt(d_p/g)",
            "precursor lead",
            "precursor lead",
            STICK_SLIP,
        ),
        Observable(
            "drop_size_distribution",
            "deflection_drop",
            "d_p",
            r"$P(\mathrm{drop} > x)$",
            "drop size distribution",
            GRAINS,
            distribution=True,
        ),
    )
}
"""Every observable, by name, in the order ``stickslip compare`` shows them."""

CROSSCHECK = (
    "period",
    "onset_stress_ratio",
    "slip_duration",
    "deflection_drop",
    "deflection_after_slip",
    "V_m",
)
"""The stick-slip statistics the cross-check sets side by side (and tests jointly)."""

TRADEOFF = (
    "period",
    "slip_duration",
    "onset_stress_ratio",
    "deflection_drop",
    "V_m",
    "sliding_stress_ratio",
)
"""What the trade studies (continuum and MD) measure, in their tables' order: the stick-slip
statistics and the steady-sliding stress; the scenes ask these of the continuum."""


def get(name: str) -> Observable:
    """The observable of that name (ParameterError naming the known ones)."""
    if name not in OBSERVABLES:
        raise ParameterError([f"observable = {name!r} is not one of {', '.join(OBSERVABLES)}"])
    return OBSERVABLES[name]


def answering(question: str) -> tuple[str, ...]:
    """The observables that answer a kind of question."""
    return tuple(n for n, o in OBSERVABLES.items() if o.question == question)


def traded(question: str | None = None) -> dict[str, Observable]:
    """The trade studies' observables (:data:`TRADEOFF`, in its order), by name; those that
    answer ``question`` if given."""
    found = {name: get(name) for name in TRADEOFF}
    return {n: o for n, o in found.items() if question is None or o.question == question}


def measured_by(name: str) -> str:
    """The observable whose mean the tables hold for ``name``: itself, or for a distribution
    the mean of the same per-event value."""
    observable = get(name)
    if not observable.distribution:
        return name
    return next(
        n
        for n, o in OBSERVABLES.items()
        if o.key == observable.key and o.per_event and not o.distribution
    )


def default_tolerances() -> dict[str, float]:
    """Each observable's default tolerance (:attr:`Observable.tolerance`), where it has one."""
    return {n: o.tolerance for n, o in OBSERVABLES.items() if o.tolerance is not None}
