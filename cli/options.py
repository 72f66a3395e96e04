"""Option groups that several commands share, and the printing of results.

The physics options are the :class:`ContinuumParameters` fields (defaults: the paper's);
the model options are the settings the registered models declare
(:mod:`stickslip.campaigns.registry`), shown once each; the detection options are those of
:func:`stickslip.analysis.slips.slip_statistics`.
"""

from __future__ import annotations

import argparse
import math

from stickslip.analysis.slips import OSCILLATION_THRESHOLD
from stickslip.campaigns import registry
from stickslip.continuum.parameters import ContinuumParameters
from stickslip.core.validation import ParameterError

PHYSICS = {
    # option: (attribute, help)
    "--m": ("m", "plate mass per unit length m = M/Lx, Eq. 1 [m_p/d_p]"),
    "--kappa": ("kappa", "spring constant per unit length kappa = K/Lx, Eq. 1 [m_p g/d_p^2]"),
    "--V0": ("V0", "pulling speed, Eq. 1 [sqrt(g d_p)]"),
    "--eps": ("eps", "relaxation time epsilon of Eq. 2 [sqrt(d_p/g)]"),
    "--D": ("D", "diffusion constant D of Eq. 2 [d_p^2]"),
    "--A": ("A", "A of Eq. 2"),
    "--rho-star": ("rho_star", "rho_* of Eq. 2"),
    "--delta-star": ("delta_star", "delta_* of Eq. 2"),
    "--mu-f": ("mu_f", "viscosity coefficient mu_f of Eq. 3 [m_p sqrt(g/d_p)]"),
    "--q": ("q", "exponent q of Eq. 3"),
    "--V-tr": ("V_tr", "stick/slip switch velocity V_tr [sqrt(g d_p)]"),
    "--Ly": ("Ly", "depth of the modelled layer, y in [-Ly, 0] [d_p]"),
}


def add_physics(parser: argparse.ArgumentParser, leave_out: tuple[str, ...] = ()) -> None:
    defaults = ContinuumParameters()
    group = parser.add_argument_group("physics (defaults: the paper's, or --params FILE's)")
    for option, (attr, text) in PHYSICS.items():
        if attr in leave_out:
            continue
        group.add_argument(
            option,
            dest=attr,
            type=float,
            default=None,
            help=f"{text} (default {getattr(defaults, attr):g})",
        )
    add_params(group)


def add_backend(
    parser: argparse.ArgumentParser, what: str, cluster: bool = True, jobs: int | None = None
) -> None:
    """Where a campaign's runs go (:mod:`stickslip.campaigns.backend`): ``--jobs`` of the
    local process pool (default ``jobs``, None: the cores), and (``cluster``)
    ``--scheduler``, ``--workers`` of a Dask cluster; ``what`` names what runs at once
    (chains, runs, seeds)."""
    group = parser.add_argument_group(
        "where the runs go (default: a local process pool; a Dask cluster spreads them over "
        "machines)"
    )
    default = "the cores" if jobs is None else str(jobs)
    group.add_argument(
        "--jobs", type=int, default=jobs, help=f"process pool: {what} at once (default: {default})"
    )
    if not cluster:
        return
    group.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on a Dask cluster (pip install 'stickslip[cluster]'): 'local' starts one on "
        "this machine, else the scheduler's address (tcp://HOST:8786) of a cluster whose "
        "workers see the output folders at the same paths (default: none, the process pool)",
    )
    group.add_argument(
        "--workers",
        type=int,
        default=None,
        help="--scheduler local: worker processes (default: the cores)",
    )


def add_params(group) -> None:
    group.add_argument(
        "--params",
        default=None,
        metavar="FILE",
        help="a calibration file (stickslip calibrate): its constants replace the paper's; "
        "options given here win over both",
    )


def calibrated(args: argparse.Namespace) -> dict:
    """The constants of ``--params FILE`` (none without it)."""
    if getattr(args, "params", None) is None:
        return {}
    from stickslip.core.calibration_file import read_constants

    return read_constants(args.params)


def physics(args: argparse.Namespace, leave_out: tuple[str, ...] = ()) -> dict:
    """The physics: the paper's values, under ``--params FILE``'s constants, under the
    options given."""
    defaults = ContinuumParameters().as_dict()
    found = {**defaults, **calibrated(args)}
    for attr, _ in PHYSICS.values():
        if getattr(args, attr, None) is not None:
            found[attr] = getattr(args, attr)
    return {attr: value for attr, value in found.items() if attr not in leave_out}


def add_model_options(parser: argparse.ArgumentParser, models: tuple[str, ...]) -> None:
    """The settings of ``models`` as options (each name once; default: the model's)."""
    group = parser.add_argument_group("model settings (each applies to the models named)")
    seen: dict[str, list[str]] = {}
    options = {}
    for name in models:
        for option in registry.get(name).options:
            seen.setdefault(option.name, []).append(name)
            options.setdefault(option.name, option)
    for key, option in options.items():
        group.add_argument(
            option.flag,
            dest=f"setting_{key}",
            type=option.type,
            default=None,
            help=f"{option.help} ({', '.join(seen[key])}; default {option.default})",
        )


def model_settings(args: argparse.Namespace, model: str) -> dict:
    """The settings given as options, for ``model`` (refusing those it does not take)."""
    given = {
        key.removeprefix("setting_"): value
        for key, value in vars(args).items()
        if key.startswith("setting_") and value is not None
    }
    entry = registry.get(model)
    foreign = sorted(set(given) - entry.option_names)
    if foreign:
        valid = ", ".join(o.flag for o in entry.options) or "none"
        raise ParameterError(
            [
                f"{name} = {given[name]!r}: model {model!r} does not take it (its settings: "
                f"{valid})"
                for name in foreign
            ]
        )
    return given


def add_detection(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("slip detection (see analysis/slips.py)")
    g.add_argument("--method", default="velocity", help="velocity (default) or force")
    g.add_argument(
        "--v-on",
        type=float,
        default=None,
        help="slip starts at V >= v_on (default: the run's V_tr)",
    )
    g.add_argument(
        "--v-off",
        type=float,
        default=None,
        help="slip ends at V < v_off (default: the run's V_tr_off, else v_on)",
    )
    g.add_argument(
        "--merge-gap",
        type=float,
        default=None,
        help="events with less rest than this between them are one (chatter at V_tr; "
        "default 1 %% of the spring period, 0: none)",
    )
    g.add_argument("--min-duration", type=float, default=0.0, help="drop slips shorter than this")
    g.add_argument(
        "--smooth",
        type=float,
        default=0.0,
        help="running-mean window applied before detection (time units)",
    )
    g.add_argument(
        "--force-drop",
        type=float,
        default=None,
        help="method force: least drop of the spring force (default 0.01 m)",
    )
    g.add_argument(
        "--precursor-drop",
        type=float,
        default=0.01,
        help="rho at the plate leaving its stuck value by this marks the precursor",
    )
    g.add_argument("--skip", type=int, default=1, help="slips left out at the start (default 1)")
    g.add_argument(
        "--oscillation-threshold",
        type=float,
        default=OSCILLATION_THRESHOLD,
        help="a run that never re-sticks is 'oscillating sliding' above this relative "
        f"velocity fluctuation (default {OSCILLATION_THRESHOLD:g})",
    )


def detection(args: argparse.Namespace) -> dict:
    return {
        "method": args.method,
        "v_on": args.v_on,
        "v_off": args.v_off,
        "min_duration": args.min_duration,
        "smooth_window": args.smooth,
        "force_drop": args.force_drop,
        "precursor_drop": args.precursor_drop,
        "merge_gap": args.merge_gap,
    }


def print_table(rows: dict) -> None:
    width = max(len(k) for k in rows)
    for key, value in rows.items():
        if isinstance(value, float):
            value = f"{value:.6g}"
        print(f"{key:<{width}}  {value}")


def json_ready(obj):
    """``obj`` with non-finite floats as None (JSON has no nan)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: json_ready(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_ready(v) for v in obj]
    return obj
