"""MD answers to a tolerance: the cheapest knobs the MD trade table allows, independent seeds
side by side, and a run that stops when the standard error of the statistic asked for meets
the tolerance.

The knobs (:func:`choose_knobs`): the time step (``dt_factor``) and the contact stiffness
(``kn``) are each the cheapest setting of the MD trade table (``data/tradeoff/
md_tradeoff.csv``) that the equivalence rule (:mod:`stickslip.analysis.equivalence`) admits
for the statistic asked for at the tolerance asked: the 90 % interval of its relative
difference from the finest setting inside +- the tolerance. A setting the table cannot
decide on ("not enough slips to tell") is not taken, and the reason says so and how many
more slips would decide it; the grain count is the scene's (``[md] grains``, else the
paper's 3000), since it changes the physics beyond the statistics (750 against 3000 grains:
deflection drop +79 %).

The run (:func:`answer`): ``seeds`` members (:mod:`stickslip.campaigns.ensemble`), each a
chain of segments, are extended one segment per round; after each round the events of all
members are pooled (:func:`stickslip.analysis.ensemble.pooled_statistics`) and the
:class:`StoppingRule` is checked. Its measured coverage on synthetic sequences
(:func:`coverage`, at the statistic's spread and the rounds' size) goes with the answer.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from stickslip.analysis.branched import TESTED_AS, recorded_looks
from stickslip.analysis.ensemble import join_segments, pooled_statistics
from stickslip.analysis.equivalence import (
    ADMITTED,
    UNDECIDED,
    Equivalence,
    confidence_after_looks,
    paired_equivalence,
)
from stickslip.analysis.equivalence import equivalence as test_equivalence
from stickslip.analysis.observables import default_tolerances, get, measured_by
from stickslip.analysis.slips import event_values
from stickslip.campaigns.ensemble import EnsembleSpec, completed_segments, run_ensemble
from stickslip.campaigns.stopping import StoppingRule, coverage
from stickslip.core.validation import ParameterError
from stickslip.orchestrate.parameters import MDParameters

MAX_ROUNDS = 50
KNOB_SERIES = ("dt_factor", "kn", "depth")
PAIRS_CHOOSE = ("dt_factor",)
"""The knobs whose branched pairs may choose a setting: a time step's branch carries the
reference's physics but for the step. A switch of kn leaves its trace on the next slips (the
layer settles to the new stiffness): at the cheap point, even past a settle of 10 time
units, kn = 2e4's pairs admit V_m (-2 % [-12, +8]) where independent packings prepared at
2e4 measure -15 % [-24, -6], and their wait (+29 %) is no period (independent: -1 %), so kn's
records are studies, not evidence for :func:`choose_knobs` (docs/md.md, "Branched pairs")."""


def observed_spread(runs: list, statistic: str) -> tuple[float, float]:
    """The events' relative spread (std/|mean| over all runs) and their lag-one
    autocorrelation within each run (averaged over the runs with three or more events,
    clipped to [0, 0.9]): what :func:`coverage` is measured at."""
    per_run = [
        np.asarray([x for x in event_values(run)[statistic] if math.isfinite(x)]) for run in runs
    ]
    values = np.concatenate(per_run) if per_run else np.array([])
    if values.size < 2 or values.mean() == 0:
        return math.nan, 0.0
    spread = float(values.std(ddof=1) / abs(values.mean()))
    lags = [float(np.corrcoef(v[:-1], v[1:])[0, 1]) for v in per_run if v.size >= 3 and v.std() > 0]
    lags = [x for x in lags if math.isfinite(x)]
    return spread, float(np.clip(np.mean(lags), 0.0, 0.9)) if lags else 0.0


def _against_finest(rows: list[dict], knob: str, observables: list[str], compare) -> dict:
    """Each setting of ``knob`` in the MD trade table's ``rows`` against the finest:
    ``cost_ratio`` (its cost per time unit over the finest's), ``finest`` (the finest
    setting) and, under the key ``compare.__name__``, ``compare(row, finest, observable)`` per
    observable, by setting; empty where the table lacks a series."""
    found: dict[float, dict] = {}
    for observable in observables:
        series = [r for r in rows if r["knob"] == knob and r["observable"] == observable]
        if not series:
            return {}
        finest = max(series, key=lambda r: r["knob_value"])
        for r in series:
            entry = found.setdefault(
                r["knob_value"],
                {"cost_ratio": r["cost"] / finest["cost"], "finest": finest["knob_value"]},
            )
            entry.setdefault(compare.__name__, {})[observable] = compare(r, finest, observable)
    return found


def knob_differences(rows: list[dict], knob: str, observables: list[str]) -> dict[float, dict]:
    """:func:`_against_finest` with ``z``: each observable's difference in combined standard
    errors, |value - finest| / (sem^2 + sem_finest^2)^(1/2)."""

    def z(r, finest, observable):
        difference = abs(r["value"] - finest["value"])
        combined = math.hypot(r["sem"], finest["sem"])
        if r is finest:
            return 0.0
        return difference / combined if combined > 0 else (0.0 if difference == 0 else math.inf)

    return _against_finest(rows, knob, observables, z)


DEFAULT_TOLERANCES = default_tolerances()
"""The relative tolerance at which a knob setting must equal the finest for each statistic,
unless a scene asks its own: the registry's, with its reasons
(:attr:`stickslip.analysis.observables.Observable.tolerance`)."""


def knob_equivalence(
    rows: list[dict], knob: str, observables: list[str], tolerances: dict[str, float]
) -> dict[float, dict]:
    """:func:`_against_finest` with ``equivalence``: per observable, the
    :class:`~stickslip.analysis.equivalence.Equivalence` at its tolerance (``tolerances``)."""

    def equivalence(r, finest, observable):
        tolerance = tolerances[observable]
        if r is finest:  # the reference itself
            return Equivalence(0.0, 0.0, 0.0, tolerance, ADMITTED, 1.0)
        return test_equivalence(r["value"], r["sem"], finest["value"], finest["sem"], tolerance)

    return _against_finest(rows, knob, observables, equivalence)


def cheapest_equivalent(
    rows: list[dict], knob: str, observables: list[str], tolerances: dict[str, float]
) -> dict:
    """The cheapest setting of ``knob`` admitted for every one of ``observables``
    (:func:`knob_equivalence`): ``value`` with its entry, and ``undecided``, the cheaper
    settings the table could not decide on, with their verdicts; ``{}`` where the table has no
    series of ``knob``."""
    found = knob_equivalence(rows, knob, observables, tolerances)
    if not found:
        return {}
    admitted = [
        v for v, e in found.items() if all(q.verdict == ADMITTED for q in e["equivalence"].values())
    ]
    best = min(admitted, key=lambda v: found[v]["cost_ratio"])  # the finest is among them
    undecided = {
        v: e
        for v, e in found.items()
        if e["cost_ratio"] < found[best]["cost_ratio"]
        and any(q.verdict == UNDECIDED for q in e["equivalence"].values())
    }
    return {"value": best, **found[best], "undecided": undecided}


def paired_evidence(
    records: list[dict], knob: str, observable: str, tolerance: float
) -> dict[float, dict]:
    """Per setting of ``knob`` in the branched-pairs ``records``
    (:func:`stickslip.campaigns.branched.study_table`'s, with their scene): ``cost_ratio``
    (the mean over the records of its cost per time unit over the reference's) and
    ``verdicts``, (scene, :class:`~stickslip.analysis.equivalence.Equivalence`, pairs) per
    record, the paired rule at ``tolerance`` with the confidence of the record's looks
    (:func:`~stickslip.analysis.equivalence.confidence_after_looks`); empty for a statistic
    the pairs do not compare, and for a knob whose pairs do not choose (:data:`PAIRS_CHOOSE`)."""
    judged = [name for name, tested in TESTED_AS.items() if tested == observable]
    if not judged or knob not in PAIRS_CHOOSE:
        return {}
    name = judged[0]
    found: dict[float, dict] = {}
    for record in records:
        spec = record["scene"]["spec"]
        if spec["knob"] != knob:
            continue
        branch = f"{spec['knob']}{spec['value']:g}"
        members = record["members"].values()
        x0 = [p[name] for m in members for p in m["reference"]]
        x = [p[name] for m in members for p in m[branch]]
        if len(x) < 3:
            continue
        entry = found.setdefault(float(spec["value"]), {"costs": [], "verdicts": []})
        entry["costs"].append(record["cost_ratio"])
        confidence = confidence_after_looks(len(recorded_looks(record)))
        verdict = paired_equivalence(x, x0, tolerance, confidence)
        entry["verdicts"].append((record["scene"]["name"], verdict, len(x)))
    for entry in found.values():
        entry["cost_ratio"] = float(np.mean(entry.pop("costs")))
    return found


def _paired_text(entry: dict) -> str:
    """The branched pairs' verdicts on one setting, in words."""
    per_scene = ", ".join(
        f"the {scene} scene's {n} pairs {verdict.text()}" for scene, verdict, n in entry["verdicts"]
    )
    return f"by branched pairs ({entry['cost_ratio']:.2f}x its cost): {per_scene}"


def choose_knobs(
    rows: list[dict],
    question: str,
    tolerance: float | None = None,
    paired: list[dict] | None = None,
) -> tuple[dict, str]:
    """The cheapest ``dt_factor``, ``kn`` and ``depth`` (grains per d_p of length) that the
    equivalence rule admits for the statistic asked for at ``tolerance`` (default
    :data:`DEFAULT_TOLERANCES`'s); returns them and the reason, which names the study row that
    admits each and the cheaper settings the table could not decide on.

    ``paired``: records of branched-pairs studies (:func:`paired_evidence`). A setting they
    hold that is cheaper than the table's choice is taken when the paired rule admits it in
    every record (at every point measured), and named in the reason either way."""
    name = measured_by(question)
    if not any(r["observable"] == name for r in rows):
        raise ParameterError([f"question = {question!r}: the MD trade table has no rows for it"])
    tolerances = {name: DEFAULT_TOLERANCES.get(name, 0.1) if tolerance is None else tolerance}
    chosen, why = {}, []
    for knob in KNOB_SERIES:
        best = cheapest_equivalent(rows, knob, [name], tolerances)
        if not best:
            continue
        chosen[knob] = best["value"]
        if best["value"] == best["finest"]:
            text = (
                f"{knob} = {best['value']:g}: the finest of the trade study, nothing cheaper "
                f"admitted within +-{tolerances[name]:g}"
            )
        else:
            text = (
                f"{knob} = {best['value']:g}: the cheapest in the MD table equal to {knob} = "
                f"{best['finest']:g} within +-{tolerances[name]:g} ({best['cost_ratio']:.2f}x "
                f"its cost; the row {knob} {best['value']:g} of the trade study, "
                f"{best['equivalence'][name].text()})"
            )
        for value, entry in sorted(best["undecided"].items()):
            text += f"; {knob} = {value:g} {entry['equivalence'][name].text()}"
        cheaper = {
            v: e
            for v, e in paired_evidence(paired or [], knob, name, tolerances[name]).items()
            if v != best["value"] and e["cost_ratio"] < best["cost_ratio"]
        }
        admitted = [
            v for v, e in cheaper.items() if all(q.verdict == ADMITTED for _, q, _ in e["verdicts"])
        ]
        if admitted:
            value = min(admitted, key=lambda v: cheaper[v]["cost_ratio"])
            chosen[knob] = value
            text = f"{knob} = {value:g}: admitted {_paired_text(cheaper[value])}; {text}"
        for value in sorted(set(cheaper) - set(admitted)):
            text += f"; {knob} = {value:g} {_paired_text(cheaper[value])}"
        why.append(text)
    return chosen, "; ".join(why)


def answer(
    question: str,
    tolerance: float,
    settings: dict,
    folder: Path,
    *,
    t_segment: float,
    seeds: tuple[int, ...],
    relative_std: float,
    jobs: int | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    max_rounds: int = MAX_ROUNDS,
    cache: str | None = None,
    say: Callable[[str], None] = lambda text: None,
) -> dict:
    """Run the ensemble round by round until the rule is met; the answer.

    ``settings`` are the MD parameters of every member (the plate's m, kappa, V0 among
    them), ``relative_std`` the statistic's expected relative spread (for the planned number
    of events and the coverage), ``folder`` where the members' segments go (an answer asked
    again there reuses them), ``cache`` the packing cache.
    """
    statistic = get(question).key  # the per-event value whose mean answers it
    rule = StoppingRule(tolerance)
    spec = EnsembleSpec(settings, tuple(seeds), t_segment, cache=cache)
    planned = max(rule.min_events, math.ceil((relative_std / tolerance) ** 2))
    say(f"{statistic}: about {planned} events for a standard error of {tolerance:g} |mean|")
    start = time.perf_counter()
    done = completed_segments(folder, spec.seeds)  # an answer asked again goes on from there
    for rounds in range(max(1, done), max(max_rounds, done) + 1):
        members = run_ensemble(
            spec, folder, rounds, jobs=jobs, scheduler=scheduler, workers=workers, say=say
        )
        runs = [join_segments(segments) for segments in members.values()]
        pooled = pooled_statistics(runs)[statistic]
        say(
            f"round {rounds}: {pooled['n']} events, {statistic} = {pooled['mean']:.5g} +- "
            f"{pooled['sem']:.3g}"
        )
        if rule.met(pooled["mean"], pooled["sem"], pooled["n"]):
            break
    per_round = max(1, round(pooled["n"] / rounds))
    spread, correlation = observed_spread(runs, statistic)
    check = coverage(
        rule,
        relative_std=spread if math.isfinite(spread) and spread > 0 else relative_std,
        per_round=per_round,
        correlation=correlation,
        trials=500,
    )
    p = MDParameters(**{k: v for k, v in settings.items() if v is not None})
    return {
        "statistic": statistic,
        "value": pooled["mean"],
        "error": pooled["sem"],
        "n_events": pooled["n"],
        "events_per_seed": pooled["n_per_run"],
        "seeds": list(seeds),
        "rounds": rounds,
        "met": rule.met(pooled["mean"], pooled["sem"], pooled["n"]),
        "rule": rule.text,
        "coverage": check,
        "grains": p.grains,
        "dt": p.time_step,
        "dt_factor": p.dt_factor,
        "kn": p.kn,
        "simulated_time_per_seed": rounds * t_segment,
        "wall_s": time.perf_counter() - start,
        "runs": [str(r) for r in sorted(Path(folder).glob("seed*/segment*.h5"))],
        "pooled_runs": runs,
    }
