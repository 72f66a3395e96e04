"""Speed of the MD runs, measured side by side in one script (issue 3, acceptance "Speed").

(a) the orchestrated run (``stickslip md``: in-process LAMMPS, series every
    ``series_interval``, contacts and velocities every ``sample_interval``, profiles every
    ``profile_interval``, the run file written) against the same rendered shearing deck run bare
    by ``lmp -in`` with its outputs off: the ratio bare/orchestrated of wall times (target
    >= 0.9);
(b) the bare deck's atom-steps per second against LAMMPS's own ``bench/in.chute`` (32,000
    granular atoms, the same contact model) from the wheel, as a ratio;
(c) the speed-up of the orchestrated run from ``--np 2`` and from ``--threads 2``.

Runs alternate and repeat (``--repeats``); medians are printed. The packing is prepared (or
found in the cache) first and not timed. The machine's load average is printed, since other
work on the cores changes every number (OpenMP threads suffer most).

    python bench/bench_md.py --grains 1000 --t-end 10 --repeats 3 [--parallel np]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from orchestrate.cli import MD_OPTIONS
from orchestrate.decks import render_shear
from orchestrate.lammps_loader import load_lammps
from orchestrate.packing import ensure_packing, lmp_executable
from orchestrate.parameters import MDParameters
from stickslip.runformat import read_run

PERFORMANCE = re.compile(r"Performance:.*?([\d.]+) ([kMG]?)atom-step/s")
PREFIX = {"": 1.0, "k": 1e3, "M": 1e6, "G": 1e9}


def atom_steps_per_second(log: Path) -> float:
    """The last ``Performance: ... atom-step/s`` figure of a LAMMPS log."""
    value, prefix = PERFORMANCE.findall(log.read_text())[-1]
    return float(value) * PREFIX[prefix]


def timed(command: list[str], cwd: Path) -> float:
    """Wall time of a command [s] (it must succeed)."""
    start = time.perf_counter()
    done = subprocess.run(command, cwd=cwd, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed:\n{done.stderr[-2000:]}")
    return time.perf_counter() - start


def md_command(p: MDParameters, cache: Path, out: Path, *extra: str) -> list[str]:
    argv = [sys.executable, "-m", "stickslip.cli", "md", "--quiet", "--cache", str(cache)]
    for option, (attr, _, _) in MD_OPTIONS.items():
        if getattr(p, attr) is not None:
            argv += [option, repr(getattr(p, attr))]
    return [*argv, "--out", str(out), *extra]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grains", type=int, default=1000)
    parser.add_argument("--Lx", type=float, default=100.0)
    parser.add_argument("--t-end", type=float, default=2.0, help="sheared time per run")
    parser.add_argument("--V0", type=float, default=0.01)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cache", default=None, help="packing cache (default: stickslip's)")
    parser.add_argument(
        "--parallel",
        default="np,threads",
        help="which of (c) to measure: np, threads, both (np,threads) or none",
    )
    parser.add_argument("--json", default=None, help="also write the numbers to this file")
    args = parser.parse_args(argv)
    parallel = set(args.parallel.split(",")) - {"none"}
    if not parallel <= {"np", "threads"}:
        parser.error(f"--parallel {args.parallel!r}: give np, threads, np,threads or none")

    p = MDParameters(V0=args.V0, grains=args.grains, Lx=args.Lx, t_end=args.t_end)
    lmp = str(lmp_executable())
    mpirun = str(Path(sys.executable).parent / "mpirun")
    packing = ensure_packing(p, args.cache and Path(args.cache), announce=print)
    cache = packing.folder.parent
    if "threads" in parallel:
        ensure_packing(p, cache, threads=2, announce=print)
    bench_dir = Path(load_lammps().__file__).parent / "share" / "lammps" / "bench"
    load = os.getloadavg()
    print(
        f"grains {p.grains}, Lx {p.Lx:g}, {p.n_steps} steps (t_end {p.t_end:g}), "
        f"load average {load[0]:.2f} {load[1]:.2f}"
    )

    times: dict[str, list[float]] = {}
    rates: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory(prefix="bench-md-") as tmp:
        work = Path(tmp)
        (work / "in.bare").write_text(render_shear(p, str(packing.restart), outputs="none"))
        for name in ("in.chute", "data.chute"):
            shutil.copy(bench_dir / name, work / name)
        cases = {
            "bare": [lmp, "-in", "in.bare", "-log", "log.bare", "-screen", "none"],
            "orchestrated": md_command(p, cache, work / "run.h5"),
            "chute": [lmp, "-in", "in.chute", "-log", "log.chute", "-screen", "none"],
        }
        if "np" in parallel:
            cases["orchestrated_np2"] = md_command(p, cache, work / "np2.h5", "--np", "2")
            cases["bare_np2"] = [mpirun, "-np", "2", *cases["bare"][:-4]]
            cases["bare_np2"] += ["-log", "log.bare_np2", "-screen", "none"]
        if "threads" in parallel:
            cases["orchestrated_threads2"] = md_command(
                p, cache, work / "omp2.h5", "--threads", "2"
            )
        for _ in range(args.repeats):
            for name, command in cases.items():
                times.setdefault(name, []).append(timed(command, work))
                if name in ("bare", "chute", "bare_np2"):
                    log = work / f"log.{name}"
                    rates.setdefault(name, []).append(atom_steps_per_second(log))
                if name == "orchestrated":
                    run = read_run(work / "run.h5")
                    rates.setdefault("orchestrated_in_run_s", []).append(run.wall_time_s)

    med = {name: statistics.median(v) for name, v in times.items()}
    rate = {name: statistics.median(v) for name, v in rates.items()}
    result = {
        "grains": p.grains,
        "steps": p.n_steps,
        "load_average": load,
        "wall_s": med,
        "atom_steps_per_s": {k: rate[k] for k in ("bare", "chute", "bare_np2") if k in rate},
        "orchestrated_in_run_s": rate["orchestrated_in_run_s"],
        "a_bare_over_orchestrated": med["bare"] / med["orchestrated"],
        "b_bare_over_chute_atom_steps": rate["bare"] / rate["chute"],
        "time_unit_s_bare": med["bare"] / (p.n_steps * p.time_step),
    }
    if "np" in parallel:
        result["c_speedup_np2"] = med["orchestrated"] / med["orchestrated_np2"]
        result["c_speedup_bare_np2"] = med["bare"] / med["bare_np2"]
    if "threads" in parallel:
        result["c_speedup_threads2"] = med["orchestrated"] / med["orchestrated_threads2"]
    for name, value in med.items():
        print(f"  {name:<24s} {value:8.2f} s (median of {args.repeats})")
    for key, value in result.items():
        if key.startswith(("a_", "b_", "c_", "time_unit")):
            print(f"{key:<32s} {value:.3f}")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
