"""Scenes: a question, its physics and the tolerance accepted, answered by the cheapest model
and resolution whose measured error (the trade table, :mod:`stickslip.campaigns.tradeoff`) meets it.

A scene file (TOML)::

    question = "period"        # an observable of the trade table, or an MD-only question
    tolerance = 0.02           # relative error accepted
    [parameters]               # continuum physics (ContinuumParameters), default the paper's
    V0 = 0.01
    kappa = 2.7
    [run]                      # optional
    t_end = 500.0              # simulated time (default:
    stickslip.campaigns.tradeoff.stick_slip_t_end)
    [md]                       # optional: options of ``stickslip md`` for MD questions
    grains = 500

The choice: the table's rows for the question at the table scene nearest to the scene's
(V0, kappa), in log distance; outside the table's range (no scene within a factor 2), each
resolution's worst error and highest cost over the scenes it was measured at, as said in
the reason. A row's error bound is ``SAFETY`` times its measured error, and at least
``SAFETY`` times the spread over noise seeds that the table measured for its model (the
PDE's; no resolution beats it). The cheapest row whose bound meets the tolerance wins; its
bound is reported with the answer.
Questions about grains (the observables answering
:data:`~stickslip.analysis.observables.GRAINS`: dilation, the distribution of drop sizes) go
to MD, which reports its standard error over the slips instead; so does a scene that asks
for a model running in a process of its own (the MD, :func:`asks_md`). What a scene may ask
is the observable registry's (:func:`questions`).

A stick-slip statistic asked of the MD (``model = "md"``) may be answered by a calibrated
continuum instead, where the committed cross-check (:mod:`stickslip.campaigns.crosscheck`)
shows that it agrees with the MD near the scene: at the cross-check's scene nearest the
scene's (V0, kappa), within a factor 2, a column whose joint test over all the statistics
passes (p >= :data:`JOINT_PASS`) and whose gate did not fail stands in for the MD, its error
bound the cross-check's measured difference for the statistic (|model - MD| plus both
standard errors, relative to the MD). Where none passes, the MD runs, and the reason says
which column came closest and why it was not taken.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass, field
from importlib.resources import as_file
from pathlib import Path

from stickslip.analysis.observables import GRAINS, SLIDING, answering, get, measured_by, traded
from stickslip.campaigns import md_answers, registry
from stickslip.campaigns.md_answers import choose_knobs
from stickslip.campaigns.stopping import StoppingRule
from stickslip.campaigns.tradeoff import (
    NOISE,
    Resolution,
    run_stick_slip,
    sliding_stress,
    stick_slip_t_end,
)
from stickslip.continuum.parameters import ContinuumParameters
from stickslip.core.keys import content_key
from stickslip.core.resources import (
    scene_file,
    shipped_branched,
    shipped_crosscheck,
    shipped_table,
)
from stickslip.core.tradetable import parse_settings, read_table
from stickslip.core.validation import ParameterError, in_range, one_of, positive, raise_problems
from stickslip.orchestrate.parameters import BOX_LENGTH

JOINT_PASS = 0.05
"""A calibrated continuum stands in for the MD only where its joint test has p at least this."""
SAFETY = 2.0
NEAR = math.log(2.0)  # a table scene within a factor 2 in V0 and kappa counts as near
MD_TABLE = "md_tradeoff.csv"
MD_RECORD = "md_tradeoff.json"
MD_FOLDER = Path("runs") / "scenes"  # where MD answers keep their runs, in the current folder
DEFAULT_SEEDS = 2  # independent packings run side by side


def questions() -> tuple[str, ...]:
    """What a scene may ask (the observable registry's): the trade studies' observables
    (:func:`~stickslip.analysis.observables.traded`) and the questions about grains."""
    return (*traded(), *answering(GRAINS))


def needs(question: str) -> str:
    """What a model must answer (:mod:`stickslip.campaigns.registry`) for ``question``: the
    kind of question its observable answers."""
    return get(question).question


@dataclass(frozen=True)
class Scene:
    """A question (see the module doc); ``parameters`` are ContinuumParameters fields."""

    question: str
    tolerance: float
    parameters: dict = field(default_factory=dict)
    t_end: float | None = None
    md: dict = field(default_factory=dict)
    name: str = ""
    model: str | None = None
    constants: dict = field(default_factory=dict)

    def physics(self) -> ContinuumParameters:
        """The scene's parameters over ``constants`` (a calibration's) over the paper's."""
        return ContinuumParameters(**{**self.constants, **self.parameters})

    def run_length(self) -> float:
        """``t_end``, or :func:`stickslip.campaigns.tradeoff.stick_slip_t_end` of the physics."""
        return self.t_end if self.t_end is not None else stick_slip_t_end(self.physics())


def read_scene(name: str | Path) -> Scene:
    """A scene file (a path, or the name of a shipped scene such as ``fig2_period``), checked
    before any work (one message per problem)."""
    path = scene_file(str(name))
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as err:
        raise ParameterError([f"scene = {str(path)!r}: cannot be read as TOML ({err})"]) from None
    known = {"question", "tolerance", "parameters", "run", "md", "model", "description"}
    problems = [
        f"scene key {k!r} is unknown (valid: {', '.join(sorted(known))})"
        for k in data
        if k not in known
    ]
    question = data.get("question")
    tolerance = data.get("tolerance")
    asked = questions()
    problems.append(one_of("question", question, asked))
    if not isinstance(tolerance, int | float):
        problems.append(f"tolerance = {tolerance!r} must be a number (relative error)")
    else:
        problems.append(in_range("tolerance", float(tolerance), 0.0, 10.0, low_open=True))
    parameters = data.get("parameters", {})
    fields = set(ContinuumParameters.__dataclass_fields__)
    problems += [
        f"parameter {k!r} is unknown (valid: {', '.join(sorted(fields))})"
        for k in parameters
        if k not in fields
    ]
    t_end = data.get("run", {}).get("t_end")
    if t_end is not None:
        problems.append(positive("t_end", t_end))
    model = data.get("model")
    if model is not None and question in asked:
        problems.append(one_of("model", model, registry.names(needs(question))))
    raise_problems(problems)
    scene = Scene(
        question=question,
        tolerance=float(tolerance),
        parameters={k: float(v) for k, v in parameters.items()},
        t_end=None if t_end is None else float(t_end),
        md=dict(data.get("md", {})),
        name=path.name.removesuffix(".toml"),
        model=model,
    )
    scene.physics()  # the physics' own ranges
    return scene


def asks_md(scene: Scene, model: str | None = None) -> bool:
    """Whether the MD answers the scene (or a calibrated continuum in its stead), without
    the trade table: a question about grains, or a model asked for (``model``, else the
    scene's) that runs in a process of its own (:attr:`registry.Model.separate_process`)."""
    asked = model or scene.model
    return needs(scene.question) == GRAINS or (
        asked is not None and registry.get(asked).separate_process
    )


@dataclass(frozen=True)
class Choice:
    """The model and resolution picked for a scene, and why; ``constants``: a calibration's,
    over the scene's physics, where a calibrated continuum stands in for the MD."""

    model: str
    settings: dict
    table_error: float
    bound: float
    cost: float
    reason: str
    constants: dict = field(default_factory=dict)


def _scene_point(scene_text: str) -> tuple[float, float]:
    values = dict(pair.split("=") for pair in scene_text.split()[1:])
    return float(values["V0"]), float(values["kappa"])


def _seed_spread(rows: list[dict]) -> float:
    """The largest |value(seed k) - value(seed 0)| / |reference| among the rows: the scatter
    the noise alone causes at one resolution."""
    values = {(r["scene"], r["settings"]): r["value"] for r in rows if r["knob"] != "seed"}
    spread = 0.0
    for r in rows:
        if r["knob"] == "seed":
            base = " ".join(p for p in r["settings"].split() if not p.startswith("seed="))
            if (r["scene"], base) in values:
                spread = max(
                    spread, abs(r["value"] - values[r["scene"], base]) / abs(r["reference"])
                )
    return spread


def choose(scene: Scene, rows: list[dict], model: str | None = None) -> Choice:
    """The cheapest model and resolution whose error bound meets the scene's tolerance.

    ``model`` (else the scene's own) restricts the choice to one registered model; one that
    the trade table does not hold runs at its default settings, its error unmeasured (the
    reason says so). MD (asked for, or the only model that answers) picks its knobs from
    the MD trade table (:func:`stickslip.campaigns.md_answers.choose_knobs`) and runs until
    the standard error meets the tolerance.
    """
    model = model or scene.model
    able = registry.names(needs(scene.question))
    if model is not None and model not in able:
        raise ParameterError(
            [f"model = {model!r} does not answer {scene.question} (valid: {', '.join(able)})"]
        )
    if asks_md(scene, model):
        grains = needs(scene.question) == GRAINS
        stand_in, why_not = (None, "") if grains else stand_in_for_md(scene)
        return stand_in if stand_in is not None else _md_choice(scene, why_not)
    mine = [r for r in rows if r["observable"] == scene.question]
    if model is not None and not any(r["model"] == model for r in mine):
        return Choice(
            model,
            {},
            math.nan,
            math.nan,
            math.nan,
            f"model {model!r} as asked; the trade table does not hold it, so it runs at its "
            "default settings and its error is not measured",
        )
    if not mine:
        raise ParameterError([f"question = {scene.question!r}: no rows in the trade table"])
    p = scene.physics()
    points = {r["scene"]: _scene_point(r["scene"]) for r in mine}

    def distance(point):
        return math.hypot(math.log(point[0] / p.V0), math.log(point[1] / p.kappa))

    nearest = min(points, key=lambda s: distance(points[s]))
    if distance(points[nearest]) <= NEAR:
        where = f"table scene {nearest!r}"
        errors = {(r["model"], r["settings"]): r for r in mine if r["scene"] == nearest}
        in_scene = [r for r in mine if r["scene"] == nearest]
    else:
        where = "worst over the table's scenes (none within a factor 2 of V0, kappa)"
        everywhere = set.intersection(
            *({(r["model"], r["settings"]) for r in mine if r["scene"] == s} for s in points)
        )
        errors = {}
        for key in everywhere:  # each resolution's worst error and its highest cost
            found = [r for r in mine if (r["model"], r["settings"]) == key]
            worst = max(found, key=lambda r: r["rel_error"])
            errors[key] = {**worst, "cost": max(r["cost"] for r in found)}
        in_scene = mine
    floors = {  # each model's seed spread, where the table measured one (else 0)
        name: _seed_spread([r for r in in_scene if r["model"] == name]) for name, _ in errors
    }
    candidates = []
    for (name, settings), r in errors.items():
        if r["knob"] == "seed" or (model is not None and name != model):
            continue
        error = max(r["rel_error"], floors[name])
        candidates.append((r["cost"], SAFETY * error, r, name, settings))
    feasible = [c for c in candidates if c[1] <= scene.tolerance]
    if not feasible:
        best = min(candidates, key=lambda c: c[1]) if candidates else None
        detail = (
            f"the best is {best[3]} {best[4]} with a bound of {best[1]:.2g}" if best else "none"
        )
        raise ParameterError(
            [
                f"tolerance = {scene.tolerance:g}: no {model or 'model'} in the trade table meets "
                f"it ({where}; {detail})"
            ]
        )
    cost, bound, r, name, settings = min(feasible, key=lambda c: (c[0], c[1]))
    floor = floors[name]
    reason = (
        f"cheapest whose error bound ({SAFETY:g} x the measured {r['rel_error']:.2g}"
        + (f", at least {SAFETY:g} x the seed spread {floor:.2g}" if floor else "")
        + f") meets the tolerance {scene.tolerance:g}; {where}; "
        f"{len(feasible)} of {len(candidates)} candidates meet it"
    )
    return Choice(name, parse_settings(settings), r["rel_error"], bound, cost, reason)


def stand_in_for_md(scene: Scene, record: dict | None = None) -> tuple[Choice | None, str]:
    """A calibrated continuum that answers an MD stick-slip statistic within the scene's
    tolerance, from the cross-check ``record`` (default: the committed one): the choice, or
    None and why none qualifies (module docstring)."""
    if record is None:
        with as_file(shipped_crosscheck()) as path:
            if not Path(path).is_file():
                return None, "no cross-check is shipped"
            record = json.loads(Path(path).read_text())
    p = scene.physics()
    points = {(t["V0"], t["kappa"]) for t in record.get("joint", [])}
    if not points:
        return None, "the cross-check holds no joint tests"
    V0, kappa = min(
        points, key=lambda x: math.hypot(math.log(x[0] / p.V0), math.log(x[1] / p.kappa))
    )
    if math.hypot(math.log(V0 / p.V0), math.log(kappa / p.kappa)) > NEAR:
        return None, f"no cross-check scene within a factor 2 of V0 = {p.V0:g}, kappa = {p.kappa:g}"
    where = f"cross-check scene V0 = {V0:g}, kappa = {kappa:g}"
    row = next(
        r
        for r in record["rows"]
        if (r["V0"], r["kappa"]) == (V0, kappa) and r["observable"] == scene.question
    )
    best = None
    for test in record["joint"]:
        if (test["V0"], test["kappa"]) != (V0, kappa) or test["column"] == "md":
            continue
        column = test["column"]
        model, _, label = column.partition(" (")
        label = label.rstrip(")")
        constants = record.get("calibrations", {}).get(label, {}).get("constants")
        if constants is None and label != "paper":
            continue
        md, found = row["md"], row[column]
        bound = (abs(found["mean"] - md["mean"]) + md["sem"] + max(found["sem"], 0.0)) / abs(
            md["mean"]
        )
        usable = test["p"] >= JOINT_PASS and "gate failed" not in label and bound <= scene.tolerance
        if best is None or test["p"] > best[0]:
            best = (test["p"], column, bound)
        if usable:
            reason = (
                f"{column} stands in for the MD: at the {where} its joint test over "
                f"{test['dof']} statistics passes (p = {test['p']:.2g} >= {JOINT_PASS:g}) and the "
                f"measured difference bounds {scene.question} to {bound:.2g} of the MD's, "
                f"within the tolerance {scene.tolerance:g}"
            )
            return Choice(model, {}, math.nan, bound, math.nan, reason, constants or {}), ""
    if best is None:
        return None, f"the {where} has no calibrated column"
    return None, (
        f"no calibrated continuum stands in: at the {where} the closest, {best[1]}, has a joint "
        f"test p = {best[0]:.2g} (needs >= {JOINT_PASS:g}, a gate not failed and a bound "
        f"{best[2]:.2g} within the tolerance {scene.tolerance:g})"
    )


def _md_choice(scene: Scene, why_not_continuum: str = "") -> Choice:
    """MD's knobs for the scene: the cheapest time step, stiffness and depth the equivalence
    rule admits on the MD trade table and the branched pairs (``md_branched_*.json``), under
    the scene's own ``[md]`` settings."""
    grains = (
        ""
        if needs(scene.question) != GRAINS
        else (
            f"{scene.question} is a property of the grains: the continuum models have none, so "
            "MD answers it; "
        )
    )
    with as_file(shipped_table(MD_TABLE)) as path:
        rows = read_table(path)
    paired = [json.loads(f.read_text()) for f in shipped_branched()]
    try:
        knobs, why = choose_knobs(rows, scene.question, scene.tolerance, paired)
    except ParameterError:
        knobs, why = {}, f"the MD trade table does not measure {scene.question}: default knobs"
    if "depth" in knobs:  # grains per d_p of length: the scene's length holds the layer
        length = float(scene.md.get("Lx", BOX_LENGTH))
        knobs["grains"] = int(round(knobs.pop("depth") * length))
    fixed = sorted(set(knobs) & set(scene.md))
    if fixed:
        why += f"; the scene sets {', '.join(fixed)} itself"
    settings = {**knobs, **scene.md}
    rule = StoppingRule(min(scene.tolerance, 1.0))
    continuum = f"{why_not_continuum}; " if why_not_continuum else ""
    return Choice(
        "md",
        settings,
        math.nan,
        rule.tolerance,
        math.nan,
        f"{grains}{continuum}{why}; run length: {rule.text}",
    )


def answer(
    scene: Scene,
    choice: Choice,
    *,
    md_out: Path | None = None,
    jobs: int | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    say=lambda text: None,
) -> dict:
    """Run the chosen model; the answer, its error bound and the cost. MD runs its seeds
    side by side (``jobs``, or a Dask ``scheduler``) into ``md_out`` (default
    ``runs/scenes/NAME-KEY``), reusing what an earlier answer there left."""
    p = scene.physics().replace(**{**choice.constants, **scene.parameters})
    res = Resolution(choice.model, "", 0.0, choice.settings)
    if registry.get(choice.model).separate_process:
        return _md_answer(
            scene, choice, md_out, jobs=jobs, scheduler=scheduler, workers=workers, say=say
        )
    if needs(scene.question) == SLIDING:
        value, wall, _ = sliding_stress(res, p, scene.run_length())
    else:
        answers, wall = run_stick_slip(res, p, NOISE, scene.run_length())
        value = answers[scene.question]
    if not math.isfinite(value):
        raise RuntimeError(
            f"{scene.question}: the run gave no value (t_end = {scene.run_length():g} too short "
            "for the first slip and two more? set [run] t_end)"
        )
    error = choice.bound * abs(value) if math.isfinite(choice.bound) else math.nan
    return {"value": value, "error": error, "wall_s": wall}


def _md_answer(scene: Scene, choice: Choice, out: Path | None, **backend) -> dict:
    """The ensemble run until the stopping rule is met (:func:`md_answers.answer`)."""
    from stickslip.analysis.ensemble import pooled_event_values
    from stickslip.analysis.statistics import ccdf

    p = scene.physics()
    settings = dict(choice.settings)
    first = int(settings.pop("seed", 1))
    seeds = tuple(range(first, first + int(settings.pop("seeds", DEFAULT_SEEDS))))
    cache = settings.pop("cache", None)
    settings.update(V0=p.V0, kappa=p.kappa, m=p.m)
    folder = out if out is not None else MD_FOLDER / f"{scene.name}-{_key(scene, settings)}"
    statistic = get(scene.question).key
    spread = _relative_spread(scene.question)
    result = md_answers.answer(
        scene.question,
        choice.bound,
        settings,
        Path(folder),
        t_segment=scene.run_length(),
        seeds=seeds,
        relative_std=spread,
        cache=cache,
        **backend,
    )
    runs = result.pop("pooled_runs")
    result["folder"] = str(folder)
    if get(scene.question).distribution:
        sizes, fraction = ccdf(pooled_event_values(runs)[statistic])
        result["distribution"] = {
            "drop": list(map(float, sizes)),
            "ccdf": list(map(float, fraction)),
        }
    return result


def _relative_spread(question: str) -> float:
    """The statistic's relative spread over slips, as the MD trade study measured it (for
    the planned number of events and the rule's coverage), else 0.5."""
    name = measured_by(question)
    with as_file(shipped_table(MD_RECORD)) as path:
        record = json.loads(Path(path).read_text())
    found = record.get("convergence", {}).get(name, {}).get("relative_std")
    return float(found) if found and math.isfinite(found) else 0.5


def _key(scene: Scene, settings: dict) -> str:
    return content_key({"question": scene.question, "settings": settings}, length=12)


def load_table(path: str | Path | None = None) -> list[dict]:
    """The trade table (default: the one shipped with the package, made from the
    repository's ``data/tradeoff``)."""
    if path is None:
        with as_file(shipped_table()) as shipped:
            return read_table(shipped)
    if not Path(path).exists():
        raise ParameterError(
            [f"table = {str(path)!r} does not exist (make it with stickslip tradeoff)"]
        )
    return read_table(path)
