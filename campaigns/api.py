"""The handful of functions a researcher needs, re-exported at the package's face
(``import stickslip``): run a model by name, read a run, its slips and their statistics, a
V0 sweep, a scene, a calibration. Units are the paper's (lengths d_p, masses m_p, times
sqrt(d_p/g)); docs/python.md shows them at work. The names the face gives are listed once,
in ``stickslip.__init__``.
"""

from __future__ import annotations

import os
from pathlib import Path

from stickslip.analysis.observables import OBSERVABLES as OBSERVABLES
from stickslip.analysis.slips import detect_slips
from stickslip.analysis.slips import slip_statistics as slip_statistics
from stickslip.campaigns import registry
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.core.calibration_file import Calibration, read_calibration
from stickslip.core.paper import NOISE_RATE
from stickslip.core.runformat import Run, write_run
from stickslip.core.runformat import read_run as read_run
from stickslip.core.validation import ParameterError

slip_events = detect_slips
"""The slips of a run (:func:`stickslip.analysis.slips.detect_slips`): onset, end, stresses,
deflections, peak velocity of each."""


def models(answering: str | None = None) -> tuple[str, ...]:
    """The registered models' names (those that answer a kind of question, if given:
    "stick-slip", "sliding", "grains")."""
    return registry.names(answering)


def calibration(path: str | os.PathLike) -> Calibration:
    """A calibration file (:mod:`stickslip.core.calibration_file`): its constants (``.value``,
    ``.standard_error``), covariance, gates."""
    return read_calibration(path)


def run(
    model: str,
    *,
    t_end: float,
    out: str | os.PathLike | None = None,
    params: str | os.PathLike | None = None,
    noise_rate: float = NOISE_RATE,
    seed: int = 0,
    **given,
) -> Run:
    """Run a registered model (:func:`models`) from rest for ``t_end`` and return the run.

    ``given`` holds the physics (:class:`~stickslip.continuum.parameters.ContinuumParameters`
    fields: ``V0``, ``kappa``, ``m``, the constants of Eqs. 2-4) and the model's settings
    (``dy``, ``rtol``, ...; for the MD its parameters, ``grains``, ``Lx``, ...); ``params`` a
    calibration file whose constants the physics starts from; ``out`` a run file to write
    (the MD needs one: it runs in a process of its own).

    Raises
    ------
    ParameterError
        An unknown model or setting, or a value out of range, before anything runs.
    """
    entry = registry.get(model)
    fields = set(ContinuumParameters.__dataclass_fields__)
    physics = {k: v for k, v in given.items() if k in fields}
    settings = entry.settings({k: v for k, v in given.items() if k not in fields})
    constants = read_calibration(params).constants if params is not None else {}
    p = ContinuumParameters(**{**{n: c.value for n, c in constants.items()}, **physics})
    if entry.run is None:
        raise ParameterError([f"model = {model!r} has no time run (a steady state only)"])
    result = entry.run(p, Noise(rate=noise_rate), settings, t_end=t_end, seed=seed, out=out)
    if out is not None and not entry.separate_process:
        write_run(Path(out), result)
    return result


def sweep(
    model: str,
    V0,
    out: str | os.PathLike,
    *,
    kappa=(2.7,),
    direction: str = "both",
    jobs: int | None = None,
    **physics,
) -> list[dict]:
    """A V0 sweep with continuation (:mod:`stickslip.campaigns.sweep`) into the folder ``out``
    (resumable): one row per point, with its regime and statistics; ``V0`` and ``kappa`` are
    sequences, ``physics`` ContinuumParameters fields."""
    from stickslip.campaigns.sweep import SweepSpec, run_sweep

    spec = SweepSpec(
        model,
        tuple(float(v) for v in V0),
        tuple(float(k) for k in kappa),
        direction=direction,
        physics=physics,
    )
    return run_sweep(spec, out, jobs=jobs, progress=False)


def scene(name: str | os.PathLike, *, dry_run: bool = False) -> dict:
    """A scene (a shipped name such as ``fig2_period``, or a TOML file): the model the
    cheapest to meet its tolerance, why, and (unless ``dry_run``) its answer with its error
    bound (:mod:`stickslip.campaigns.scenes`)."""
    from stickslip.campaigns.scenes import answer, asks_md, choose, load_table, read_scene

    chosen = read_scene(name)
    choice = choose(chosen, [] if asks_md(chosen) else load_table())
    found = {
        "question": chosen.question,
        "tolerance": chosen.tolerance,
        "model": choice.model,
        "settings": choice.settings,
        "why": choice.reason,
        "error_bound_relative": choice.bound,
    }
    if not dry_run:
        found.update(answer(chosen, choice))
    return found
