"""stickslip: stick-slip friction of a sheared granular layer under a spring-pulled plate.

One installed package whose floors are folders at the repository root (README, "Folders"):

* :mod:`stickslip.core` – the ground: the run format, parameter checks, tables, the paper's
  numbers and the MD's grain geometry that the analysis needs.
* :mod:`stickslip.continuum` – the continuum theory (Eqs. 1–10): PDE and reduced front model.
* :mod:`stickslip.orchestrate` – the LAMMPS molecular dynamics (decks in
  :mod:`stickslip.lmp_inputs`).
* :mod:`stickslip.analysis` – slip statistics, comparison and figures, from run files only.
* :mod:`stickslip.campaigns` – multi-run work over any model through one model registry:
  sweeps, trade studies, scenes, figure runs.
* :mod:`stickslip.cli` – the ``stickslip`` command.

Each floor imports only the floors below it; the two models do not import each other.

The functions a researcher needs sit here, at the package's face (docs/python.md):
:func:`run` a model by name, :func:`read_run` a run file, :func:`slip_events` and
:func:`slip_statistics` of a run, a V0 :func:`sweep`, a :func:`scene`, a :func:`calibration`
file, the registered :func:`models` and the :data:`OBSERVABLES` (from
:mod:`stickslip.campaigns.api`, imported when first used: ``import stickslip`` stays light).
"""

__version__ = "0.2.0"

_API = (
    "OBSERVABLES",
    "calibration",
    "models",
    "read_run",
    "run",
    "scene",
    "slip_events",
    "slip_statistics",
    "sweep",
    "write_run",
)
__all__ = ["__version__", *_API]


def __getattr__(name: str):
    if name in _API:
        from stickslip.campaigns import api

        return getattr(api, name)
    raise AttributeError(f"module 'stickslip' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
