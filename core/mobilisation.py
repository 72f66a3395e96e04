r"""Contact mobilisation and the order parameter at any sliding tolerance.

The MD's order parameter (its Ref. [7]) is the fraction of contacts that are static, not
sliding. A Cundall-Strack contact slides when its tangential force reaches the Coulomb
limit, so which contacts count as sliding depends on how close to the limit one asks:
a contact of mobilisation

.. math:: m = |F_t| / (\mu |F_n|) \in [0, 1]

slides at the tolerance ``tol`` when m >= 1 - tol. LAMMPS caps |F_t| at exactly mu |F_n|,
so the strictest tolerance that counts every capped contact is 1e-9, the MD's own rule
(:data:`SLIDING_CLASS`, the profiles' rho); a looser one (1e-2, say) also
counts contacts just below the limit, the ones about to slip.

The MD run files store, per depth bin and profile, how many contacts fell into each class of
:data:`EDGES` (classes dense near m = 1); :func:`rho_at_tolerance` forms rho at any tolerance
from them afterwards. A contact without normal force (|F_n| = 0) has no finite m: it counts
in the last class, sliding at every tolerance, as the MD's own rule has it.
"""

from __future__ import annotations

import math

import numpy as np

from stickslip.core.validation import ParameterError

TOLERANCES = (1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2, 0.1, 0.2, 0.5)
"""The tolerances at which :func:`rho_at_tolerance` is exact (the class edges 1 - tol); the
first, 1e-9, is the MD's own rule and the strictest the classes resolve."""
EDGES = np.array([0.0, *sorted(1.0 - tol for tol in TOLERANCES), math.inf])
"""Class edges of the mobilisation m = |F_t|/(mu |F_n|): class k holds EDGES[k] <= m <
EDGES[k + 1]; the last class, m >= 1 - 1e-9, the contacts at the Coulomb limit."""
SLIDING_CLASS = EDGES.size - 2
"""The last class, the contacts sliding at the MD's own tolerance 1e-9."""


def mobilisation_class(fn: np.ndarray, ft: np.ndarray, mu: float) -> np.ndarray:
    """Class index (into :data:`EDGES`) of each contact's mobilisation |F_t|/(mu |F_n|).

    Parameters
    ----------
    fn, ft : ndarray
        Normal force and tangential force magnitude per contact. Units: m_p g.
    mu : float
        Coulomb friction coefficient.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        m = np.abs(ft) / (mu * np.abs(fn))
    m = np.where(np.isnan(m), math.inf, m)  # no normal force: counts as sliding
    return np.minimum(np.searchsorted(EDGES, m, side="right") - 1, EDGES.size - 2)


def rho_at_tolerance(counts: np.ndarray, tolerance: float) -> np.ndarray:
    """rho, the fraction of static contacts, at a sliding tolerance, from class counts.

    A contact is static when its mobilisation is below 1 - ``tolerance``. Exact where
    1 - tolerance is a class edge (:data:`TOLERANCES`); between edges the counts of the class
    it falls in are taken as spread evenly over the class.

    Parameters
    ----------
    counts : ndarray
        Contacts per class, along the last axis (len(EDGES) - 1 classes); any leading axes
        (profiles, depth bins) are kept.
    tolerance : float
        Sliding tolerance, in [1e-9, 1].

    Returns
    -------
    ndarray
        rho over the leading axes; NaN where there are no contacts.

    Raises
    ------
    ParameterError
        A tolerance outside [1e-9, 1], or counts with another number of classes.
    """
    counts = np.asarray(counts, dtype=float)
    n = EDGES.size - 1
    problems = []
    if not TOLERANCES[0] <= tolerance <= 1.0:
        problems.append(f"sliding tolerance = {tolerance:g} is outside the valid range [1e-09, 1]")
    if counts.shape[-1:] != (n,):
        problems.append(f"mobilisation classes = {counts.shape[-1:]}; valid: {n}")
    if problems:
        raise ParameterError(problems)
    limit = 1.0 - tolerance
    k = int(np.searchsorted(EDGES, limit, side="right") - 1)  # the class holding the limit
    static = counts[..., :k].sum(axis=-1)
    if k < n - 1 and limit > EDGES[k]:
        static = static + counts[..., k] * (limit - EDGES[k]) / (EDGES[k + 1] - EDGES[k])
    total = counts.sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, static / total, np.nan)
