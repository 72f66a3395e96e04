"""Throughput of MD ensembles: two packings at once against one after the other, and one
packing on two MPI ranks, measured side by side in one run (``stickslip md --seeds``).

Each configuration runs the same simulated time per seed in a fresh folder (the packings are
prepared first and not timed); the throughput is simulated time units of all seeds per wall
second, printed with its ratio to the sequential runs. The machine's load average is
printed, since other work on the cores changes every number.

    python bench/bench_ensemble.py --grains 1000 --Lx 33 --t-end 5 --repeats 2
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def timed(command: list[str]) -> float:
    """Wall time of a command [s] (it must succeed)."""
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed:\n{done.stderr[-2000:]}")
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grains", type=int, default=1000)
    parser.add_argument("--Lx", type=float, default=33.0)
    parser.add_argument("--t-end", type=float, default=5.0)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args(argv)
    base = [sys.executable, "-m", "stickslip", "md", "--quiet", "--V0", "0.1", "--kappa", "10"]
    base += ["--grains", str(args.grains), "--Lx", str(args.Lx), "--t-end", str(args.t_end)]
    with tempfile.TemporaryDirectory(prefix="bench-ensemble-") as tmp:
        work = Path(tmp)
        cache = ["--cache", str(work / "cache")]
        timed([*base, *cache, "--seeds", "2", "--t-end", "0.1", "--out", str(work / "warm")])
        configurations = {
            "2 seeds one after the other": (["--seeds", "2", "--jobs", "1"], 2),
            "2 seeds side by side": (["--seeds", "2", "--jobs", "2"], 2),
            "1 seed on 2 MPI ranks": (["--seeds", "1"], 1),
        }
        walls: dict[str, list[float]] = {name: [] for name in configurations}
        for repeat in range(args.repeats):
            for name, (extra, _) in configurations.items():
                out = work / f"{name.replace(' ', '_')}_{repeat}"
                walls[name].append(timed([*base, *cache, *extra, "--out", str(out)]))
    print(
        f"{args.grains} grains, Lx {args.Lx:g}, {args.t_end:g} time units per seed; "
        f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores"
    )
    sequential = None
    for name, (_, seeds) in configurations.items():
        wall = statistics.median(walls[name])
        throughput = seeds * args.t_end / wall
        sequential = sequential or throughput
        print(
            f"{name:<30} {wall:7.1f} s  {throughput:7.3f} time units/s  "
            f"{throughput / sequential:5.2f}x"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
