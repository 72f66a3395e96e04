"""Grain trajectories of MD runs (``stickslip md --dump-interval TIME``), read with MDAnalysis.

The trajectory is the LAMMPS ``dump custom`` the shearing deck writes beside the run file
(id, type, mass, radius, x, y, z, vx, vy, vz of every atom; types 1 grain, 2 bottom, 3 plate,
4 driver). LAMMPS's "lj" numbers are the paper's units: lengths d_p, times sqrt(d_p/g),
velocities sqrt(g d_p). It is opened as an :class:`MDAnalysis.Universe` with
``format="LAMMPSDUMP"``; with MDAnalysis 2.11 the columns come through as follows:

* positions and velocities are read only if all three components are there (x y z, vx vy
  vz), hence the deck's z and vz columns (zero in 2-D); MDAnalysis converts no units (its
  LAMMPS dump reader has none), so the numbers stay in the paper's units;
* the box is shifted to the origin (MDAnalysis subtracts xlo, ylo, zlo from the positions);
  the deck's box starts at y = 0, so heights are LAMMPS's;
* the radius is no topology attribute: it is read with ``additional_columns=["radius"]`` into
  ``ts.data["radius"]``, sorted by atom id like the positions; masses come from the mass
  column (without one MDAnalysis sets them all to 1 and warns);
* a frame's time is its step times ``dt``, so the run's time step is passed as ``dt``.

From each frame (:func:`layer_profiles`): the plate's height, the centre of mass of its atoms
(the run's ``plate_height`` series), and its x velocity; and, in depth bins below the
plate's bottom surface (its height minus its disks' radius: 0 there, negative below; the
run's :class:`stickslip.core.grains.DepthBins`),

* v_x(y): the mean x velocity of the grains whose centres lie in a bin (as the run's stored
  profiles count them, grains beyond the last bin in it), divided by the plate velocity;
* phi(y): the grains' packing (area) fraction, each grain's area pi r^2 partitioned among the
  bins by the exact area of its disk between the bin's edges (:func:`disk_area_below`),
  summed and divided by the bin's area Lx times its height. The walls' disks are not counted,
  so bins reaching the bottom row show less than the packing there; and grains reach above
  the plate's bottom surface into the dips between its disks (about 2 % of the grains' area
  in a 200-grain run), which is left out, so the top bin shows less too.

MDAnalysis keeps positions and velocities in single precision (a relative 6e-8).
"""

from __future__ import annotations

import datetime as _dt
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stickslip.core.grains import GRAIN_TYPE, PLATE_TYPE, DepthBins
from stickslip.core.runformat import Run, git_commit, package_version
from stickslip.core.validation import ParameterError, positive, raise_problems


def open_trajectory(path: str | os.PathLike, time_step: float):
    """The LAMMPS dump at ``path`` as an MDAnalysis Universe, frame times in sqrt(d_p/g).

    Parameters
    ----------
    path : path
        A trajectory written by ``stickslip md --dump-interval TIME``.
    time_step : float
        The run's time step (its ``dt`` parameter). Units: sqrt(d_p/g).

    Raises
    ------
    ParameterError
        If the file is missing or not a LAMMPS dump with the columns above.
    """
    import MDAnalysis

    raise_problems([positive("time_step", time_step)])
    path = Path(path)
    if not path.is_file():
        raise ParameterError([f"trajectory = {str(path)!r}: no such file"])
    try:
        universe = MDAnalysis.Universe(
            str(path), format="LAMMPSDUMP", additional_columns=["radius"], dt=time_step
        )
    except (OSError, ValueError, IndexError, KeyError) as err:
        raise ParameterError(
            [f"trajectory = {str(path)!r} cannot be read as a LAMMPS dump ({err})"]
        ) from None
    ts = universe.trajectory.ts
    if "radius" not in ts.data or not ts.has_velocities:
        raise ParameterError(
            [
                f"trajectory = {str(path)!r} lacks the radius or the velocities (vx vy vz): "
                "write it with stickslip md --dump-interval TIME"
            ]
        )
    return universe


def disk_area_below(height: np.ndarray, centre: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Area of a disk below a horizontal line: r^2 (arcsin u + u (1 - u^2)^(1/2) + pi/2) with
    u = (height - centre)/r clipped to [-1, 1] (0 below the disk, pi r^2 above it).

    Arguments broadcast against each other. Units: those of the lengths, squared.
    """
    u = np.clip((height - centre) / radius, -1.0, 1.0)
    return radius**2 * (np.arcsin(u) + u * np.sqrt(1.0 - u * u) + 0.5 * np.pi)


def area_fraction(
    depth: np.ndarray, radius: np.ndarray, bins: DepthBins, length: float
) -> np.ndarray:
    """Packing fraction per depth bin of disks at ``depth`` (centres) with ``radius``.

    Each disk's area is split among the bins it overlaps, exactly; area outside the bins is
    left out. ``length`` is the box length Lx. Returns an array of ``bins.n`` fractions.
    """
    edges = -np.arange(bins.n + 1) * bins.width  # 0, -w, -2w, ...: bin k is [edges[k+1], edges[k]]
    below = disk_area_below(edges[None, :], depth[:, None], radius[:, None]).sum(axis=0)
    return (below[:-1] - below[1:]) / (length * bins.width)


@dataclass(frozen=True)
class LayerProfiles:
    """Per-frame plate and layer quantities from a trajectory (see the module docstring).

    Attributes
    ----------
    t : ndarray
        Frame times. Units: sqrt(d_p/g).
    y : ndarray
        Depth of each bin's centre (negative). Units: d_p.
    plate_height, plate_velocity : ndarray
        Centre-of-mass height [d_p] and x velocity [sqrt(g d_p)] of the plate, per frame.
    grains, vx_sum : ndarray
        Per frame and bin: the grains whose centres lie in the bin, and the sum of their x
        velocities [sqrt(g d_p)]; shape (len(t), len(y)).
    phi : ndarray
        Packing fraction per frame and bin; shape (len(t), len(y)).
    """

    t: np.ndarray
    y: np.ndarray
    plate_height: np.ndarray
    plate_velocity: np.ndarray
    grains: np.ndarray
    vx_sum: np.ndarray
    phi: np.ndarray

    @property
    def v(self) -> np.ndarray:
        """Mean grain x velocity per frame and bin (nan where empty). Units: sqrt(g d_p)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.grains > 0, self.vx_sum / self.grains, np.nan)

    @property
    def v_normalised(self) -> np.ndarray:
        """v_x(y)/V per frame (nan where the plate is at rest exactly); only meaningful while
        the plate moves, i.e. in slips or sliding."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return self.v / np.where(self.plate_velocity != 0, self.plate_velocity, np.nan)[:, None]

    @property
    def mean_v_normalised(self) -> np.ndarray:
        """Time-averaged v_x(y) (all frames' grains per bin) over the time-mean plate velocity."""
        with np.errstate(invalid="ignore", divide="ignore"):
            grains = self.grains.sum(axis=0)
            mean_v = np.where(grains > 0, self.vx_sum.sum(axis=0) / grains, np.nan)
        return mean_v / self.plate_velocity.mean()

    @property
    def mean_phi(self) -> np.ndarray:
        """Time-averaged packing fraction per bin."""
        return self.phi.mean(axis=0)

    @property
    def dilation(self) -> np.ndarray:
        """Plate height above its height in the first frame, per frame. Units: d_p."""
        return self.plate_height - self.plate_height[0]


def layer_profiles(
    universe,
    bins: DepthBins,
    progress: Callable[[float, float], None] | None = None,
) -> LayerProfiles:
    """Plate height and velocity, and the v_x and phi profiles, of every frame.

    Parameters
    ----------
    universe : MDAnalysis.Universe
        From :func:`open_trajectory`.
    bins : DepthBins
        Depth bins below the plate's bottom surface (a run's: :func:`run_bins`).
    progress : callable or None
        ``progress(t, t_last)`` after each frame.
    """
    grains = universe.select_atoms(f"type {GRAIN_TYPE}")
    plate = universe.select_atoms(f"type {PLATE_TYPE}")
    if grains.n_atoms == 0 or plate.n_atoms == 0:
        raise ParameterError(
            [
                f"trajectory = {universe.filename!r} has {grains.n_atoms} grains (type "
                f"{GRAIN_TYPE}) and {plate.n_atoms} plate disks (type {PLATE_TYPE}); both needed"
            ]
        )
    traj = universe.trajectory
    t_last = traj[-1].time
    rows = {k: [] for k in ("t", "height", "velocity", "count", "vx", "phi")}
    for ts in traj:
        radius = ts.data["radius"]
        height = float(plate.center_of_mass()[1])
        bottom = height - float(np.mean(radius[plate.ix]))
        depth = grains.positions[:, 1].astype(float) - bottom
        index = bins.index(depth)
        rows["t"].append(ts.time)
        rows["height"].append(height)
        rows["velocity"].append(float(np.average(plate.velocities[:, 0], weights=plate.masses)))
        rows["count"].append(np.bincount(index, minlength=bins.n))
        rows["vx"].append(np.bincount(index, weights=grains.velocities[:, 0], minlength=bins.n))
        rows["phi"].append(area_fraction(depth, radius[grains.ix], bins, float(ts.dimensions[0])))
        if progress is not None:
            progress(ts.time, t_last)
    return LayerProfiles(
        t=np.asarray(rows["t"], dtype=float),
        y=bins.centres,
        plate_height=np.asarray(rows["height"]),
        plate_velocity=np.asarray(rows["velocity"]),
        grains=np.asarray(rows["count"], dtype=float).reshape(-1, bins.n),
        vx_sum=np.asarray(rows["vx"], dtype=float).reshape(-1, bins.n),
        phi=np.asarray(rows["phi"], dtype=float).reshape(-1, bins.n),
    )


def run_bins(run: Run) -> DepthBins:
    """The depth bins of an MD run's stored profiles."""
    if run.profiles is None or "bin_width" not in run.parameters:
        raise ParameterError(
            [
                f"run model = {run.model!r} records no depth bins of grains (bin_width and "
                "profiles): a trajectory belongs to an MD run"
            ]
        )
    return DepthBins(float(run.parameters["bin_width"]), len(run.profiles.y))


def run_layer_profiles(
    run: Run, path: str | os.PathLike, progress: Callable[[float, float], None] | None = None
) -> LayerProfiles:
    """:func:`layer_profiles` of the trajectory ``path`` of ``run``, in the run's depth bins
    and time step; checks that the trajectory has the run's grains and lies in its time."""
    bins = run_bins(run)
    universe = open_trajectory(path, float(run.parameters["dt"]))
    n_grains = universe.select_atoms(f"type {GRAIN_TYPE}").n_atoms
    expected = run.parameters["grains"]
    if n_grains != expected:
        raise ParameterError(
            [f"trajectory = {str(path)!r} has {n_grains} grains, the run {expected}"]
        )
    t_end, t_last = float(run.series.t[-1]), float(universe.trajectory[-1].time)
    if t_last > t_end + 0.5 * float(run.parameters["dt"]):
        raise ParameterError(
            [f"trajectory = {str(path)!r} reaches t = {t_last:g}, the run only {t_end:g}"]
        )
    return layer_profiles(universe, bins, progress)


def summary(profiles: LayerProfiles) -> dict:
    """The time-averaged profiles and the plate's height, as plain numbers (for JSON)."""
    rise = profiles.dilation
    return {
        "frames": int(profiles.t.size),
        "t": [float(profiles.t[0]), float(profiles.t[-1])],
        "y": profiles.y.tolist(),
        "mean_plate_velocity": float(profiles.plate_velocity.mean()),
        "mean_v_normalised": profiles.mean_v_normalised.tolist(),
        "mean_phi": profiles.mean_phi.tolist(),
        "plate_height_start": float(profiles.plate_height[0]),
        "plate_height_end": float(profiles.plate_height[-1]),
        "dilation_max": float(rise.max()),
        "dilation_max_t": float(profiles.t[int(np.argmax(rise))]),
    }


def profiles_record(profiles: LayerProfiles, sources: dict) -> dict:
    """The per-frame profiles, their averages, units and provenance, as one dict of lists
    (what ``stickslip analyze --profiles-out`` saves). ``sources`` names the input files."""
    return {
        "sources": sources,
        "package_version": package_version(),
        "git_commit": git_commit(),
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "units": {
            "t": "sqrt(d_p/g)",
            "y": "d_p (depth below the plate's bottom surface)",
            "plate_height": "d_p",
            "plate_velocity": "sqrt(g d_p)",
            "v": "sqrt(g d_p)",
            "v_normalised": "1 (v over the plate velocity)",
            "phi": "1 (area fraction)",
        },
        "summary": summary(profiles),
        **{
            name: getattr(profiles, name).tolist()
            for name in ("t", "y", "plate_height", "plate_velocity", "v", "v_normalised", "phi")
        },
    }
