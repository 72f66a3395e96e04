"""The ground floor: what every model, the analysis and the campaigns share.

* :mod:`stickslip.core.runformat` – the one HDF5 run format (write atomically, read checked).
* :mod:`stickslip.core.validation` – parameter checks with one-line messages.
* :mod:`stickslip.core.paper` – the paper's numbers used as defaults (plate, noise, figure sets).
* :mod:`stickslip.core.grains` – the MD's particle types and depth bins, as run files use them.
* :mod:`stickslip.core.csvtable`, :mod:`stickslip.core.sweeptable`,
  :mod:`stickslip.core.tradetable` – the sweep and trade tables (CSV, written atomically).
* :mod:`stickslip.core.resources` – the package data: shipped scenes and trade tables.
* :mod:`stickslip.core.progress` – the progress display of long runs.
"""
