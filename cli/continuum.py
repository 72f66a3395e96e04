"""``stickslip constants``, ``continuum`` and ``sliding``: the continuum theory's closed
forms, its time runs (any registered in-process model) and its steady sliding state."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from stickslip.campaigns import registry
from stickslip.cli.options import (
    add_model_options,
    add_physics,
    json_ready,
    model_settings,
    physics,
    print_table,
)
from stickslip.continuum.parameters import ContinuumParameters, Noise
from stickslip.core.paper import NOISE_STEP
from stickslip.core.validation import ParameterError, in_range, one_of, positive, raise_problems

CONTINUUM_MODELS = tuple(
    name for name in registry.names(time_run=True) if not registry.get(name).separate_process
)


def cmd_constants(args: argparse.Namespace) -> int:
    from stickslip.continuum.analytic import summary
    from stickslip.continuum.stuck_state import stuck_threshold

    p = ContinuumParameters(**physics(args))
    rows = summary(p)
    rows["delta_stuck_threshold"] = stuck_threshold(p)
    if args.json:
        print(json.dumps(json_ready(rows), indent=2))
    else:
        print_table(rows)
    return 0


def noise_and_settings(args: argparse.Namespace, model: registry.Model) -> tuple[Noise, dict]:
    """The noise the noise options ask for, and the model's settings (README, "The noise"):
    ``--noise XI`` is XI per step of ``--dt`` (default 0.01), which a model that draws its
    noise per step then takes as fixed steps; ``--noise-rate R`` a rate; neither, the paper's."""
    if args.noise is not None and args.noise_rate is not None:
        raise ParameterError(["give --noise or --noise-rate, not both"])
    settings = model_settings(args, model.name)
    if args.noise is not None:
        step = settings.get("dt") or NOISE_STEP
        if model.noise_per_step:
            settings["dt"] = step
        return Noise.from_per_step(args.noise, step), settings
    if args.noise_rate is not None:
        return Noise(rate=args.noise_rate), settings
    return Noise.paper(), settings


def cmd_continuum(args: argparse.Namespace) -> int:
    from stickslip.core.progress import Progress
    from stickslip.core.runformat import write_run

    raise_problems(
        [
            one_of("model", args.model, CONTINUUM_MODELS),
            positive("t_end", args.t_end),
            in_range("seed", args.seed, 0, 2**63),
        ]
    )
    model = registry.get(args.model)
    p = ContinuumParameters(**physics(args))
    noise, given = noise_and_settings(args, model)
    settings = model.settings(given)
    out = Path(args.out)
    if out.is_dir():
        raise ParameterError([f"out = {str(out)!r} is a folder; give a file name (RUN.h5)"])
    progress = None if args.quiet else Progress(args.model)
    run = model.run(p, noise, settings, t_end=args.t_end, seed=args.seed, progress=progress)
    if progress is not None:
        progress.done()
    run.attrs["command"] = " ".join(["stickslip", *sys.argv[1:]])
    write_run(out, run)
    if not args.quiet:
        print(
            f"wrote {out} ({run.model}, {len(run.series.t)} samples, t_end = {args.t_end:g}, "
            f"{run.wall_time_s:.2f} s)"
        )
    return 0


def cmd_sliding(args: argparse.Namespace) -> int:
    from stickslip.continuum.sliding import leading_eigenvalue, stability_threshold, steady_sliding

    p = ContinuumParameters(**physics(args))
    state = steady_sliding(p, args.dy)
    lam = leading_eigenvalue(p, state)
    rows = {
        "V0": p.V0,
        "stress_ratio": state.stress_ratio,
        "sigma": state.sigma,
        "rho_surface": float(state.rho[0]),
        "leading_eigenvalue_real": lam.real,
        "leading_eigenvalue_imag": lam.imag,
        "stable": bool(lam.real < 0),
    }
    if args.threshold:
        rows["V0_stable_above"] = stability_threshold(p, dy=args.dy)
    if args.json:
        print(json.dumps(json_ready(rows), indent=2))
    else:
        print_table(rows)
    return 0


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    """Add ``constants``, ``continuum`` and ``sliding``."""
    c = sub.add_parser("constants", help="the theory's constants (C0, C1, sigma_slip, thresholds)")
    add_physics(c)
    c.add_argument("--json", action="store_true", help="print JSON")
    c.set_defaults(func=cmd_constants)

    r = sub.add_parser("continuum", help="run a continuum model: the PDE (Eqs. 1-6) and others")
    models = "; ".join(f"{n}: {registry.get(n).summary}" for n in CONTINUUM_MODELS)
    r.add_argument("--model", default="pde", help=f"{models} (default pde)")
    add_physics(r)
    noise = r.add_argument_group("noise (default: the paper's xi = 1e-6 per step of dt = 0.01)")
    noise.add_argument(
        "--noise",
        type=float,
        default=None,
        help="xi: the most subtracted from rho per node and step; fixed steps of --dt",
    )
    noise.add_argument(
        "--noise-rate",
        type=float,
        default=None,
        help="xi/dt per unit time [1/sqrt(d_p/g)]; adaptive steps unless --dt",
    )
    r.add_argument(
        "--t-end", type=float, default=500.0, help="end time [sqrt(d_p/g)] (default 500)"
    )
    add_model_options(r, CONTINUUM_MODELS)
    r.add_argument("--seed", type=int, default=0, help="seed of the noise (default 0)")
    r.add_argument("--out", required=True, help="run file to write (HDF5)")
    r.add_argument("--quiet", action="store_true", help="no progress or summary line")
    r.set_defaults(func=cmd_continuum)

    s = sub.add_parser("sliding", help="steady sliding state at V0 and its linear stability")
    add_physics(s)
    s.add_argument("--dy", type=float, default=registry.DY.default, help="grid spacing [d_p]")
    s.add_argument(
        "--threshold", action="store_true", help="also find the V0 where sliding turns stable"
    )
    s.add_argument("--json", action="store_true", help="print JSON")
    s.set_defaults(func=cmd_sliding)
