"""The yield of the layer under gravity: the surface stress ratio |sigma|/m at which a layer
loaded quasi-statically by the spring first slides, on several packings, and where its slips
end (the layer's dynamic refreeze); beside the uniform cell's edges, for the calibration.

Each packing (``--seeds``) is the sliding scene's layer of the calibration (600 grains under
Lx = 30, about 20 d_p deep, m = 20), loaded from rest by a stiff spring (kappa = 10) at
V0 = 0.01: the stress ratio rises by kappa V0/m = 0.005 per time unit, about 2 % of the
layer's yield per slip duration. The runs are an ensemble (:mod:`stickslip.campaigns.
ensemble`, resumable); ``OUT/yield.json`` holds per packing the first slip's onset stress
ratio and every later slip's onset and end, their means with standard errors over the
packings (first onsets) and over all slips, the MD parameters, the wall time and how many
processes shared the cores; the runs are copied to ``OUT/seed*/``.

    python studies/layer_yield.py --runs runs/layer_yield --out data/layer_yield --cache runs/cache
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from stickslip.analysis.slips import detect_slips
from stickslip.analysis.statistics import summarize
from stickslip.campaigns.ensemble import EnsembleSpec, run_ensemble, segment_path
from stickslip.core.atomic import write_text_atomic
from stickslip.core.runformat import git_commit

LAYER = {"grains": 600, "Lx": 30.0, "m": 20.0, "kappa": 10.0, "V0": 0.01}
T_RUN = 150.0  # the first slip near t = 0.37 m/(kappa V0) = 74, then two or three more


def slips_of(run) -> dict:
    """A run's first onset and every slip's onset and end stress ratio |sigma|/m."""
    m, kappa = run.parameters["m"], run.parameters["kappa"]
    events = detect_slips(run)
    return {
        "first_onset": events[0].onset_stress_ratio if events else math.nan,
        "onsets": [e.onset_stress_ratio for e in events],
        "ends": [e.deflection_min * kappa / m for e in events if e.complete],
        "first_onset_t": events[0].onset if events else math.nan,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", default="runs/layer_yield", help="scratch folder (resumable)")
    parser.add_argument("--out", default="data/layer_yield", help="results folder")
    parser.add_argument("--seeds", type=int, default=5, help="packings (default 5)")
    parser.add_argument("--cache", default=None, help="packing cache folder")
    parser.add_argument("--jobs", type=int, default=None, help="runs at once (default: cores)")
    args = parser.parse_args(argv)
    seeds = tuple(range(1, args.seeds + 1))
    spec = EnsembleSpec(LAYER, seeds, T_RUN, cache=args.cache)
    load = os.getloadavg()[0]
    start = time.perf_counter()
    runs = run_ensemble(spec, args.runs, 1, jobs=args.jobs, say=print)
    wall = time.perf_counter() - start
    per_seed = {seed: slips_of(members[0]) for seed, members in runs.items()}
    first = [s["first_onset"] for s in per_seed.values()]
    onsets = [x for s in per_seed.values() for x in s["onsets"]]
    ends = [x for s in per_seed.values() for x in s["ends"]]
    out = Path(args.out)
    record = {
        "layer": LAYER,
        "t_run": T_RUN,
        "per_seed": {str(k): v for k, v in per_seed.items()},
        "first_onset": asdict(summarize(first)),
        "all_onsets": asdict(summarize(onsets)),
        "slip_ends": asdict(summarize(ends)),
        "md_parameters": runs[seeds[0]][0].parameters,
        "run_wall_time_s": {str(k): float(v[0].wall_time_s) for k, v in runs.items()},
        "study_wall_time_s": wall,
        "load_average_at_start": load,
        "command": "python studies/layer_yield.py " + " ".join(argv or []),
        "git_commit": git_commit(),
    }
    for seed in seeds:
        source = segment_path(Path(args.runs), seed, 0)
        target = segment_path(out, seed, 0)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(source, target)
    write_text_atomic(out / "yield.json", json.dumps(record, indent=1, default=float))
    f = summarize(first)
    print(
        f"first slip at |sigma|/m = {f.mean:.4f} +- {f.sem:.4f} over {f.n} packings "
        f"(each: {', '.join(f'{x:.3f}' for x in first)}); all onsets "
        f"{np.mean(onsets):.4f} ({len(onsets)}); slips end at {np.mean(ends):.4f} ({len(ends)})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
