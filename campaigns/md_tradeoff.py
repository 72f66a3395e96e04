"""The MD side of the speed-for-accuracy table: for each MD knob that costs time, the error
it causes in the observables against its cost (the continuum side is
:mod:`stickslip.campaigns.tradeoff`; the table's columns are :mod:`stickslip.core.tradetable`'s).

Two scenes, both at m = 20, kappa = 10 and a preload of 0.25 (the spring starts at a
quarter of the plate's weight):

* stick-slip at V0 = 0.1 for :attr:`Study.stick_slip_t_end` time units: period, slip
  duration, onset stress ratio |sigma|/m, deflection drop and V_m (the mean peak plate
  velocity of a slip), means over the slips after the first event (the plate's jump when
  the preloaded spring is let go), with their standard errors;
* steady sliding at V0 = 1: the stress ratio |sigma|/m averaged over the second half of
  the run (:func:`stickslip.analysis.slips.slip_statistics`), its standard error from the
  scatter of two block means (:func:`stickslip.analysis.agreement.window_statistics`),
  each block one period 2 pi sqrt(m/kappa) of the plate's oscillation on the spring.

kappa = 10 rather than the paper's 2.7: a cycle lasts about 14 time units instead of 27
(pilot runs of 750 grains at V0 = 0.1, docs/md.md), so the same slips cost half the time.
Slips are counted from V > 0.05 to V < 0.005 (the runs store these as V_tr, V_tr_off): at
750 grains the plate shows bursts of up to 0.04 shorter than one time unit between slips,
which the default V_tr = 0.02 counts as slips.

Knobs, each varied alone from the base configuration (750 grains, Lx = 25, kn = 2e5,
dt = t_c/50, seed 1):

* the time step dt = t_c/dt_factor: 50, 35, 25, and 20, which the parameter check refuses
  (a step above t_c/25 breaks energy conservation, docs/md.md): it is reported as refused,
  with the check's message, and makes no row;
* the contact stiffness kn: 2e5, 1e5, 5e4, 2e4, each at dt = t_c/50 of its own collision
  time (softer contacts allow larger steps but change the physics);
* the layer's depth at the base's length: 30, 20 and 15 grains per d_p of length;
* the grain count at a fixed layer depth: 750 and 1500 (Lx = grains/30);
* the seed of the packing: 1, 2, 3, 4 (the statistical error).

Every setting but the seed series runs :attr:`Study.replicas` packings (seeds 1, 2, ...),
whose slips are pooled (the seed series' first two are the base's replicas). The reference
of each observable is the finest setting of the series (dt_factor 50, kn 2e5, depth 30,
1500 grains)
and, for the seeds, their mean; MD means are noisy, so each row keeps its own standard error
in ``sem`` and nothing is extrapolated. Costs are measured in the same study, ``jobs`` MD
processes at a time (the same for every run): the wall seconds of the sheared runs (packing
preparation excluded; it is done once per packing and cached) per simulated time unit.
From the run with the most slips, :func:`convergence_with_slips` gives the standard error
of each stick-slip mean against the number of slips averaged.

Every run goes through ``stickslip md ... --out RUN.h5`` in a process of its own (LAMMPS
restores granular contact history only for the first run of a process); a run that fails is
recorded with its error and its setting left out. ``studies/md_tradeoff.py`` runs the study
and writes ``md_tradeoff.csv``, ``md_pareto_<observable>.png`` and ``md_tradeoff.json`` (the
refused settings and failed runs, the standard error against the number of slips, the seed
scatter, packing preparation times, machine load and provenance).
"""

from __future__ import annotations

import math
import subprocess
import sys
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from stickslip.analysis.agreement import window_statistics
from stickslip.analysis.ensemble import pooled_statistics
from stickslip.analysis.equivalence import slips_to_decide
from stickslip.analysis.observables import STICK_SLIP, get, traded
from stickslip.analysis.slips import event_values, slip_statistics
from stickslip.campaigns.backend import as_finished
from stickslip.campaigns.md_answers import DEFAULT_TOLERANCES, knob_differences
from stickslip.campaigns.tradeoff import SLIDING_OBSERVABLE, Resolution
from stickslip.core.runformat import Run, read_run
from stickslip.core.tradetable import COLUMNS, settings_text
from stickslip.core.validation import ParameterError
from stickslip.orchestrate.jobs import MDJob, start
from stickslip.orchestrate.packing import find_packing
from stickslip.orchestrate.parameters import MDParameters

DEFAULT_RUNS = Path("runs") / "md_tradeoff"  # of the current folder
PLATE = {"m": 20.0, "kappa": 10.0, "preload": 0.25, "V_tr": 0.05, "V_tr_off": 0.005}
KNOBS = ("dt_factor", "kn", "depth", "grains", "seed")
SCENES = ("stick-slip", "sliding")


@dataclass(frozen=True)
class Study:
    """The MD series: each knob's values, varied alone from ``base``, at one point.

    ``base`` holds the settings every run shares (``grains``, ``kn``, ``dt_factor``,
    ``seed`` and any preparation option). The ``grains`` series keeps the layer's depth
    (``Lx = grains / grains_per_length`` [d_p]); the ``depth`` series keeps the base's
    length and stacks ``depth * Lx`` grains (a depth in grains per d_p of length, the
    base's ``grains_per_length`` its finest). ``plate`` and the two V0 are the point.

    The default is sized for the equivalence rule
    (:mod:`stickslip.analysis.equivalence`, at each observable's tolerance): 4 packings of
    160 time units, some 40 slips per setting; docs/md.md gives the spreads over slips it
    was sized from, and :func:`~stickslip.analysis.equivalence.slips_to_decide` what each
    statistic would take.
    """

    base: dict = field(
        default_factory=lambda: {"grains": 750, "kn": 2.0e5, "dt_factor": 50.0, "seed": 1}
    )
    grains_per_length: float = 30.0
    dt_factor: tuple[float, ...] = (50.0, 35.0, 25.0, 20.0)
    kn: tuple[float, ...] = (2.0e5, 1.0e5, 5.0e4, 2.0e4)
    depth: tuple[float, ...] = (30.0, 20.0, 15.0)
    grains: tuple[int, ...] = (750, 1500)
    seed: tuple[int, ...] = (1, 2, 3, 4)
    stick_slip_t_end: float = 160.0
    sliding_t_end: float | None = None  # None: four periods 2 pi sqrt(m/kappa) of the plate
    replicas: int = 4
    plate: dict = field(default_factory=lambda: dict(PLATE))
    stick_slip_V0: float = 0.1
    sliding_V0: float = 1.0

    def settings(self, knob: str, value: float) -> dict:
        """The resolution settings of the run with ``knob`` at ``value``."""
        out = {**self.base, knob: value}
        if knob == "depth":
            Lx = self.base["grains"] / self.grains_per_length
            del out["depth"]
            out["grains"] = int(round(value * Lx))
            out["Lx"] = Lx
        else:
            out["Lx"] = out["grains"] / self.grains_per_length
        return out

    def series(self) -> list[Resolution]:
        """Every (knob, value) of the study, the base configuration in each series."""
        return [
            Resolution("md", knob, float(value), self.settings(knob, value))
            for knob in KNOBS
            for value in getattr(self, knob)
        ]


QUICK = Study(
    base={
        "grains": 60,
        "kn": 2.0e5,
        "dt_factor": 50.0,
        "seed": 1,
        "ke_tol": 1e-5,
        "settle_chunk": 1.0,
    },
    grains_per_length=5.0,
    dt_factor=(50.0, 10.0),
    kn=(2.0e5,),
    depth=(5.0, 4.0),
    grains=(60, 120),
    seed=(1,),
    stick_slip_t_end=2.0,
    sliding_t_end=1.0,
    replicas=1,
)
"""A smoke version (seconds): two grain counts and two depths of a shallow layer, one
refused dt."""


def scene_parameters(study: Study, settings: dict, scene: str) -> MDParameters:
    """The validated MD parameters of one run (``scene``: "stick-slip" or "sliding")."""
    if scene == "stick-slip":
        V0, t_end = study.stick_slip_V0, study.stick_slip_t_end
    else:
        V0, t_end = study.sliding_V0, study.sliding_t_end
        if t_end is None:
            t_end = 4 * 2 * math.pi * math.sqrt(study.plate["m"] / study.plate["kappa"])
    return MDParameters(**study.plate, **settings, V0=V0, t_end=t_end)


def scene_name(study: Study, scene: str) -> str:
    """The scene column of the table, e.g. ``stick-slip V0=0.1 kappa=10 preload=0.25``."""
    V0 = study.stick_slip_V0 if scene == "stick-slip" else study.sliding_V0
    plate = study.plate
    return f"{scene} V0={V0:g} kappa={plate['kappa']:g} preload={plate.get('preload', 0):g}"


def check_settings(study: Study) -> tuple[list[Resolution], list[dict]]:
    """The settings the parameter check accepts, and those it refuses, with its message.

    Every run of both scenes is checked before any starts. A refused ``dt_factor`` is also
    checked as the explicit step ``dt = t_c/dt_factor``, whose message gives the reason.
    """
    accepted, refused = [], []
    for res in study.series():
        try:
            for scene in SCENES:
                scene_parameters(study, res.settings, scene)
        except ParameterError as err:
            entry = {"knob": res.knob, "knob_value": res.knob_value, "message": str(err)}
            if res.knob == "dt_factor":
                accepted_step = {**res.settings, "dt_factor": study.base["dt_factor"]}
                base = scene_parameters(study, accepted_step, SCENES[0])
                try:
                    replace(base, dt=base.collision_time / res.knob_value)
                except ParameterError as as_dt:
                    entry["message_as_dt"] = str(as_dt)
            refused.append(entry)
        else:
            accepted.append(res)
    return accepted, refused


class MDRunFailed(RuntimeError):
    """A ``stickslip md`` run that ended with an error; ``reason`` is its error message."""

    def __init__(self, command: str, status: int, said: list[str]):
        errors = [line for line in said if line.startswith("stickslip md:")]
        self.reason = " ".join(errors or said[-3:])
        super().__init__(f"stickslip md failed (exit status {status}): {command}\n{self.reason}")


def run_file_name(settings: dict, scene: str) -> str:
    return f"{scene}_" + "_".join(f"{k}{v:g}" for k, v in settings.items()) + ".h5"


def _matches(run: Run, p: MDParameters) -> bool:
    """Whether a stored run is complete and was made with the parameters ``p``."""
    stored = run.parameters
    return run.complete and all(
        stored.get(name) == value for name, value in asdict(p).items() if value is not None
    )


def run_md(
    p: MDParameters,
    path: Path,
    *,
    cache: Path | None = None,
    quiet: bool = True,
    reuse: bool = False,
) -> tuple[Run, bool]:
    """Run ``stickslip md`` for ``p`` into ``path`` in a process of its own (one rank).

    Returns the run and whether its packing was prepared now (else it came from the cache);
    raises :class:`MDRunFailed` if the run fails. With ``reuse`` a complete run
    file already at ``path`` with the same parameters is read instead (its cost is the one
    measured when it ran). The run's checkpoints (restart files beside it) are removed once
    it is complete.
    """
    if reuse and path.exists():
        run = read_run(path)
        if _matches(run, p):
            return run, 0.0
    cached = find_packing(p, cache) is not None
    job = MDJob(str(path), asdict(p), cache=None if cache is None else str(cache), quiet=quiet)
    with start(job, stderr=subprocess.PIPE, text=True) as proc:
        said = []
        for line in proc.stderr:
            said.append(line.rstrip("\n"))
            if not quiet:
                print(line, end="", file=sys.stderr, flush=True)
    if proc.returncode != 0:
        raise MDRunFailed(f"MD job {path}", proc.returncode, said)
    for restart in path.parent.glob(f"{path.name}.*.restart"):
        restart.unlink()
    return read_run(path), not cached


def _preparation_time(p: MDParameters, cache: Path | None) -> float:
    """The wall seconds the packing of ``p`` took to prepare (nan if it is not cached)."""
    packing = find_packing(p, cache)
    return math.nan if packing is None else float(packing.summary["wall_time_s"])


def sliding_answer(run: Run) -> tuple[float, float, str]:
    """(|sigma|/m over the second half, its block standard error, regime) of a sliding run.

    The standard error comes from the means of two blocks of the second half, each (at the
    study's t_end) one period of the plate's oscillation on the spring.
    """
    stats = slip_statistics(run)
    m = float(run.parameters["m"])
    t_half = 0.5 * (run.series.t[0] + run.series.t[-1])
    sem = window_statistics(run, "sigma", t_half, blocks=2).mean.sem / m
    return float(stats[get(SLIDING_OBSERVABLE).mean_key]), float(sem), stats["regime"]


def table_row(scene: str, res: Resolution, observable: str, answer: dict, reference) -> dict:
    """One row of the trade table; ``answer`` holds value, sem, wall_s, t_span and
    ``reference`` is (value, how it was made)."""
    value, (ref_value, source) = answer["value"], reference
    error = abs(value - ref_value) / abs(ref_value) if ref_value else math.nan
    cells = (
        scene,
        res.model,
        res.knob,
        res.knob_value,
        settings_text(res.settings),
        observable,
        value,
        ref_value,
        error,
        answer["sem"],
        source,
        answer["wall_s"],
        answer["t_span"],
        answer["wall_s"] / answer["t_span"],
    )
    return dict(zip(COLUMNS, cells, strict=True))


def series_rows(scene: str, resolutions: list[Resolution], answers: dict) -> list[dict]:
    """The rows of one scene: every resolution's answer against its series' reference.

    ``answers[(knob, knob_value)][observable]`` holds value, sem, wall_s, t_span. The
    reference is the finest setting of the series (the largest dt_factor, kn or grain
    count) or, for the seeds, their mean.
    """
    rows = []
    for knob in dict.fromkeys(r.knob for r in resolutions):
        mine = [r for r in resolutions if r.knob == knob]
        for observable in answers[(knob, mine[0].knob_value)]:
            found = [answers[(knob, r.knob_value)][observable] for r in mine]
            if knob == "seed":
                values = [a["value"] for a in found]
                seeds = ", ".join(f"{r.knob_value:g}" for r in mine)
                reference = (float(np.mean(values)), f"md mean of seeds {seeds}")
            else:
                finest = max(range(len(mine)), key=lambda i: mine[i].knob_value)
                reference = (
                    found[finest]["value"],
                    f"md {knob}={mine[finest].knob_value:g}, the finest of the series (its "
                    f"sem {found[finest]['sem']:.3g}; not extrapolated: the means are noisy)",
                )
            rows += [
                table_row(scene, r, observable, a, reference)
                for r, a in zip(mine, found, strict=True)
            ]
    return rows


def convergence_with_slips(statistics: dict) -> dict:
    """How the standard error of each stick-slip mean falls with the number n of slips
    averaged: the running standard error of the first n slips
    (:func:`stickslip.analysis.statistics.running_summary`, as the run's convergence record holds
    it) relative to the final mean, the exponent a of a fit sem ~ n^a (-1/2 for
    independent slips), and the slips a relative sem of 5 % would need at the final
    standard deviation, (std/(0.05 |mean|))^2."""
    out = {}
    for name, observable in traded(STICK_SLIP).items():
        record = statistics["convergence"]["statistics"][observable.key]
        n, sem = np.array(record["k"], dtype=float), np.array(record["running_sem"])
        mean = abs(record["mean"])
        keep = np.isfinite(sem) & (sem > 0)
        fit = np.polyfit(np.log(n[keep]), np.log(sem[keep]), 1)[0] if keep.sum() >= 3 else None
        std = record["sem"] * math.sqrt(record["n"]) if record["n"] > 1 else math.nan
        out[name] = {
            "n": [int(k) for k in n],
            "relative_sem": [float(s / mean) for s in sem],
            "exponent": math.nan if fit is None else float(fit),
            "relative_std": std / mean,
            "slips_for_5_percent": (std / (0.05 * mean)) ** 2,
            "slips_to_decide": slips_to_decide(std / mean, DEFAULT_TOLERANCES[name])
            if std > 0
            else math.nan,
            "verdict": record["verdict"],
        }
    return out


def seed_scatter(rows: list[dict]) -> dict:
    """Per observable: the standard deviation of the seeds' means next to their mean sem
    (where the sem is an honest error bar the two agree, within the noise of few seeds)."""
    out = {}
    for observable in dict.fromkeys(r["observable"] for r in rows):
        mine = [r for r in rows if r["knob"] == "seed" and r["observable"] == observable]
        if len(mine) > 1:
            values = [r["value"] for r in mine]
            out[observable] = {
                "mean": float(np.mean(values)),
                "std_of_seed_means": float(np.std(values, ddof=1)),
                "mean_sem": float(np.mean([r["sem"] for r in mine])),
            }
    return out


def replica_settings(study: Study, res: Resolution) -> list[dict]:
    """The runs behind one resolution: its settings with ``study.replicas`` seeds from its
    own (one run for the seed series, whose point is the single seed)."""
    if res.knob == "seed":
        return [res.settings]
    first = int(res.settings["seed"])
    return [{**res.settings, "seed": first + k} for k in range(study.replicas)]


def _run_task(args) -> tuple:
    """One study run in a worker process: (key, measured answers or the failure)."""
    key, p, path, cache, quiet, reuse, scene, text, processes = args
    try:
        run, prepared = run_md(p, path, cache=cache, quiet=quiet, reuse=reuse)
    except MDRunFailed as err:
        return key, None, err.reason
    entry = {
        "scene": scene,
        "settings": text,
        "file": str(path),
        "wall_s": run.wall_time_s,
        "t_end": p.t_end,
        "cost": run.wall_time_s / p.t_end,
        "packing_s": _preparation_time(p, cache),
        "packing_prepared_now": prepared,
        "processes": processes,  # MD processes sharing the cores while it ran
    }
    return key, (run, entry), None


def pooled_answers(runs: list[Run], scene: str) -> dict:
    """The answers of a resolution from its replica runs: for stick-slip the means over the
    slips of all runs (pooled, :func:`stickslip.analysis.ensemble.pooled_statistics`), for
    sliding the mean of the runs' stress ratios with the error of a mean of independent
    estimates; the cost is the runs' wall seconds over their simulated time."""
    wall = sum(run.wall_time_s for run in runs)
    t_span = sum(float(run.parameters["t_end"]) for run in runs)
    cost = {"wall_s": wall, "t_span": t_span}
    if scene == "sliding":
        answers = [sliding_answer(run) for run in runs]
        value = float(np.mean([a[0] for a in answers]))
        sem = math.sqrt(sum(a[1] ** 2 for a in answers)) / len(answers)
        return {SLIDING_OBSERVABLE: {"value": value, "sem": sem, "n": 0, **cost}}
    pooled = pooled_statistics(runs)
    out = {}
    for name, observable in traded(STICK_SLIP).items():
        s = pooled[observable.key]
        out[name] = {"value": s["mean"], "sem": s["sem"], "n": s["n"], **cost}
    return out


def md_tradeoff(
    study: Study = Study(),
    runs: Path = DEFAULT_RUNS,
    *,
    cache: Path | None = None,
    reuse: bool = False,
    quiet: bool = True,
    jobs: int = 1,
    announce: Callable[[str], None] = lambda text: None,
) -> tuple[list[dict], dict]:
    """Run the study: (the rows of the trade table, the study's record).

    Every resolution but the seed series runs ``study.replicas`` seeds, pooled; ``jobs``
    runs go at once (:func:`stickslip.campaigns.backend.as_finished`; each on one core:
    costs are then measured with the others running beside, the same for every run). The
    record holds the refused settings with the parameter check's messages, the runs that
    failed (their setting is left out of the rows, each series measured against its finest
    setting that ran) with their error, every run (settings, wall seconds, the wall seconds
    its packing took to prepare and whether that happened now, regime, slips and, for stick-
    slip, each slip's values), the standard error against the number of slips from the
    stick-slip run with the most slips, and the seed scatter.
    """
    accepted, refused = check_settings(study)
    for entry in refused:
        announce(f"refused: {entry['knob']} = {entry['knob_value']:g}: {entry['message']}")
    runs.mkdir(parents=True, exist_ok=True)
    distinct = {}
    for res in accepted:
        for settings in replica_settings(study, res):
            distinct[settings_text(settings)] = settings
    tasks = []  # every setting's first scene before any second: the runs at once then need
    for scene in SCENES:  # distinct packings, and the second scene's are cached
        for text, settings in distinct.items():
            p = scene_parameters(study, settings, scene)
            path = runs / run_file_name(settings, scene)
            tasks.append(((text, scene), p, path, cache, quiet, reuse, scene, text, jobs))
    measured: dict[tuple[str, str], Run] = {}
    record_runs, failed = [], []
    finished = as_finished(_run_task, [(task,) for task in tasks], jobs=max(1, jobs))
    for i, (_, future) in enumerate(finished, 1):
        key, found, error = future.result()
        text, scene = key
        if found is None:
            failed.append({"scene": scene, "settings": text, "message": error})
            announce(f"[{i}/{len(tasks)}] {scene} {text}: failed, left out: {error}")
            continue
        run, entry = found
        stats = slip_statistics(run)
        entry["regime"] = stats["regime"]
        if scene == "stick-slip":
            entry["slips"] = int(stats["n_slips"])
            entry["events"] = event_values(run)  # the rule recomputed without the run files
        measured[key] = run
        record_runs.append(entry)
        announce(
            f"[{i}/{len(tasks)}] {scene} {text}: {run.wall_time_s:.1f} s, "
            f"{entry['cost']:.3f} s per time unit; {entry['regime']}"
            + (f", {entry['slips']} slips" if "slips" in entry else "")
        )

    def complete(res: Resolution) -> bool:
        return all(
            (settings_text(s), scene) in measured
            for s in replica_settings(study, res)
            for scene in SCENES
        )

    ran = [r for r in accepted if complete(r)]
    if not ran:
        raise RuntimeError(f"every MD run of the study failed: {failed}")
    rows = []
    for scene in SCENES:
        answers = {
            (r.knob, r.knob_value): pooled_answers(
                [measured[(settings_text(s), scene)] for s in replica_settings(study, r)], scene
            )
            for r in ran
        }
        rows += series_rows(scene_name(study, scene), ran, answers)
    slips = {key: slip_statistics(run) for key, run in measured.items() if key[1] == SCENES[0]}
    most = max(slips, key=lambda key: slips[key]["n_slips"])
    record = {
        "refused": refused,
        "failed": failed,
        "runs": record_runs,
        "replicas": study.replicas,
        "convergence_run": most[0],
        "convergence": convergence_with_slips(slips[most]),
        "seed_scatter": seed_scatter(rows),
    }
    return rows, record


def key_rows(rows: list[dict]) -> str:
    """The table as text: per scene and observable, each series' value +- sem, its error
    (with the sem relative to the reference next to it), the difference from the reference
    in combined standard errors (:func:`~stickslip.campaigns.md_answers.knob_differences`;
    not for the seeds, whose reference is their mean), and the cost."""
    lines = []
    for scene, observable in dict.fromkeys((r["scene"], r["observable"]) for r in rows):
        mine = [r for r in rows if r["scene"] == scene and r["observable"] == observable]
        knobs = dict.fromkeys(r["knob"] for r in mine)
        differences = {k: knob_differences(mine, k, [observable]) for k in knobs}
        lines.append(f"\n{observable} ({scene}):")
        for r in mine:
            rel_sem = r["sem"] / abs(r["reference"]) if r["reference"] else math.nan
            text = (
                f"  {r['knob']:<9} {r['knob_value']:<8g} {r['value']:9.4g} +- {r['sem']:<9.3g}"
                f" error {100 * r['rel_error']:5.1f} % (sem {100 * rel_sem:4.1f} %)"
            )
            entry = differences[r["knob"]][r["knob_value"]]
            if r["knob"] != "seed" and r["knob_value"] != entry["finest"]:
                text += f" z {entry['z'][observable]:3.1f}"
            else:
                text += "      "
            lines.append(text + f"  cost {r['cost']:.3f} s per time unit")
    return "\n".join(lines)


def convergence_text(record: dict) -> str:
    """The standard error against the number of slips, one line per observable."""
    lines = [f"\nstandard error against slips averaged ({record['convergence_run']}):"]
    for name, c in record["convergence"].items():
        if len(c["n"]) < 2:
            lines.append(f"  {name}: too few slips for a trend of the standard error")
            continue
        steps = ", ".join(
            f"{100 * s:.0f} % at n = {n}" for n, s in zip(c["n"], c["relative_sem"], strict=True)
        )
        lines.append(
            f"  {name}: sem/mean {steps}; fitted sem ~ n^{c['exponent']:.2f}; "
            f"5 % needs ~{c['slips_for_5_percent']:.0f} slips; the equivalence rule at "
            f"+-{DEFAULT_TOLERANCES[name]:g} ~{c['slips_to_decide']:.0f} per setting"
        )
    return "\n".join(lines)
