"""Every observable the analysis measures, named once: what tables, figures, comparisons,
trade studies, scenes and the cross-check call it, which per-event value of
:func:`stickslip.analysis.slips.per_event_values` it is the mean of (or which run statistic
of :func:`stickslip.analysis.slips.slip_statistics`), its units and label, and the kind of
question it answers. A model provides an observable when it answers that kind of question
(:attr:`stickslip.campaigns.registry.Model.answers`): a new observable is one entry here
(and, for a new per-event value, one line in ``per_event_values``).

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
    question : str
        What kind of question it answers (:data:`STICK_SLIP`, :data:`SLIDING`,
        :data:`GRAINS`).
    per_event : bool
        A mean over slips (with a standard error), not a value of the whole run.
    """

    name: str
    key: str
    units: str
    label: str
    question: str
    per_event: bool = True

    @property
    def mean_key(self) -> str:
        """Its key in :func:`~stickslip.analysis.slips.slip_statistics`."""
        return f"{self.key}_mean" if self.per_event else self.key

    @property
    def sem_key(self) -> str | None:
        """The key of its standard error there (None for a value of the whole run)."""
        return f"{self.key}_sem" if self.per_event else None


OBSERVABLES: dict[str, Observable] = {
    o.name: o
    for o in (
        Observable("period", "period", "sqrt(d_p/g)", r"period $T$", STICK_SLIP),
        Observable(
            "onset_stress_ratio",
            "onset_stress_ratio",
            "1",
            r"onset $|\sigma|/m$",
            STICK_SLIP,
        ),
        Observable(
            "slip_duration", "slip_duration", "sqrt(d_p/g)", r"$T_\mathrm{slip}$", STICK_SLIP
        ),
        Observable("deflection_drop", "deflection_drop", "d_p", r"drop of $|\Delta|$", STICK_SLIP),
        Observable(
            "deflection_after_slip",
            "deflection_min",
            "d_p",
            r"$|\Delta|$ after a slip",
            STICK_SLIP,
        ),
        Observable("deflection_max", "deflection_max", "d_p", r"$|\Delta|$ at onset", STICK_SLIP),
        Observable("stress_drop_ratio", "stress_drop_ratio", "1", r"stress drop $/m$", STICK_SLIP),
        Observable("V_m", "v_max", "sqrt(g d_p)", r"$V_m$", STICK_SLIP),
        Observable("precursor_lead", "precursor_lead", "sqrt(d_p/g)", "precursor lead", STICK_SLIP),
        Observable("dilation", "dilation", "d_p", "dilation", GRAINS),
        Observable(
            "sliding_stress_ratio",
            "stress_ratio_mean",
            "1",
            r"$|\sigma|/m$ sliding",
            SLIDING,
            per_event=False,
        ),
    )
}
"""Every observable, by name."""

CROSSCHECK = (
    "period",
    "onset_stress_ratio",
    "slip_duration",
    "deflection_drop",
    "deflection_after_slip",
    "V_m",
)
"""The stick-slip statistics the cross-check sets side by side (and tests jointly)."""


def get(name: str) -> Observable:
    """The observable of that name (ParameterError naming the known ones)."""
    if name not in OBSERVABLES:
        raise ParameterError([f"observable = {name!r} is not one of {', '.join(OBSERVABLES)}"])
    return OBSERVABLES[name]


def answering(question: str) -> tuple[str, ...]:
    """The observables that answer a kind of question."""
    return tuple(n for n, o in OBSERVABLES.items() if o.question == question)
