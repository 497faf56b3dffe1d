"""Mesh convergence of a response curve: how far each mesh of a series is from the limit.

A curve (tip travel at each pressure level) is solved on meshes of the same body, coarse to
fine, each with an element size ``h`` that the refinement changes (the global size of a
uniform series; the wall size of a series refined on the cavity walls only, where the error
of a thin-walled actuator sits; ``N^(-1/3)`` from the degrees of freedom N when no size is
meaningful). With three meshes
``a, b, c`` the tip-travel vectors are fitted, per level, by ``t_i = t_inf + C h_i^p`` (``C`` a
vector; the observed order ``p`` from the ratio of the changes ``|t_b - t_a|`` and ``|t_c -
t_b|``), which gives the limit ``t_inf`` and every mesh's error ``|t_i - t_inf| / |t_inf|``.

The fit is an estimate only in the *asymptotic range*, where the error has settled into one
shape that shrinks as ``h^p``. A level is taken to be in that range when

- the changes shrink (``|t_c - t_b| < |t_b - t_a|`` by more than the size ratios alone give:
  the observed order is in ``[ORDER_RANGE]``), and
- they point the same way (the cosine of the two change vectors >= ``MIN_ALIGNMENT``).

Where any level fails, no error is estimated for the curve: the report gives the changes
between successive meshes and says that the series is not converging regularly (typical of a
sharp corner or a mesh too coarse for the walls), rather than a number that would look like
an error bound.

>>> import numpy as np
>>> h = np.array([4.0, 2.0, 1.0])                # mm; each mesh halves h
>>> t_inf = np.array([[0.0, 0.0, 10.0]])          # one level, 10 mm along z
>>> travel = np.stack([t_inf * (1 - 0.005 * h_i**2) for h_i in h])
>>> rep = mesh_series(h, travel)
>>> round(float(rep.order[0]), 3), rep.asymptotic
(2.0, True)
>>> [round(e, 4) for e in rep.error_estimate]     # 8 %, 2 %, 0.5 %
[0.08, 0.02, 0.005]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq

__all__ = ["MIN_ALIGNMENT", "ORDER_RANGE", "MeshConvergence", "mesh_series"]

#: Observed orders accepted as asymptotic (a P2 element's tip displacement converges at up to
#: 3; corners and thin walls lower it, below 0.5 the changes hardly shrink).
ORDER_RANGE = (0.5, 6.0)
#: Least cosine between successive change vectors for one error shape.
MIN_ALIGNMENT = 0.9


@dataclass(frozen=True)
class MeshConvergence:
    """A mesh series' changes and, where the series is asymptotic, its error estimate.

    Attributes
    ----------
    size_mm : ndarray (m,)
        Element size of each mesh, decreasing (the order of every per-mesh array).
    change : ndarray (m - 1, L)
        ``|t_{i+1} - t_i| / |t_finest|`` per level: the change of the tip-travel vector from
        one mesh to the next, relative to the finest mesh's travel.
    order, alignment : ndarray (L,) or None
        Observed order and the cosine of the last two change vectors per level (three or more
        meshes; NaN order where no order in ``ORDER_RANGE`` fits).
    level_asymptotic : ndarray (L,) of bool or None
        Per level, whether the last three meshes are in the asymptotic range.
    error : ndarray (m, L) or None
        ``|t_i - t_inf| / |t_inf|`` per mesh and level, from the last three meshes; None
        unless every level is asymptotic.
    """

    size_mm: NDArray
    change: NDArray
    order: NDArray | None = None
    alignment: NDArray | None = None
    level_asymptotic: NDArray | None = None
    error: NDArray | None = None

    @property
    def asymptotic(self) -> bool:
        """Every level in the asymptotic range (False with fewer than three meshes)."""
        return self.level_asymptotic is not None and bool(np.all(self.level_asymptotic))

    @property
    def error_estimate(self) -> list[float] | None:
        """Each mesh's largest estimated error over the levels (None: no estimate)."""
        return None if self.error is None else [float(e) for e in self.error.max(axis=1)]

    def converged_mesh(self, tolerance: float) -> int | None:
        """Index of the coarsest mesh whose estimated error is within ``tolerance`` (a
        fraction) at every level; None without an estimate or if no mesh is."""
        if self.error is None:
            return None
        ok = np.flatnonzero(self.error.max(axis=1) <= tolerance)
        return int(ok[0]) if ok.size else None

    def verdict(self, labels: list[str], pressures_mpa: ArrayLike, tolerance: float) -> str:
        """One sentence on the series: which mesh is within ``tolerance`` (a fraction), or why
        no error can be estimated. ``labels`` name the meshes coarse to fine; ``pressures_mpa``
        the L levels."""
        p = np.asarray(pressures_mpa, dtype=float)
        last = self.change[-1]
        at = int(np.argmax(last))
        finest = (f"{labels[-2]} -> {labels[-1]} changes the tip travel by {last.max():.2%} "
                  f"at most ({p[at]:g} MPa)")
        if self.level_asymptotic is None:
            return f"{finest}; a third mesh is needed for an error estimate."
        if not self.asymptotic:
            bad = p[~self.level_asymptotic]
            return (f"{finest}; NOT in the asymptotic range at {len(bad)} of {len(p)} levels "
                    f"({', '.join(f'{v:g}' for v in bad)} MPa: the changes do not shrink "
                    "regularly or change direction), so no error is estimated; refine further "
                    "or where the error sits.")
        err = self.error.max(axis=1)
        orders = f"observed order {np.min(self.order):.2g}-{np.max(self.order):.2g}"
        i = self.converged_mesh(tolerance)
        if i is None:
            return (f"no mesh is within {tolerance:.1%} of the extrapolated limit: the finest, "
                    f"{labels[-1]}, is estimated {err[-1]:.2%} from it ({orders}).")
        return (f"{labels[i]} is within {tolerance:.1%} of the extrapolated limit at every "
                f"level (estimated {err[i]:.2%}; the finest, {labels[-1]}, {err[-1]:.2%}; "
                f"{orders}).")

    def to_dict(self) -> dict:
        """JSON-ready: every array as a list (NaN as None)."""
        def listed(a):
            return None if a is None else np.where(np.isfinite(a), a, None).tolist()

        return {"size_mm": listed(self.size_mm), "change": listed(self.change),
                "order": listed(self.order), "alignment": listed(self.alignment),
                "level_asymptotic": listed(self.level_asymptotic), "error": listed(self.error),
                "asymptotic": self.asymptotic, "order_range": list(ORDER_RANGE),
                "min_alignment": MIN_ALIGNMENT}


def _order(h: NDArray, ratio: float) -> float:
    """``p`` with ``(h0^p - h1^p) / (h1^p - h2^p) = ratio`` (h decreasing), NaN if none in
    ``ORDER_RANGE``."""
    def gap(p: float) -> float:
        return (h[0] ** p - h[1] ** p) / (h[1] ** p - h[2] ** p) - ratio

    lo, hi = ORDER_RANGE
    if not np.isfinite(ratio) or gap(lo) * gap(hi) > 0:
        return float("nan")
    return float(brentq(gap, lo, hi, xtol=1e-10))


def mesh_series(size_mm: ArrayLike, travel_mm: ArrayLike) -> MeshConvergence:
    """Changes, observed order and error estimate of a mesh series (module docstring).

    Parameters
    ----------
    size_mm : array (m,)
        Element size of each mesh (mm, or any unit: only ratios enter), m >= 2, distinct, in
        any order.
    travel_mm : array (m, L, 3)
        Tip travel from rest (mm) at each of L pressure levels, per mesh in ``size_mm``'s
        order.

    Returns
    -------
    MeshConvergence
        Per-mesh arrays sorted coarse to fine (decreasing ``size_mm``).
    """
    h = np.asarray(size_mm, dtype=float)
    t = np.asarray(travel_mm, dtype=float)
    if h.ndim != 1 or len(h) < 2 or len(np.unique(h)) != len(h) or not np.all(h > 0):
        raise ValueError(f"need two or more meshes with distinct element sizes > 0, got {h!r}")
    if t.ndim != 3 or t.shape[0] != len(h) or t.shape[2] != 3 or not np.all(np.isfinite(t)):
        raise ValueError(f"travel_mm must be finite, of shape ({len(h)}, L, 3), got {t.shape}")
    order = np.argsort(-h)
    h, t = h[order], t[order]
    scale = np.linalg.norm(t[-1], axis=1)
    if np.any(scale <= 0):
        raise ValueError("the finest mesh's tip travel is zero at some level")
    steps = np.diff(t, axis=0)  # (m - 1, L, 3)
    change = np.linalg.norm(steps, axis=2) / scale
    if len(h) < 3:
        return MeshConvergence(h, change)
    d1, d2 = steps[-2], steps[-1]
    e1, e2 = np.linalg.norm(d1, axis=1), np.linalg.norm(d2, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        alignment = np.sum(d1 * d2, axis=1) / (e1 * e2)
        p = np.array([_order(h[-3:], r) for r in e1 / e2])
    ok = np.isfinite(p) & (alignment >= MIN_ALIGNMENT)
    error = None
    if np.all(ok):
        hp = h[-3:, None] ** p[None, :]  # (3, L)
        coef = -d2 / (hp[1] - hp[2])[:, None]  # C per level (L, 3)
        limit = t[-1] - coef * hp[2][:, None]  # t_inf = t_c - C h_c^p
        error = np.linalg.norm(t - limit[None], axis=2) / np.linalg.norm(limit, axis=1)
    return MeshConvergence(h, change, p, alignment, ok, error)
