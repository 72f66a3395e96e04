"""The one HDF5 run format that every model writes and every analysis reads.

Layout of a run file (schema version 4; all quantities per unit plate length, in the
paper's units: lengths d_p, times sqrt(d_p/g), velocities sqrt(g d_p), stresses and forces
m_p g/d_p):

``/`` attributes
    ``format`` = "stickslip-run", ``schema_version``, ``model`` (the model's registered
    name: "pde", "reduced", "md", ...), ``seed``, ``package_version``, ``git_commit``,
    ``created`` (UTC, ISO 8601),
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
    ``v`` of shape (len(t), len(y)); optional (MD, version 3) ``mobilisation`` of shape
    (len(t), len(y), classes), the contacts counted in each class of |F_t|/(mu |F_n|), the
    class edges in its attribute ``edges`` (:mod:`stickslip.core.mobilisation`: rho at any
    sliding tolerance).
``/surface`` (optional; MD, version 4)
    what the plate rests on, one row per contact sample (:mod:`stickslip.orchestrate.surface`):
    ``t``, ``x`` (centres of bins along the plate), ``vx`` of shape (len(t), len(x)) (mean
    x-velocity of the grains within the group's attribute ``depth`` of the plate's bottom),
    ``plate_grains`` (grains touching the plate), ``plate_stuck`` (those all of whose plate
    contacts are stuck), ``force`` (their x force on the plate per unit length: sigma) and
    ``participation`` (the number of grains that carry the plate's x force,
    (sum |f|)^2/sum f^2).
``/final_state`` (optional)
    the model's state at the end of the run, from which another run can continue (a V0
    sweep): for the PDE ``rho``, ``Delta``, ``V``; for the reduced model ``Delta``, ``V``,
    ``xi``.

Files are built in memory, written to a temporary name in the same folder
(``.NAME.tmp-HOST-PID``), flushed to the disk and renamed when complete, so a failed or
interrupted write leaves no file under the final name (and an older file there stays as it
was). A write that fails (a full disk, for one) removes its temporary and raises
:class:`RunWriteError`; only a writer killed outright leaves its temporary behind, which
:func:`remove_temporaries` clears.

Version 4 adds the optional ``/surface``; version 3 the optional ``profiles/mobilisation``;
version 2 makes ``series/t`` and ``profiles/t``, ``profiles/y`` HDF5 dimension scales, attached
to the other datasets of their group, so netCDF readers label the axes:
``xarray.open_dataset(RUN, group="profiles", engine="h5netcdf")`` gives ``rho(t, y)`` with
its coordinates. Version 1 to 3 files (the same layout without the scales, without the
mobilisation counts, without the surface) are read as well.

Strings are stored as fixed-length UTF-8 (they read back as str, in h5py and in xarray),
and the metadata and the data carry checksums
(HDF5 >= 1.10 layout; Fletcher-32 on the data chunks), so a truncated or corrupt file is
detected when read: reading anything that is not a complete run file of this schema raises
:class:`RunFileError` with a one-line message.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import io
import json
import os
import socket
import subprocess
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

import h5py
import numpy as np

from stickslip.core import mobilisation
from stickslip.core.validation import ParameterError

FORMAT_NAME = "stickslip-run"
SCHEMA_VERSION = 4
READABLE_VERSIONS = (1, 2, 3, 4)  # 1: no dimension scales; 2: no mobilisation; 3: no surface
# HDF5 >= 1.10 layout: superblock, object headers and chunk indexes carry checksums
LIBVER = ("v110", "latest")
COMPACT_BYTES = 4096  # datasets up to this size are stored in their object header
TOP_ATTRIBUTES = (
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
)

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
SURFACE_FIELDS = {
    "x": ("d_p", "centre of a bin along the plate"),
    "t": ("sqrt(d_p/g)", "sample times"),
    "vx": ("sqrt(g d_p)", "mean x-velocity of the surface layer's grains vx(t, x)"),
    "plate_grains": ("1", "grains touching the plate"),
    "plate_stuck": ("1", "grains touching the plate whose every plate contact is stuck"),
    "force": ("m_p g/d_p", "x force of the touching grains on the plate per unit length"),
    "participation": ("1", "grains carrying the plate's x force, (sum f)^2 / sum f^2"),
}
MOBILISATION_FIELD = (
    "1",
    "contacts per class of mobilisation |F_t|/(mu |F_n|) (t, y, class); class edges in 'edges'",
)


class RunFileError(ValueError):
    """A file is not a readable stickslip run file; the one-line message says why."""


class RunWriteError(OSError):
    """A run file could not be written (e.g. the disk is full); nothing was left behind.

    ``errno`` is that of the failed write where the system gave one.
    """


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _temporary(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp-{socket.gethostname()}-{os.getpid()}")


def remove_temporaries(folder: str | os.PathLike) -> list[Path]:
    """Delete the temporaries that killed writers left in ``folder``; returns them.

    Call it only when no writer is at work in the folder.
    """
    folder = Path(folder)
    found = sorted(folder.glob(".*.h5.tmp-*")) if folder.is_dir() else []
    for tmp in found:
        tmp.unlink(missing_ok=True)
    return found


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
    """Depth profiles: rho and v have shape (len(t), len(y)); ``mobilisation`` (MD runs,
    optional) the contact counts per class of :data:`stickslip.core.mobilisation.EDGES`,
    shape (len(t), len(y), classes)."""

    y: np.ndarray
    t: np.ndarray
    rho: np.ndarray
    v: np.ndarray
    mobilisation: np.ndarray | None = None

    def rho_at(self, tolerance: float) -> np.ndarray:
        """rho(t, y) at a sliding tolerance (:func:`stickslip.core.mobilisation.
        rho_at_tolerance`); the stored rho at the MD's own 1e-9.

        Raises
        ------
        ParameterError
            Another tolerance asked of profiles without mobilisation counts, or a tolerance
            outside [1e-9, 1].
        """
        if self.mobilisation is None:
            if tolerance == mobilisation.TOLERANCES[0]:
                return self.rho
            raise ParameterError(
                [
                    f"sliding tolerance = {tolerance:g}: these profiles hold rho at "
                    f"{mobilisation.TOLERANCES[0]:g} only (no mobilisation counts: a run file "
                    "before schema version 3, or not an MD run)"
                ]
            )
        return mobilisation.rho_at_tolerance(self.mobilisation, tolerance)


@dataclass
class Surface:
    """The surface layer's velocity along x and the grains holding the plate, per contact
    sample (MD; see the module docstring); ``depth`` [d_p] is the surface layer's."""

    x: np.ndarray
    t: np.ndarray
    vx: np.ndarray
    plate_grains: np.ndarray
    plate_stuck: np.ndarray
    force: np.ndarray
    participation: np.ndarray
    depth: float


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
    surface: Surface | None = None


def at_tolerance(run: Run, tolerance: float) -> Run:
    """The run with its profiles' rho formed at the sliding ``tolerance``
    (:meth:`Profiles.rho_at`; the run itself where that is the stored rho's 1e-9).

    Raises
    ------
    ParameterError
        As :meth:`Profiles.rho_at`: another tolerance of profiles without mobilisation counts.
    """
    prof = run.profiles
    if prof is None or tolerance == mobilisation.TOLERANCES[0]:
        return run
    return dataclasses.replace(run, profiles=dataclasses.replace(prof, rho=prof.rho_at(tolerance)))


def package_version() -> str:
    """The installed stickslip's version ('' where it is not installed)."""
    try:
        return metadata.version("stickslip")
    except metadata.PackageNotFoundError:
        return ""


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


def _set_attr(attrs: h5py.AttributeManager, key: str, value) -> None:
    """Strings as fixed-length UTF-8: kept in the object header, under its checksum (a
    variable-length string lives in the global heap, which has none, and a corrupt one can
    send the HDF5 library into an endless loop)."""
    if isinstance(value, str):
        data = value.encode()
        attrs.create(key, np.bytes_(data), dtype=h5py.string_dtype("utf-8", max(len(data), 1)))
    else:
        attrs[key] = value


def _create_dataset(group: h5py.Group, name: str, data) -> h5py.Dataset:
    """Small data inside the (checksummed) object header, the rest in gzip chunks with a
    Fletcher-32 checksum each, so that a corrupt file is detected when read."""
    data = np.asarray(data, order="C")
    if data.nbytes <= COMPACT_BYTES:  # h5py's create_dataset drops the layout of scalars
        dcpl = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
        dcpl.set_layout(h5py.h5d.COMPACT)
        space = (
            h5py.h5s.create_simple(data.shape) if data.ndim else h5py.h5s.create(h5py.h5s.SCALAR)
        )
        dataset = h5py.h5d.create(
            group.id, name.encode(), h5py.h5t.py_create(data.dtype, logical=True), space, dcpl=dcpl
        )
        dataset.write(h5py.h5s.ALL, h5py.h5s.ALL, data)
        return group[name]
    return group.create_dataset(
        name, data=data, compression="gzip", compression_opts=4, fletcher32=True
    )


def _write_dataset(group: h5py.Group, name: str, data: np.ndarray, units: str, text: str):
    ds = _create_dataset(group, name, data)
    _set_attr(ds.attrs, "units", units)
    _set_attr(ds.attrs, "description", text)


def _attach_scales(group: h5py.Group, dims: tuple[str, ...]) -> None:
    """Make the datasets named ``dims`` HDF5 dimension scales and attach them to the group's
    other datasets along the axes of matching length (``t`` for the series, ``t`` and ``y``
    for the profiles), so that netCDF readers (xarray with h5netcdf) see labelled axes."""
    scales = {name: group[name] for name in dims}
    for name, scale in scales.items():
        scale.make_scale(name)
    for name, dataset in group.items():
        if name in scales:
            continue
        for axis, dim in enumerate(dims[: dataset.ndim]):
            if dataset.shape[axis] == scales[dim].shape[0]:
                dataset.dims[axis].attach_scale(scales[dim])


def write_run(path: str | os.PathLike, run: Run) -> Path:
    """Write ``run`` to ``path`` atomically (temporary name, then rename).

    The file is built in memory and only then written out, flushed to the disk and renamed,
    so that a refused write reaches Python as an ordinary error instead of failing inside
    the HDF5 library (which can crash the process when the disk fills up under it).

    Raises
    ------
    RunWriteError
        If the system refuses the write (full disk, quota, permissions); neither the
        temporary nor a partial file is left, and a file already at ``path`` is untouched.
    """
    if not isinstance(run.model, str) or not run.model:
        raise ValueError(f"model = {run.model!r}: a run names its model (a non-empty string)")
    stamp_provenance(run)
    path = Path(path)
    tmp = _temporary(path)
    try:
        image = _file_image(run)
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "wb") as fh:
            fh.write(image)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        reason = os.strerror(err.errno) if err.errno else _one_line(err)
        text = f"{path}: cannot be written ({reason}); no file was left"
        raise (RunWriteError(err.errno, text) if err.errno else RunWriteError(text)) from err
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def _file_image(run: Run) -> memoryview:
    """The bytes of ``run``'s file (see the module docstring for the layout)."""
    buffer = io.BytesIO()
    with h5py.File(buffer, "w", libver=LIBVER) as h5:
        top = {  # the keys of TOP_ATTRIBUTES
            "format": FORMAT_NAME,
            "schema_version": SCHEMA_VERSION,
            "model": run.model,
            "seed": -1 if run.seed is None else int(run.seed),
            "package_version": run.package_version,
            "git_commit": run.git_commit,
            "created": run.created,
            "wall_time_s": float(run.wall_time_s),
            "complete": bool(run.complete),
            "parameters_json": json.dumps(run.parameters, sort_keys=True),
        }
        for key, value in {**top, **run.attrs}.items():
            _set_attr(h5.attrs, key, value)
        pars = h5.create_group("parameters")
        for key, value in run.parameters.items():
            if value is not None:
                _set_attr(pars.attrs, key, value)
        series = h5.create_group("series")
        for name, (units, text) in SERIES_FIELDS.items():
            _write_dataset(series, name, getattr(run.series, name), units, text)
        for name, data in run.series.extra.items():
            units, text = EXTRA_UNITS.get(name, ("", name))
            _write_dataset(series, name, data, units, text)
        _attach_scales(series, ("t",))
        if run.profiles is not None:
            prof = h5.create_group("profiles")
            for name, (units, text) in PROFILE_FIELDS.items():
                _write_dataset(prof, name, getattr(run.profiles, name), units, text)
            if run.profiles.mobilisation is not None:
                _write_dataset(prof, "mobilisation", run.profiles.mobilisation, *MOBILISATION_FIELD)
                prof["mobilisation"].attrs["edges"] = mobilisation.EDGES
            _attach_scales(prof, ("t", "y"))
        if run.surface is not None:
            surface = h5.create_group("surface")
            for name, (units, text) in SURFACE_FIELDS.items():
                _write_dataset(surface, name, getattr(run.surface, name), units, text)
            surface.attrs["depth"] = float(run.surface.depth)
            _attach_scales(surface, ("t", "x"))
        if run.final_state is not None:
            state = h5.create_group("final_state")
            for name, value in run.final_state.items():
                _create_dataset(state, name, value)
    return buffer.getbuffer()


def _decoded(value):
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
        If the file is missing, not HDF5, truncated, corrupt (a checksum fails), of another
        format or version, or lacks a required dataset; the message is one line.
    """
    path = Path(path)
    if not path.exists():
        raise RunFileError(f"{path}: no such file")
    try:
        with h5py.File(path, "r") as h5:
            top = {k: _decoded(v) for k, v in h5.attrs.items()}  # fails if they are corrupt
            if top.get("format") != FORMAT_NAME:
                raise RunFileError(f"{path}: not a stickslip run file (format attribute missing)")
            version = top.get("schema_version")
            if version not in READABLE_VERSIONS:
                readable = ", ".join(map(str, READABLE_VERSIONS))
                raise RunFileError(
                    f"{path}: schema version {version}, this stickslip reads {readable}"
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
                if "mobilisation" in prof:
                    edges = prof["mobilisation"].attrs.get("edges")
                    if edges is None or not np.array_equal(edges, mobilisation.EDGES):
                        raise RunFileError(
                            f"{path}: profiles/mobilisation has class edges other than this "
                            "stickslip's (stickslip.core.mobilisation.EDGES)"
                        )
                    profiles.mobilisation = prof["mobilisation"][()]
            surface = None
            if "surface" in h5:
                group = h5["surface"]
                surface = Surface(
                    **{n: group[n][()] for n in SURFACE_FIELDS},
                    depth=float(group.attrs["depth"]),
                )
            final_state = None
            if "final_state" in h5:
                final_state = {n: h5["final_state"][n][()] for n in h5["final_state"]}
            seed = top.get("seed", -1)
            return Run(
                model=top.get("model"),
                parameters=json.loads(top.get("parameters_json", "{}")),
                series=Series(**columns, extra=extra),
                profiles=profiles,
                seed=None if seed < 0 else int(seed),
                wall_time_s=float(top.get("wall_time_s", float("nan"))),
                package_version=top.get("package_version", ""),
                git_commit=top.get("git_commit", ""),
                created=top.get("created", ""),
                complete=bool(top.get("complete", False)),
                attrs={k: v for k, v in top.items() if k not in TOP_ATTRIBUTES},
                final_state=final_state,
                surface=surface,
            )
    except RunFileError:
        raise
    except (OSError, RuntimeError, LookupError, ValueError, TypeError, AttributeError) as err:
        raise RunFileError(f"{path}: cannot be read as a run file ({_one_line(err)})") from None
