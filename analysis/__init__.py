"""Analysis of run files from any model: loading, slip events and their statistics.

* :func:`load_run` – the one loader: a run file to a typed :class:`stickslip.core.runformat.Run`.
* :mod:`stickslip.analysis.slips` – slip detection and statistics (``stickslip analyze``).
"""

from stickslip.core.runformat import Run, RunFileError
from stickslip.core.runformat import read_run as load_run

__all__ = ["load_run", "Run", "RunFileError"]
