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

``--statistics`` measures instead whether runs that part ways agree statistically
(:mod:`stickslip.analysis.agreement`): one scene in steady sliding (V0 = 1, kappa = 500) run
uninterrupted on one rank, stopped by SIGTERM half way and resumed (``--resume``), and on two
ranks; it prints the mean and spread of sigma and V after t = 5 with their standard errors,
the discrepancies in standard errors, and the wall times side by side (the speed-up of
``--np 2``).

    python bench/bench_md.py --grains 1000 --t-end 10 --repeats 3 [--parallel np]
    python bench/bench_md.py --statistics --grains 120 --Lx 40 --t-end 25
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import statistics as stats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from stickslip.analysis.agreement import discrepancy, window_statistics
from stickslip.core.runformat import read_run
from stickslip.orchestrate.decks import render_shear
from stickslip.orchestrate.lammps_loader import load_lammps
from stickslip.orchestrate.launch import options_for
from stickslip.orchestrate.packing import ensure_packing, lmp_executable
from stickslip.orchestrate.parameters import MDParameters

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
    return [*argv, *options_for(p), "--out", str(out), *extra]


def _stopped_half_way(command: list[str], run_file: Path, step: int) -> None:
    """Run ``command``, send it SIGTERM once a checkpoint at ``step`` or later exists."""
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    pattern = re.compile(re.escape(run_file.name) + r"\.(\d+)\.restart$")
    while proc.poll() is None:
        found = [pattern.match(f.name) for f in run_file.parent.iterdir()]
        if max((int(m.group(1)) for m in found if m), default=-1) >= step:
            proc.send_signal(signal.SIGTERM)
            break
        time.sleep(0.05)
    _, err = proc.communicate()
    if proc.returncode != 128 + signal.SIGTERM:
        raise RuntimeError(f"{' '.join(command)} was not stopped:\n{err.decode()[-2000:]}")


def statistics(p: MDParameters, cache: Path, t_min: float = 5.0) -> dict:
    """Run the scene ``p`` three ways and compare their statistics (see the docstring)."""
    with tempfile.TemporaryDirectory(prefix="bench-md-stats-") as tmp:
        work = Path(tmp)
        files = {name: work / f"{name}.h5" for name in ("one", "resumed", "two")}
        wall = {"one": timed(md_command(p, cache, files["one"]), work)}
        start = time.perf_counter()
        half = round(0.5 * p.n_steps)
        command = md_command(p, cache, files["resumed"], "--restart-every", str(p.n_sample))
        _stopped_half_way(command, files["resumed"], half)
        timed(md_command(p, cache, files["resumed"], "--resume", str(files["resumed"])), work)
        wall["resumed"] = time.perf_counter() - start
        wall["two"] = timed(md_command(p, cache, files["two"], "--np", "2"), work)
        runs = {name: read_run(path) for name, path in files.items()}
    resumed_at = float(runs["resumed"].attrs["resumed_at_t"][0])
    print(
        f"\nsliding scene: {p.grains} grains, Lx {p.Lx:g}, V0 {p.V0:g}, kappa {p.kappa:g}, "
        f"t_end {p.t_end:g}; window t >= {t_min:g}; resumed at t = {resumed_at:.3f}"
    )
    print(
        "| run | wall s | quantity | mean +- s.e. | spread +- s.e. | discrepancy (mean, spread) |"
    )
    print("|---|---|---|---|---|---|")
    result = {"wall_s": wall, "resumed_at_t": resumed_at, "t_min": t_min}
    for name in ("sigma", "V"):
        base = window_statistics(runs["one"], name, t_min)
        for label, run in runs.items():
            st = window_statistics(run, name, t_min)
            d = discrepancy(base, st) if label != "one" else (0.0, 0.0)
            result[f"{label}_{name}"] = {
                "mean": st.mean.mean,
                "sem": st.mean.sem,
                "spread": st.spread.mean,
                "spread_sem": st.spread.sem,
                "discrepancy": d,
            }
            print(
                f"| {label} | {wall[label]:.1f} | {name} | {st.mean.mean:.4g} +- "
                f"{st.mean.sem:.2g} | {st.spread.mean:.4g} +- {st.spread.sem:.2g} | "
                f"{d[0]:.2f}, {d[1]:.2f} |"
            )
    result["speedup_np2"] = wall["one"] / wall["two"]
    print(f"speed-up of --np 2 (wall, this scene): {result['speedup_np2']:.2f}")
    return result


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
    parser.add_argument(
        "--statistics",
        action="store_true",
        help="compare one rank, a resumed run and two ranks statistically (sliding scene)",
    )
    args = parser.parse_args(argv)
    if args.statistics:
        p = MDParameters(grains=args.grains, Lx=args.Lx, V0=1.0, kappa=500.0, t_end=args.t_end)
        packing = ensure_packing(p, args.cache and Path(args.cache), announce=print)
        result = statistics(p, packing.folder.parent)
        if args.json:
            Path(args.json).write_text(json.dumps(result, indent=2))
        return 0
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

    med = {name: stats.median(v) for name, v in times.items()}
    rate = {name: stats.median(v) for name, v in rates.items()}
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
