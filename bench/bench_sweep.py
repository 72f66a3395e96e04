"""Wall time of V0 sweeps (issue 4 target: reduced model, 40 V0 x 2 directions, < 1 minute).

python bench/bench_sweep.py [--model reduced|pde] [--points 40] [--jobs N]
                            [--scheduler local|ADDRESS --workers N]

Without --scheduler the chains run in the local process pool; with it, each point is a task
on a Dask cluster (``local``: started here, its start-up included in the time).
"""

from __future__ import annotations

import argparse
import tempfile
import time

from stickslip.campaigns.sweep import SweepSpec, parse_range, run_sweep


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="reduced")
    parser.add_argument("--points", type=int, default=40)
    parser.add_argument("--jobs", type=int, default=None)
    parser.add_argument("--scheduler", default=None, help="local or a Dask scheduler address")
    parser.add_argument("--workers", type=int, default=None, help="--scheduler local: workers")
    args = parser.parse_args()
    spec = SweepSpec(
        model=args.model,
        V0=tuple(parse_range(f"0.001:0.3:{args.points}", True)),
        kappas=(2.7,),
        direction="both",
    )
    backend = (
        f"process pool, jobs = {args.jobs or 'cores'}"
        if args.scheduler is None
        else f"Dask {args.scheduler}" + (f", {args.workers} workers" if args.workers else "")
    )
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        rows = run_sweep(
            spec,
            folder,
            jobs=args.jobs,
            progress=False,
            scheduler=args.scheduler,
            workers=args.workers,
        )
        wall = time.perf_counter() - start
    print(
        f"{args.model} sweep, {len(rows)} points (V0 0.001..0.3, up and down, kappa 2.7), "
        f"{backend}: {wall:.1f} s wall (target for reduced, 80 points: < 60 s)"
    )


if __name__ == "__main__":
    main()
