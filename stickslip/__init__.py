"""stickslip: stick-slip friction of a sheared granular layer under a spring-pulled plate.

The package ``stickslip`` holds what the three models share: the run format
(:mod:`stickslip.runformat`), parameter checks (:mod:`stickslip.validation`) and the
command line (:mod:`stickslip.cli`). The models live in ``continuum`` (the paper's Eqs. 1–10)
and ``orchestrate`` (LAMMPS molecular dynamics); ``analysis`` reads run files.
"""

__version__ = "0.1.0"
