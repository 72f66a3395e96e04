"""Speed of ``stickslip md`` against a plain deck of the same physics, per simulated time unit.

For each number of MPI ranks in ``--np`` (default 1 and 2) the script runs, alternating and
repeating (``--repeats``), at the same time step:

``plain``
    the shearing deck rendered with ``outputs="series"`` (the same packing, contact model,
    rigid plate on ``fix spring`` and driver; the plate's series written by ``fix print`` every
    ``series_interval``, thermo every ``sample_interval``, nothing else) run by ``lmp -in``
    (``mpirun -np N lmp -in``);
``md``
    ``stickslip md`` of this checkout (chunks of one contact sample, the series, contacts and
    velocities read in-process, the profiles, the final checkpoint and the run file);
``before``
    with ``--before REF``: ``stickslip md`` of the git commit REF of this repository (laid out
    as a package in a temporary folder from ``git archive REF`` and put first on
    ``PYTHONPATH``), so that the cost before a change is measured in the same run.

Each runs for ``t_end/3`` and for ``t_end``; the cost per time unit is the difference of the
two wall times over the difference of the lengths, so the start-up (Python and LAMMPS,
reading the packing, the final checkpoint and run file) drops out. Printed per configuration,
medians over the repeats: wall and CPU seconds per time unit and their ratio to ``plain``
(taken within each repeat; its range over the repeats in square brackets); the same for the
time in the run alone (LAMMPS's loop for ``plain``, the run file's ``wall_time_s`` for ``md``:
from reading the deck to the final checkpoint, without the process's start-up and MPI launch,
whose jitter a loaded machine makes large); and where the time goes: LAMMPS's own loop
(``Loop time`` of the log; the run file's ``lammps_run_time_s`` for ``md``), the rest of the
wall time per time unit, the time outside LAMMPS's ``run`` commands per chunk
(``wall_time_s - lammps_run_time_s`` of the run file over the chunks: Python's work, and the
contact computes that reading them invokes), and the start-up. The machine's load average is
printed before and after, since other work on the cores changes every number; CPU times (of
the process and its children) suffer less from it than wall times.

``--instructions`` counts instead the instructions each run executes (valgrind's cachegrind,
its child processes included; one rank, one run per case, about 25 times slower than a run),
which other work on the machine does not change: the cost per time unit and its ratio to
``plain`` without the noise of a shared machine.

``--statistics`` measures instead whether runs that part ways agree statistically
(:mod:`stickslip.analysis.agreement`): one scene in steady sliding (V0 = 1, kappa = 500) run
uninterrupted on one rank, stopped by SIGTERM half way and resumed (``--resume``), and on two
ranks; it prints the mean and spread of sigma and V after t = 5 with their standard errors,
the discrepancies in standard errors, and the wall times side by side (the speed-up of
``--np 2``).

    python bench/bench_md.py --grains 3000 --t-end 3 --repeats 3 --np 1 2 [--before REF]
    python bench/bench_md.py --instructions --grains 3000 --t-end 1.44 --np 1 --repeats 1 \
        [--before REF]
    python bench/bench_md.py --statistics --grains 120 --Lx 40 --t-end 25
"""

from __future__ import annotations

import argparse
import io
import json
import math
import os
import re
import resource
import shutil
import signal
import statistics as stats
import subprocess
import sys
import tarfile
import tempfile
import time
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

from stickslip.analysis.agreement import discrepancy, window_statistics
from stickslip.cli.md import options_for
from stickslip.core.runformat import read_run
from stickslip.orchestrate.decks import render_shear
from stickslip.orchestrate.packing import ensure_packing, lmp_executable
from stickslip.orchestrate.parameters import MDParameters

LOOP_TIME = re.compile(r"^Loop time of ([\d.eE+-]+) on", re.MULTILINE)
INSTRUCTION_REFS = re.compile(r"I\s+refs:\s+([\d,]+)")
CACHEGRIND = [
    "valgrind",
    "--tool=cachegrind",
    "--cache-sim=no",
    "--cachegrind-out-file=/dev/null",
    "--trace-children=yes",
]
REPOSITORY = Path(__file__).resolve().parents[1]
SHORT = 1.0 / 3.0  # the short run's length, a fraction of t_end
RATIOS = {  # each ratio to plain: the cost it compares
    "wall": "wall_s_per_tu",
    "cpu": "cpu_s_per_tu",
    "in_run": "in_run_s_per_tu",
    "instructions": "instructions_1e9_per_tu",
}


@dataclass(frozen=True)
class Timing:
    """One run: wall and CPU time [s] (CPU of all its processes: every rank), LAMMPS's loop
    time [s], the time in the run [s] (the loop for the plain deck; the run file's
    ``wall_time_s`` for ``stickslip md``), the chunks it ran, and with ``--instructions`` the
    instructions executed (then the times are valgrind's)."""

    wall: float
    cpu: float
    loop: float
    in_run: float = math.nan
    chunks: int = 0
    instructions: float = math.nan


def timed(command: list[str], cwd: Path, env: dict | None = None) -> tuple[float, float]:
    """Wall and CPU time of a command [s] (it must succeed); CPU of all its processes."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(command, cwd=cwd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise RuntimeError(
            f"{' '.join(command)} failed (exit status {done.returncode}):\n{done.stderr[-2000:]}"
        )
    cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    return wall, cpu


def md_command(p: MDParameters, cache: Path, out: Path, *extra: str) -> list[str]:
    argv = [sys.executable, "-m", "stickslip.cli", "md", "--quiet", "--cache", str(cache)]
    return [*argv, *options_for(p), "--out", str(out), *extra]


def counted(command: list[str], cwd: Path, env: dict | None = None) -> float:
    """Instructions that a command and its child processes execute (valgrind's cachegrind,
    no cache simulation): unlike times, the same whatever else runs on the cores."""
    with tempfile.TemporaryDirectory(prefix="bench-md-valgrind-") as logs:
        try:
            timed([*CACHEGRIND, f"--log-file={logs}/%p", *command], cwd, env)
        except RuntimeError as err:
            said = "".join(log.read_text()[-1000:] for log in Path(logs).iterdir())
            raise RuntimeError(f"{err}\nvalgrind:\n{said}") from None
        return sum(
            float(refs.replace(",", ""))
            for log in Path(logs).iterdir()
            for refs in INSTRUCTION_REFS.findall(log.read_text())
        )


def package_at(ref: str, folder: Path) -> Path:
    """The stickslip package of commit ``ref`` of this repository, laid out under ``folder``
    as an installed package would be (the root folders mapped by ``pyproject.toml``); the
    folder to put first on ``PYTHONPATH``."""
    archive = subprocess.run(
        ["git", "-C", str(REPOSITORY), "archive", ref], capture_output=True, check=True
    ).stdout
    source = folder / "source"
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(source, filter="data")
    setup = tomllib.loads((source / "pyproject.toml").read_text())["tool"]["setuptools"]
    site = folder / "site"
    for package, where in setup["package-dir"].items():
        shutil.copytree(source / where, site.joinpath(*package.split(".")), dirs_exist_ok=True)
    return site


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
        wall = {"one": timed(md_command(p, cache, files["one"]), work)[0]}
        start = time.perf_counter()
        half = round(0.5 * p.n_steps)
        command = md_command(p, cache, files["resumed"], "--restart-every", str(p.n_sample))
        _stopped_half_way(command, files["resumed"], half)
        timed(md_command(p, cache, files["resumed"], "--resume", str(files["resumed"])), work)
        wall["resumed"] = time.perf_counter() - start
        wall["two"] = timed(md_command(p, cache, files["two"], "--np", "2"), work)[0]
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


def run_once(kind: str, p: MDParameters, ranks: int, work: Path, setup: dict) -> Timing:
    """Run ``kind`` (plain, md or before) of ``p`` on ``ranks`` MPI ranks in ``work``.

    ``setup`` holds ``restart`` (the packing's restart file), ``cache`` (the packing cache),
    ``before`` (the older code's package folder, or None) and ``instructions`` (count them
    under valgrind instead of timing the run).
    """

    def execute(command: list[str], env: dict | None = None) -> tuple[float, float, float]:
        if setup["instructions"]:
            return math.nan, math.nan, counted(command, work, env)
        return *timed(command, work, env), math.nan

    name = f"{kind}-np{ranks}-{p.n_steps}"
    if kind == "plain":
        deck, log = work / f"in.{name}", work / f"log.{name}"
        deck.write_text(render_shear(p, str(setup["restart"]), outputs="series"))
        command = [str(lmp_executable()), "-in", deck.name, "-log", log.name, "-screen", "none"]
        if ranks > 1:
            command = [str(Path(sys.executable).parent / "mpirun"), "-np", str(ranks), *command]
        wall, cpu, instructions = execute(command)
        loop = float(LOOP_TIME.findall(log.read_text())[-1])
        return Timing(wall, cpu, loop, loop, instructions=instructions)
    env = None
    if kind == "before":
        path = [str(setup["before"]), os.environ.get("PYTHONPATH", "")]
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, path))}
    out = work / f"{name}.h5"
    wall, cpu, instructions = execute(md_command(p, setup["cache"], out, "--np", str(ranks)), env)
    run = read_run(out)
    chunks = -(-p.n_steps // p.n_sample)
    loop = float(run.attrs["lammps_run_time_s"])
    return Timing(wall, cpu, loop, run.wall_time_s, chunks, instructions)


def per_time_unit(short: Timing, long: Timing, t_short: float, t_long: float) -> dict:
    """The costs of one repeat: per time unit from the two lengths, the start-up, and the
    time outside LAMMPS's runs per chunk (``md``, ``before``)."""
    span = t_long - t_short
    wall = (long.wall - short.wall) / span
    loop = (long.loop - short.loop) / span
    found = {
        "wall_s_per_tu": wall,
        "cpu_s_per_tu": (long.cpu - short.cpu) / span,
        "in_run_s_per_tu": (long.in_run - short.in_run) / span,
        "loop_s_per_tu": loop,
        "rest_s_per_tu": wall - loop,
        "startup_s": short.wall - t_short * wall,
    }
    if long.chunks:
        outside = (long.in_run - long.loop) - (short.in_run - short.loop)
        found["outside_runs_ms_per_chunk"] = 1e3 * outside / (long.chunks - short.chunks)
    if not math.isnan(long.instructions):
        per_tu = 1e-9 * (long.instructions - short.instructions) / span
        found["instructions_1e9_per_tu"] = per_tu
        found["instructions_1e9_startup"] = 1e-9 * short.instructions - t_short * per_tu
    return found


def overhead(p: MDParameters, ranks: list[int], repeats: int, setup: dict) -> dict:
    """Time plain, md (and before) at two lengths on each number of ranks; the medians."""
    kinds = ["plain", "md"] + (["before"] if setup["before"] is not None else [])
    lengths = (replace(p, t_end=SHORT * p.t_end), p)
    t_short, t_long = (q.n_steps * q.time_step for q in lengths)
    found: dict[tuple[str, int], list[dict]] = {}
    with tempfile.TemporaryDirectory(prefix="bench-md-") as tmp:
        for _ in range(repeats):
            for n in ranks:
                times = {
                    (kind, q.n_steps): run_once(kind, q, n, Path(tmp), setup)
                    for q in lengths
                    for kind in kinds
                }
                for kind in kinds:
                    short, long = (times[kind, q.n_steps] for q in lengths)
                    costs = per_time_unit(short, long, t_short, t_long)
                    plain = found[("plain", n)][-1] if kind != "plain" else costs
                    for what, key in RATIOS.items():
                        if key in costs:
                            costs[f"{what}_ratio"] = costs[key] / plain[key]
                    found.setdefault((kind, n), []).append(costs)
    result: dict = {"t_short": t_short, "t_long": t_long}
    for (kind, n), rows in found.items():
        row = {key: stats.median(r[key] for r in rows) for key in rows[0]}
        for what in RATIOS:
            if f"{what}_ratio" in row:
                row[f"{what}_ratio_range"] = [min(r[f"{what}_ratio"] for r in rows)]
                row[f"{what}_ratio_range"].append(max(r[f"{what}_ratio"] for r in rows))
        result[f"{kind}_np{n}"] = row
    return result


def print_overhead(result: dict, ranks: list[int], instructions: bool) -> None:
    if instructions:
        columns = (
            ("instructions_1e9_per_tu", "instructions 1e9/tu", ".3f"),
            ("instructions_ratio", "ratio", ".4f"),
            ("instructions_1e9_startup", "start-up 1e9", ".2f"),
        )
    else:
        columns = (
            ("wall_s_per_tu", "wall s/tu", ".3f"),
            ("wall_ratio", "ratio", ".3f"),
            ("cpu_s_per_tu", "CPU s/tu", ".3f"),
            ("cpu_ratio", "CPU ratio", ".3f"),
            ("in_run_s_per_tu", "in-run s/tu", ".3f"),
            ("in_run_ratio", "in-run ratio", ".3f"),
            ("loop_s_per_tu", "LAMMPS loop s/tu", ".3f"),
            ("rest_s_per_tu", "rest s/tu", ".3f"),
            ("outside_runs_ms_per_chunk", "outside runs ms/chunk", ".1f"),
            ("startup_s", "start-up s", ".2f"),
        )
    print("| ranks | run | " + " | ".join(title for _, title, _ in columns) + " |")
    print("|---|---|" + "---|" * len(columns))
    for n in ranks:
        for kind in ("plain", "md", "before"):
            row = result.get(f"{kind}_np{n}")
            if row is None:
                continue
            cells = [format(row[key], spec) if key in row else "" for key, _, spec in columns]
            for k, (key, _, spec) in enumerate(columns):
                low, high = row.get(f"{key}_range", (row.get(key), row.get(key)))
                if key.endswith("_ratio") and kind != "plain" and low != high:
                    cells[k] += f" [{low:{spec}}, {high:{spec}}]"
            print(f"| {n} | {kind} | " + " | ".join(cells) + " |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grains", type=int, default=3000)
    parser.add_argument("--Lx", type=float, default=100.0)
    parser.add_argument("--t-end", type=float, default=3.0, help="the longer run's length")
    parser.add_argument("--V0", type=float, default=0.01)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--np", type=int, nargs="+", default=[1, 2], help="MPI ranks")
    parser.add_argument("--before", default=None, help="also time the code of this git commit")
    parser.add_argument("--cache", default=None, help="packing cache (default: stickslip's)")
    parser.add_argument("--json", default=None, help="also write the numbers to this file")
    parser.add_argument(
        "--instructions",
        action="store_true",
        help="count the instructions under valgrind instead of timing (one rank, one repeat)",
    )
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
    else:
        p = MDParameters(V0=args.V0, grains=args.grains, Lx=args.Lx, t_end=args.t_end)
        if args.instructions and (args.np != [1] or args.repeats != 1):
            parser.error("--instructions counts one run per case: give --np 1 --repeats 1")
        packing = ensure_packing(p, args.cache and Path(args.cache), announce=print)
        with tempfile.TemporaryDirectory(prefix="bench-md-before-") as tmp:
            setup = {
                "restart": packing.restart,
                "cache": packing.folder.parent,
                "before": None if args.before is None else package_at(args.before, Path(tmp)),
                "instructions": args.instructions,
            }
            load = os.getloadavg()
            print(
                f"grains {p.grains}, Lx {p.Lx:g}, V0 {p.V0:g}, dt {p.time_step:.4g}, runs of "
                f"{SHORT * p.t_end:g} and {p.t_end:g} time units, {args.repeats} repeats, "
                f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}"
                + (f"; before: {args.before}" if args.before else "")
            )
            result = overhead(p, args.np, args.repeats, setup)
        load_after = os.getloadavg()
        result |= {"grains": p.grains, "dt": p.time_step, "load_average": [load, load_after]}
        print_overhead(result, args.np, args.instructions)
        print(
            f"load average after {load_after[0]:.2f} {load_after[1]:.2f} {load_after[2]:.2f}; "
            "ratio: to plain on as many ranks, per repeat; medians"
        )
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
