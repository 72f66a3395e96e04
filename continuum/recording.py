"""Collects a continuum run's time series and profiles as it goes, into the run format."""

from __future__ import annotations

import itertools

import numpy as np

from stickslip.core.runformat import Profiles, Run, Series


class _Column:
    """A growing float array (amortised doubling), cheaper than lists of Python floats."""

    def __init__(self, width: int = 1):
        self._data = np.empty((1024, width))
        self._n = 0

    def append(self, row) -> None:
        if self._n == len(self._data):
            self._data = np.concatenate([self._data, np.empty_like(self._data)])
        self._data[self._n] = row
        self._n += 1

    def extend(self, rows: list) -> None:
        """Append rows (each a tuple of ``width`` numbers)."""
        width = self._data.shape[1]
        flat = itertools.chain.from_iterable(rows)
        block = np.fromiter(flat, float, count=len(rows) * width).reshape(-1, width)
        while self._n + len(block) > len(self._data):
            self._data = np.concatenate([self._data, np.empty_like(self._data)])
        self._data[self._n : self._n + len(block)] = block
        self._n += len(block)

    def array(self) -> np.ndarray:
        return self._data[: self._n].copy()


class Recorder:
    """Time series at every accepted step; profiles every ``profile_interval``.

    Parameters
    ----------
    y : ndarray or None
        Depths of the profile nodes (None: the model has no profiles).
    profile_interval : float
        Time between profile snapshots (a snapshot is taken at the first step at or after
        each multiple of it; its true time is stored).
    """

    def __init__(self, y: np.ndarray | None, profile_interval: float, extra: tuple[str, ...] = ()):
        self.y = y
        self.profile_interval = profile_interval
        self._extra = extra
        self._points = _Column(5 + len(extra))
        self._profile_t: list[float] = []
        self._rho: list[np.ndarray] = []
        self._v: list[np.ndarray] = []
        self._next_profile = 0.0

    def add_point(self, t: float, Delta: float, V: float, sigma: float, phase: int, *extra: float):
        self._points.append((t, Delta, V, sigma, phase, *extra))

    def add_rows(self, rows) -> None:
        """Many points at once: rows of (t, Delta, V, sigma, phase, *extra)."""
        self._points.extend(rows)

    def wants_profile(self, t: float) -> bool:
        return self.y is not None and t >= self._next_profile - 1e-12

    def add_profile(self, t: float, rho: np.ndarray, v: np.ndarray) -> None:
        self._profile_t.append(t)
        self._rho.append(rho.astype(np.float32))
        self._v.append(v.astype(np.float32))
        while self._next_profile <= t + 1e-12:
            self._next_profile += self.profile_interval

    def to_run(
        self,
        *,
        model: str,
        parameters: dict,
        seed: int,
        V0: float,
        kappa: float,
        wall_time: float,
        extra_attrs: dict | None = None,
    ) -> Run:
        """The run so far, with x = V0 t - Delta and F = kappa Delta."""
        pts = self._points.array()
        t, Delta, V, sigma, phase = pts[:, :5].T
        extra = {"phase": phase.astype(np.int8)}
        extra.update({name: pts[:, 5 + i] for i, name in enumerate(self._extra)})
        series = Series(
            t=t, x=V0 * t - Delta, V=V, sigma=sigma, F=kappa * Delta, Delta=Delta, extra=extra
        )
        profiles = None
        if self._profile_t:
            profiles = Profiles(
                y=self.y, t=np.array(self._profile_t), rho=np.array(self._rho), v=np.array(self._v)
            )
        return Run(
            model=model,
            parameters=parameters,
            series=series,
            profiles=profiles,
            seed=seed,
            wall_time_s=wall_time,
            attrs=dict(extra_attrs or {}),
        )
