"""The one HDF5 run format that every model writes and every analysis reads.

Layout of a run file (schema version 1; all quantities per unit plate length, in the
paper's units: lengths d_p, times sqrt(d_p/g), velocities sqrt(g d_p), stresses and forces
m_p g/d_p):

``/`` attributes
    ``format`` = "stickslip-run", ``schema_version``, ``model`` ("pde", "reduced", "md"),
    ``seed``, ``package_version``, ``git_commit``, ``created`` (UTC, ISO 8601),
    ``wall_time_s``, ``complete``, ``parameters_json`` (every parameter, JSON), and any
    model-specific extras (e.g. ``n_steps``).
``/parameters``
    the same parameters as one attribute each (null values left out).
``/series``
    ``t``, ``x`` (plate position from its start), ``V`` (plate velocity), ``sigma`` (shear
    stress on the plate, negative when it resists), ``F`` (spring force on the plate,
    positive forward), ``Delta`` (spring deflection V0 t - x); optional extras such as
    ``phase`` (0 stick, 1 slip), ``xi`` (front depth of the reduced model), ``rho_surface``
    (rho at the plate, PDE) or ``plate_height`` (MD). Each dataset
    has ``units`` and ``description`` attributes.
``/profiles`` (optional)
    ``y`` (depth, 0 at the plate, negative below), ``t`` (snapshot times), ``rho`` and
    ``v`` of shape (len(t), len(y)).
``/final_state`` (optional)
    the model's state at the end of the run, from which another run can continue (a V0
    sweep): for the PDE ``rho``, ``Delta``, ``V``; for the reduced model ``Delta``, ``V``,
    ``xi``.

Files are written to a temporary name in the same folder and renamed when complete, so a
failed or interrupted write leaves no file under the final name.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

FORMAT_NAME = "stickslip-run"
SCHEMA_VERSION = 1
MODELS = ("pde", "reduced", "md")

SERIES_FIELDS = {
    "t": ("sqrt(d_p/g)", "time"),
    "x": ("d_p", "plate position from its start"),
    "V": ("sqrt(g d_p)", "plate velocity dx/dt"),
    "sigma": ("m_p g/d_p", "shear stress on the plate per unit length (< 0 resists)"),
    "F": ("m_p g/d_p", "spring force on the plate per unit length, kappa*Delta"),
    "Delta": ("d_p", "spring deflection V0*t - x (> 0 pulls forward)"),
}
EXTRA_UNITS = {
    "phase": ("1", "0 = stick, 1 = slip"),
    "xi": ("d_p", "depth of the fluidisation front (reduced model)"),
    "plate_height": ("d_p", "height of the plate's centre of mass (MD)"),
    "rho_surface": ("1", "order parameter at the plate, y = 0 (PDE)"),
}
PROFILE_FIELDS = {
    "y": ("d_p", "depth; 0 at the plate, negative below"),
    "t": ("sqrt(d_p/g)", "snapshot times"),
    "rho": ("1", "order parameter rho(t, y)"),
    "v": ("sqrt(g d_p)", "horizontal velocity v(t, y)"),
}


class RunFileError(ValueError):
    """A file is not a readable stickslip run file; the message says why."""


@dataclass
class Series:
    """Time series of the plate and the spring (see the module docstring for units)."""

    t: np.ndarray
    x: np.ndarray
    V: np.ndarray
    sigma: np.ndarray
    F: np.ndarray
    Delta: np.ndarray
    extra: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass
class Profiles:
    """Depth profiles: rho and v have shape (len(t), len(y))."""

    y: np.ndarray
    t: np.ndarray
    rho: np.ndarray
    v: np.ndarray


@dataclass
class Run:
    """One run of any model, as stored in a run file."""

    model: str
    parameters: dict
    series: Series
    profiles: Profiles | None = None
    seed: int | None = None
    wall_time_s: float = float("nan")
    package_version: str = ""
    git_commit: str = ""
    created: str = ""
    complete: bool = True
    attrs: dict = field(default_factory=dict)
    final_state: dict[str, np.ndarray] | None = None


def package_version() -> str:
    from stickslip import __version__

    return __version__


def git_commit() -> str:
    """The commit of the source tree this code runs from ('' outside a git checkout)."""
    here = Path(__file__).resolve().parent
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5
        )
        if sha.returncode != 0:
            return ""
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=5,
        )
        return sha.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return ""


def stamp_provenance(run: Run) -> Run:
    """Fill in version, commit and creation time if they are empty."""
    run.package_version = run.package_version or package_version()
    run.git_commit = run.git_commit or git_commit()
    run.created = run.created or _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    return run


def _write_dataset(group: h5py.Group, name: str, data: np.ndarray, units: str, text: str):
    ds = group.create_dataset(name, data=np.asarray(data), compression="gzip", compression_opts=4)
    ds.attrs["units"] = units
    ds.attrs["description"] = text


def write_run(path: str | os.PathLike, run: Run) -> Path:
    """Write ``run`` to ``path`` atomically (temporary name, then rename)."""
    if run.model not in MODELS:
        raise ValueError(f"model = {run.model!r} is not one of {', '.join(MODELS)}")
    stamp_provenance(run)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with h5py.File(tmp, "w") as h5:
            h5.attrs["format"] = FORMAT_NAME
            h5.attrs["schema_version"] = SCHEMA_VERSION
            h5.attrs["model"] = run.model
            h5.attrs["seed"] = -1 if run.seed is None else int(run.seed)
            h5.attrs["package_version"] = run.package_version
            h5.attrs["git_commit"] = run.git_commit
            h5.attrs["created"] = run.created
            h5.attrs["wall_time_s"] = float(run.wall_time_s)
            h5.attrs["complete"] = bool(run.complete)
            h5.attrs["parameters_json"] = json.dumps(run.parameters, sort_keys=True)
            for key, value in run.attrs.items():
                h5.attrs[key] = value
            pars = h5.create_group("parameters")
            for key, value in run.parameters.items():
                if value is not None:
                    pars.attrs[key] = value
            series = h5.create_group("series")
            for name, (units, text) in SERIES_FIELDS.items():
                _write_dataset(series, name, getattr(run.series, name), units, text)
            for name, data in run.series.extra.items():
                units, text = EXTRA_UNITS.get(name, ("", name))
                _write_dataset(series, name, data, units, text)
            if run.profiles is not None:
                prof = h5.create_group("profiles")
                for name, (units, text) in PROFILE_FIELDS.items():
                    _write_dataset(prof, name, getattr(run.profiles, name), units, text)
            if run.final_state is not None:
                state = h5.create_group("final_state")
                for name, value in run.final_state.items():
                    state.create_dataset(name, data=np.asarray(value))
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def _attr(h5: h5py.File, name: str, default=None):
    value = h5.attrs.get(name, default)
    if isinstance(value, bytes):
        value = value.decode()
    if isinstance(value, np.generic):
        value = value.item()
    return value


def read_run(path: str | os.PathLike) -> Run:
    """Read a run file, checking its format, version and required datasets.

    Raises
    ------
    RunFileError
        If the file is missing, not HDF5, truncated, of another format or version, or lacks
        a required dataset.
    """
    path = Path(path)
    if not path.exists():
        raise RunFileError(f"{path}: no such file")
    try:
        with h5py.File(path, "r") as h5:
            if _attr(h5, "format") != FORMAT_NAME:
                raise RunFileError(f"{path}: not a stickslip run file (format attribute missing)")
            version = _attr(h5, "schema_version")
            if version != SCHEMA_VERSION:
                raise RunFileError(
                    f"{path}: schema version {version}, this stickslip reads {SCHEMA_VERSION}"
                )
            missing = [f"series/{n}" for n in SERIES_FIELDS if f"series/{n}" not in h5]
            if missing:
                raise RunFileError(f"{path}: missing datasets {', '.join(missing)}")
            group = h5["series"]
            columns = {n: group[n][()] for n in SERIES_FIELDS}
            extra = {n: group[n][()] for n in group if n not in SERIES_FIELDS}
            lengths = {len(v) for v in [*columns.values(), *extra.values()]}
            if len(lengths) != 1:
                raise RunFileError(f"{path}: series datasets differ in length")
            profiles = None
            if "profiles" in h5:
                prof = h5["profiles"]
                profiles = Profiles(**{n: prof[n][()] for n in PROFILE_FIELDS})
            final_state = None
            if "final_state" in h5:
                final_state = {n: h5["final_state"][n][()] for n in h5["final_state"]}
            known = {
                "format",
                "schema_version",
                "model",
                "seed",
                "package_version",
                "git_commit",
                "created",
                "wall_time_s",
                "complete",
                "parameters_json",
            }
            seed = _attr(h5, "seed", -1)
            return Run(
                model=_attr(h5, "model"),
                parameters=json.loads(_attr(h5, "parameters_json", "{}")),
                series=Series(**columns, extra=extra),
                profiles=profiles,
                seed=None if seed < 0 else int(seed),
                wall_time_s=float(_attr(h5, "wall_time_s", float("nan"))),
                package_version=_attr(h5, "package_version", ""),
                git_commit=_attr(h5, "git_commit", ""),
                created=_attr(h5, "created", ""),
                complete=bool(_attr(h5, "complete", False)),
                attrs={k: _attr(h5, k) for k in h5.attrs if k not in known},
                final_state=final_state,
            )
    except RunFileError:
        raise
    except (OSError, KeyError, ValueError) as err:
        raise RunFileError(f"{path}: cannot be read as a run file ({err})") from None
