"""The calibration file: the continuum constants fitted on MD runs, as TOML.

Layout (schema version 2; version 1 is the same without ``sliding_tolerance``,
``interval_95``, ``[undetermined]``, ``[covariance]`` and ``[gate]``, and still reads)::

    format = "stickslip-calibration"
    schema_version = 2
    sliding_tolerance = 1e-9        # rho's convention: static below 1 - tol of the limit

    [provenance]
    package_version = "0.2.0"
    git_commit = "..."
    created = "2026-01-01T00:00:00+00:00"

    [constants.rho_star]            # one table per constant of Eqs. 2-4
    value = 0.6
    standard_error = 0.004
    fit = "fluid_branch"            # the fit it came from
    reduced_chi2 = 1.1              # that fit's residual: reduced chi^2 ...
    rms = 0.009                     # ... and root mean square (data units)
    runs = ["runs/uniform_up_down.h5"]
    note = ""
    interval_95 = [0.2, 0.28]       # only for a constant that ended on a bound of its fit:
                                    # its one-sided 95 % interval (standard_error is nan)

    [derived.delta_c]               # optional: quantities derived from the constants
    ...                             # (the same fields)

    [undetermined.D]                # optional: constants the data could not determine
    reason = "..."                  # (the continuum keeps its default for them)

    [covariance]                    # optional: the constants' covariance matrix
    names = ["rho_star", "delta_star", "A", "mu_f", "q"]
    matrix = [[...], ...]           # symmetric, positive definite, in the order of names

    [gate.pde]                      # optional, per model: its steady sliding against the MD
    passed = true
    rms = 0.03                      # of sigma/m, over the runs
    chi2 = 12.0                     # sum of squared normalised differences ...
    dof = 12                        # ... over this many runs
    runs = ["runs/sliding-....h5"]
    note = "..."

The constants are those of :data:`CONSTANT_NAMES`, in the paper's units (lengths d_p, masses
m_p, times sqrt(d_p/g)): rho_star, delta_star, A (Eq. 2's reaction), D (d_p^2) and eps
(sqrt(d_p/g)) of Eq. 2, mu_f (m_p sqrt(g/d_p) per unit length) and q of Eq. 3. The text is
written here (no TOML writer is needed) and read back with :mod:`tomllib`; the file is
written atomically. The covariance gathers each fit's own block (constants of different fits
are taken as uncorrelated; D and eps are conditional on the constants held in their fits);
a file whose matrix is not positive definite is refused when read.
"""

from __future__ import annotations

import datetime as _dt
import math
import os
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from stickslip.core.atomic import write_text_atomic
from stickslip.core.runformat import git_commit, package_version
from stickslip.core.validation import ParameterError

FORMAT_NAME = "stickslip-calibration"
SCHEMA_VERSION = 2
READABLE_VERSIONS = (1, 2)
CONSTANT_NAMES = ("rho_star", "delta_star", "A", "D", "eps", "mu_f", "q")
"""The continuum parameters a calibration file may set (fields of ContinuumParameters)."""
NUMBER_FIELDS = ("value", "standard_error", "reduced_chi2", "rms")


@dataclass(frozen=True)
class CalibratedConstant:
    """One calibrated constant (or derived quantity) with its fit's residual and sources.

    Attributes
    ----------
    name : str
        The constant (one of :data:`CONSTANT_NAMES` for a constant).
    value, standard_error : float
        The estimate and its standard error, in the paper's units.
    fit : str
        Name of the fit it came from (e.g. "fluid_branch").
    reduced_chi2, rms : float
        That fit's reduced chi^2 and the root mean square of its residuals.
    runs : tuple of str
        The run files the fit used.
    note : str
        Free text (e.g. how the error was taken).
    """

    name: str
    value: float
    standard_error: float
    fit: str
    reduced_chi2: float
    rms: float
    runs: tuple[str, ...] = ()
    note: str = ""
    interval_95: tuple[float, float] | None = None


@dataclass(frozen=True)
class Gate:
    """The calibrated continuum's steady sliding held against MD runs no fit used.

    Attributes
    ----------
    passed : bool
        Whether the calibration passed (the rule is the campaign's, in ``note``).
    rms : float
        Root mean square of model - MD of the stress ratio sigma/m over the runs.
    chi2 : float
        Sum of the squared differences over their combined errors.
    dof : int
        The number of runs compared.
    runs : tuple of str
        The MD runs compared.
    note : str
        The rule and what failed.
    """

    passed: bool
    rms: float
    chi2: float
    dof: int
    runs: tuple[str, ...] = ()
    note: str = ""


@dataclass(frozen=True)
class Calibration:
    """A calibration file's content: constants, derived quantities and provenance; the
    constants' covariance (``covariance_names``, ``covariance``: None in version 1 files),
    the constants the data left undetermined (name -> reason), the gate of each model run
    with them (model name -> :class:`Gate`), and the sliding tolerance of the rho the
    constants were fitted to."""

    constants: dict[str, CalibratedConstant]
    derived: dict[str, CalibratedConstant] = field(default_factory=dict)
    provenance: dict[str, str] = field(default_factory=dict)
    covariance_names: tuple[str, ...] = ()
    covariance: np.ndarray | None = None
    undetermined: dict[str, str] = field(default_factory=dict)
    gates: dict[str, Gate] = field(default_factory=dict)
    sliding_tolerance: float = 1e-9


def _string(text: str) -> str:
    """A TOML basic string."""
    out = []
    for ch in str(text):
        if ch in '"\\':
            out.append("\\" + ch)
        elif ch == "\n":
            out.append("\\n")
        elif ch == "\t":
            out.append("\\t")
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _number(x: float) -> str:
    """A TOML float (repr is valid TOML, nan and inf included)."""
    return repr(float(x))


def _strings(items) -> str:
    return "[" + ", ".join(_string(r) for r in items) + "]"


def _entry(table: str, c: CalibratedConstant) -> list[str]:
    lines = [
        f"[{table}.{c.name}]",
        f"value = {_number(c.value)}",
        f"standard_error = {_number(c.standard_error)}",
        f"fit = {_string(c.fit)}",
        f"reduced_chi2 = {_number(c.reduced_chi2)}",
        f"rms = {_number(c.rms)}",
        f"runs = {_strings(c.runs)}",
        f"note = {_string(c.note)}",
    ]
    if c.interval_95 is not None:
        lines.append(f"interval_95 = [{_number(c.interval_95[0])}, {_number(c.interval_95[1])}]")
    return [*lines, ""]


def covariance_problem(names: tuple[str, ...], matrix: np.ndarray) -> str | None:
    """Why ``matrix`` is no covariance of the constants ``names`` (None when it is one):
    its shape, asymmetry, entries that are not finite, or not positive definite."""
    matrix = np.asarray(matrix, dtype=float)
    if matrix.shape != (len(names), len(names)):
        return f"covariance is {matrix.shape}, valid: ({len(names)}, {len(names)}) for its names"
    if not np.all(np.isfinite(matrix)):
        return "covariance has entries that are not finite numbers"
    if not np.allclose(matrix, matrix.T, rtol=1e-10, atol=0.0):
        return "covariance is not symmetric"
    smallest = float(np.linalg.eigvalsh(matrix).min()) if matrix.size else 1.0
    if not smallest > 0:
        return f"covariance is not positive definite (smallest eigenvalue {smallest:.3g})"
    return None


def calibration_text(
    constants: list[CalibratedConstant] | tuple[CalibratedConstant, ...],
    derived: list[CalibratedConstant] | tuple[CalibratedConstant, ...] = (),
    provenance: dict[str, str] | None = None,
    *,
    covariance: tuple[tuple[str, ...], np.ndarray] | None = None,
    undetermined: dict[str, str] | None = None,
    gates: dict[str, Gate] | None = None,
    sliding_tolerance: float = 1e-9,
) -> str:
    """The TOML text of a calibration file (see the module docstring for the layout).

    Raises
    ------
    ParameterError
        A constant not of :data:`CONSTANT_NAMES`, a name given twice, a derived name that is
        not a bare TOML key, a value that is not a finite number, or a covariance that is not
        one of the constants given (:func:`covariance_problem`).
    """
    problems = []
    if covariance is not None:
        names, matrix = tuple(covariance[0]), np.asarray(covariance[1], dtype=float)
        given = {c.name for c in constants}
        problems += [
            f"covariance names {n!r}, not a constant given" for n in names if n not in given
        ]
        problems.append(covariance_problem(names, matrix))
    problems += [
        f"undetermined {n!r} is not one of {', '.join(CONSTANT_NAMES)}"
        for n in (undetermined or {})
        if n not in CONSTANT_NAMES
    ]
    problems = [p for p in problems if p]
    for c in constants:
        if c.name not in CONSTANT_NAMES:
            problems.append(f"constant {c.name!r} is not one of {', '.join(CONSTANT_NAMES)}")
    for c in derived:
        if not c.name or not all(ch.isalnum() or ch in "_-" for ch in c.name):
            problems.append(f"derived {c.name!r}: valid names are letters, digits, _ and -")
    for group in (constants, derived):
        names = [c.name for c in group]
        problems += [
            f"{n!r} given {names.count(n)} times" for n in sorted(set(names)) if names.count(n) > 1
        ]
    for c in (*constants, *derived):
        if not math.isfinite(float(c.value)):
            problems.append(f"{c.name} value = {c.value!r} is not a finite number")
    if problems:
        raise ParameterError(problems)
    prov = provenance if provenance is not None else _provenance()
    lines = [
        "# Continuum constants of Eqs. 2-4 calibrated on MD runs (stickslip).",
        "# Units: lengths d_p, masses m_p, times sqrt(d_p/g).",
        f"format = {_string(FORMAT_NAME)}",
        f"schema_version = {SCHEMA_VERSION}",
        f"sliding_tolerance = {_number(sliding_tolerance)}",
        "",
        "[provenance]",
        *(f"{key} = {_string(value)}" for key, value in prov.items()),
        "",
    ]
    for c in constants:
        lines += _entry("constants", c)
    for c in derived:
        lines += _entry("derived", c)
    for name, reason in (undetermined or {}).items():
        lines += [f"[undetermined.{name}]", f"reason = {_string(reason)}", ""]
    if covariance is not None:
        rows = ",\n".join(
            "  [" + ", ".join(_number(x) for x in row) + "]" for row in np.asarray(covariance[1])
        )
        lines += [
            "[covariance]",
            f"names = {_strings(covariance[0])}",
            f"matrix = [\n{rows},\n]",
            "",
        ]
    for model, gate in (gates or {}).items():
        lines += [
            f"[gate.{model}]",
            f"passed = {'true' if gate.passed else 'false'}",
            f"rms = {_number(gate.rms)}",
            f"chi2 = {_number(gate.chi2)}",
            f"dof = {int(gate.dof)}",
            f"runs = {_strings(gate.runs)}",
            f"note = {_string(gate.note)}",
            "",
        ]
    return "\n".join(lines)


def _provenance() -> dict[str, str]:
    return {
        "package_version": package_version(),
        "git_commit": git_commit(),
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }


def write_calibration(
    path: str | os.PathLike,
    constants: list[CalibratedConstant] | tuple[CalibratedConstant, ...],
    derived: list[CalibratedConstant] | tuple[CalibratedConstant, ...] = (),
    **extra,
) -> Path:
    """Write a calibration file atomically, stamped with version, commit and time;
    ``extra``: the keyword arguments of :func:`calibration_text` (covariance, undetermined,
    gates, sliding_tolerance).

    Raises
    ------
    ParameterError
        As :func:`calibration_text`.
    """
    return write_text_atomic(Path(path), calibration_text(constants, derived, **extra))


def _constant(path: Path, table: str, name: str, entry) -> CalibratedConstant:
    where = f"{path}: {table}.{name}"
    if not isinstance(entry, dict):
        raise ParameterError([f"{where} is not a table"])
    problems = []
    numbers = {}
    for key in NUMBER_FIELDS:
        value = entry.get(key)
        if isinstance(value, bool) or not isinstance(value, int | float):
            problems.append(f"{where}.{key} = {value!r}; valid: a number")
        else:
            numbers[key] = float(value)
    if "value" in numbers and not math.isfinite(numbers["value"]):
        problems.append(f"{where}.value = {numbers['value']!r}; valid: a finite number")
    runs = entry.get("runs", [])
    if not isinstance(runs, list) or not all(isinstance(r, str) for r in runs):
        problems.append(f"{where}.runs = {runs!r}; valid: a list of file names")
    for key in ("fit", "note"):
        if not isinstance(entry.get(key, ""), str):
            problems.append(f"{where}.{key} = {entry[key]!r}; valid: a string")
    interval = entry.get("interval_95")
    if interval is not None and not (
        isinstance(interval, list)
        and len(interval) == 2
        and all(isinstance(x, int | float) and not isinstance(x, bool) for x in interval)
    ):
        problems.append(f"{where}.interval_95 = {interval!r}; valid: [low, high]")
    if problems:
        raise ParameterError(problems)
    return CalibratedConstant(
        name=name,
        fit=entry.get("fit", ""),
        runs=tuple(runs),
        note=entry.get("note", ""),
        interval_95=None if interval is None else (float(interval[0]), float(interval[1])),
        **numbers,
    )


def read_calibration(path: str | os.PathLike) -> Calibration:
    """Read a calibration file, checking its format and every entry.

    Raises
    ------
    ParameterError
        One line per problem, each naming the file: missing, not TOML, another format or
        version, an unknown constant, or an entry without a numeric value.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ParameterError([f"{path}: no such calibration file"]) from None
    except (OSError, UnicodeDecodeError) as err:
        raise ParameterError([f"{path}: cannot be read ({' '.join(str(err).split())})"]) from None
    except tomllib.TOMLDecodeError as err:
        raise ParameterError([f"{path}: not valid TOML ({' '.join(str(err).split())})"]) from None
    if data.get("format") != FORMAT_NAME:
        raise ParameterError([f"{path}: format = {data.get('format')!r}; valid: {FORMAT_NAME!r}"])
    if data.get("schema_version") not in READABLE_VERSIONS:
        valid = ", ".join(map(str, READABLE_VERSIONS))
        raise ParameterError(
            [f"{path}: schema_version = {data.get('schema_version')!r}; valid: {valid}"]
        )
    keys = ("constants", "derived", "provenance", "undetermined", "covariance", "gate")
    tables = {key: data.get(key, {}) for key in keys}
    bad = [f"{path}: {key} is not a table" for key, t in tables.items() if not isinstance(t, dict)]
    unknown = [
        f"{path}: unknown constant {name!r}; valid: {', '.join(CONSTANT_NAMES)}"
        for name in (tables["constants"] if isinstance(tables["constants"], dict) else {})
        if name not in CONSTANT_NAMES
    ]
    if bad or unknown:
        raise ParameterError(bad + unknown)
    constants = {n: _constant(path, "constants", n, e) for n, e in tables["constants"].items()}
    names, matrix = (), None
    if tables["covariance"]:
        names = tuple(tables["covariance"].get("names", ()))
        try:
            matrix = np.array(tables["covariance"].get("matrix"), dtype=float)
        except (TypeError, ValueError):
            matrix = np.full((0, 1), np.nan)
        problem = covariance_problem(names, matrix)
        if problem is None and not set(names) <= set(constants):
            problem = "covariance names constants the file does not hold"
        if problem:
            raise ParameterError([f"{path}: {problem}"])
    gates = {}
    for model, g in tables["gate"].items():
        try:
            gates[model] = Gate(
                passed=bool(g["passed"]),
                rms=float(g["rms"]),
                chi2=float(g["chi2"]),
                dof=int(g["dof"]),
                runs=tuple(g.get("runs", ())),
                note=str(g.get("note", "")),
            )
        except (KeyError, TypeError, ValueError) as err:
            raise ParameterError([f"{path}: gate.{model} is incomplete ({err})"]) from None
    return Calibration(
        constants=constants,
        derived={n: _constant(path, "derived", n, e) for n, e in tables["derived"].items()},
        provenance={k: str(v) for k, v in tables["provenance"].items()},
        covariance_names=names,
        covariance=matrix,
        undetermined={n: str(e.get("reason", "")) for n, e in tables["undetermined"].items()},
        gates=gates,
        sliding_tolerance=float(data.get("sliding_tolerance", 1e-9)),
    )


def at_sliding_tolerance(folder: str | os.PathLike, tolerance: float) -> Path:
    """The calibration file in ``folder`` (``*.toml``) fitted at ``tolerance``: the one whose
    ``sliding_tolerance`` equals it to 1e-12 relative.

    Raises
    ------
    ParameterError
        No such file in the folder (the tolerances it has are named), or more than one.
    """
    found = {}
    for path in sorted(Path(folder).glob("*.toml")):
        try:
            found[path] = read_calibration(path).sliding_tolerance
        except ParameterError:
            continue  # not a calibration file
    matches = [p for p, tol in found.items() if math.isclose(tol, tolerance, rel_tol=1e-12)]
    if len(matches) != 1:
        have = ", ".join(f"{tol:g} ({p.name})" for p, tol in found.items()) or "none"
        raise ParameterError(
            [
                f"sliding_tolerance = {tolerance:g}: {len(matches)} calibration files in "
                f"{folder} fitted at it; the folder has {have}"
            ]
        )
    return matches[0]


def draw_constants(
    values: dict[str, float],
    covariance: tuple[tuple[str, ...], np.ndarray] | None,
    bounded: dict[str, tuple[float, float]],
    n: int,
    seed: int,
    accept: Callable[[dict[str, float]], bool] = lambda constants: True,
    max_tries: int = 100,
) -> list[dict[str, float]]:
    """``n`` draws of the constants: those of the covariance from the multivariate normal
    about ``values``, those ``bounded`` (on a bound: a one-sided interval) uniformly in their
    interval, the rest held; a draw that ``accept`` refuses (outside a constant's range) is
    drawn again, up to ``max_tries`` times each.

    Raises
    ------
    ParameterError
        When ``max_tries`` draws in a row were refused.
    """
    rng = np.random.default_rng(seed)
    names, matrix = covariance if covariance is not None else ((), np.zeros((0, 0)))
    mean = np.array([values[name] for name in names])
    out = []
    while len(out) < n:
        for _ in range(max_tries):
            draw = dict(values)
            if names:
                draw.update(zip(names, rng.multivariate_normal(mean, matrix), strict=True))
            for name, (low, high) in bounded.items():
                draw[name] = float(rng.uniform(low, high))
            if accept(draw):
                out.append({k: float(v) for k, v in draw.items()})
                break
        else:
            raise ParameterError(
                [f"draws of the constants: {max_tries} in a row outside their ranges"]
            )
    return out


def read_constants(path: str | os.PathLike) -> dict[str, float]:
    """The calibrated constants as name -> value, for ``ContinuumParameters(**...)``.

    Raises
    ------
    ParameterError
        As :func:`read_calibration`.
    """
    return {name: c.value for name, c in read_calibration(path).constants.items()}
