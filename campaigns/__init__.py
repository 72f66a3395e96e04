"""Campaigns: work over many runs of any model, which it finds by name in one registry.

* :mod:`stickslip.campaigns.registry` – every model described once: name, parameters, how it
  runs into a run file, what it answers, its options.
* :mod:`stickslip.campaigns.sweep` (with :mod:`stickslip.campaigns.sweep_dask`) – V0 sweeps
  with continuation, resumable, on a process pool or a Dask cluster.
* :mod:`stickslip.campaigns.tradeoff`, :mod:`stickslip.campaigns.md_tradeoff` – what each knob
  that costs time buys: error against cost, continuum and MD.
* :mod:`stickslip.campaigns.scenes` – a question answered by the cheapest model that meets
  its tolerance.
* :mod:`stickslip.campaigns.figure_runs` – the runs behind the paper's figures.
"""
