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
"""

__version__ = "0.2.0"
