"""Mesh convergence of a response curve: how far each mesh of a series is from the limit.

A curve (tip travel at each pressure level) is solved on meshes of the same body, coarse to
fine, each with an element size ``h`` that the refinement changes (the global size of a
uniform series; the wall size of a series refined on the cavity walls only, where the error
of a thin-walled actuator sits). Per level, the last two changes of the tip-travel vector,
``d1 = t_b - t_a`` and ``d2 = t_c - t_b`` of the three finest meshes, put the level in one of
three states:

- ``"asymptotic"``: the error has settled into one shape that shrinks as ``h^p``: the changes
  point the same way (cosine >= ``MIN_ALIGNMENT``) and shrink at an observed order ``p`` in
  ``ORDER_RANGE`` (from ``|d1| / |d2| = (h_a^p - h_b^p) / (h_b^p - h_c^p)``). The fit ``t_i =
  t_inf + C h_i^p`` (``C`` a vector) gives the limit and every mesh's error ``|t_i - t_inf| /
  |t_inf|``;
- ``"drifting"``: the changes keep a direction (cosine >= ``DRIFT_ALIGNMENT``) but do not
  shrink at such an order: the finer meshes keep moving the tip the same way, and how far it
  still goes cannot be told (typical of a sharp corner, a stress singularity, or walls the
  mesh does not resolve);
- ``"scatter"``: the changes turn (cosine < ``DRIFT_ALIGNMENT``): the meshes scatter about the
  limit at a floor set by how the mesher lays the elements, below any regular convergence.
  The *spread* of a mesh, its largest distance to any finer mesh, ``max_j |t_i - t_j| /
  |t_j|``, then measures how well it agrees with them (an observed scatter, not a bound).

A mesh is converged within a tolerance when every level is asymptotic and its estimated error
is within it, or when no level drifts and its spread is within it; where a level drifts,
nothing is claimed.

>>> import numpy as np
>>> h = np.array([4.0, 2.0, 1.0])                # mm; each mesh halves h
>>> t_inf = np.array([[0.0, 0.0, 10.0]])          # one level, 10 mm along z
>>> travel = np.stack([t_inf * (1 - 0.005 * h_i**2) for h_i in h])
>>> rep = mesh_series(h, travel)
>>> round(float(rep.order[0]), 3), rep.state.tolist()
(2.0, ['asymptotic'])
>>> rep.error.max(axis=1).round(4).tolist()       # 8 %, 2 %, 0.5 %
[0.08, 0.02, 0.005]
>>> rep.converged_mesh(0.03)                      # the 2 mm mesh
1
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq

__all__ = ["DRIFT_ALIGNMENT", "MIN_ALIGNMENT", "ORDER_RANGE", "MeshConvergence", "mesh_series"]

#: Observed orders accepted as asymptotic (a P2 element's tip displacement converges at up to
#: 3; corners and thin walls lower it, below 0.5 the changes hardly shrink).
ORDER_RANGE = (0.5, 6.0)
#: Least cosine between the last two change vectors for one error shape (asymptotic).
MIN_ALIGNMENT = 0.9
#: Least cosine for changes that keep a direction (drifting); below it they scatter.
DRIFT_ALIGNMENT = 0.5


@dataclass(frozen=True)
class MeshConvergence:
    """A mesh series' changes, the state of each level and, where it allows, each mesh's error
    or spread (module docstring).

    Attributes
    ----------
    size_mm : ndarray (m,)
        Element size of each mesh, decreasing (the order of every per-mesh array).
    change : ndarray (m - 1, L)
        ``|t_{i+1} - t_i| / |t_finest|`` per level: the change of the tip-travel vector from
        one mesh to the next, relative to the finest mesh's travel.
    spread : ndarray (m, L)
        ``max_{j > i} |t_i - t_j| / |t_j|``: each mesh's largest distance to a finer one (NaN
        for the finest).
    order, alignment : ndarray (L,) or None
        Observed order (NaN where none in ``ORDER_RANGE`` fits) and the cosine of the last two
        change vectors per level; None with two meshes.
    state : ndarray (L,) of str or None
        ``"asymptotic"``, ``"drifting"`` or ``"scatter"`` per level; None with two meshes.
    error : ndarray (m, L) or None
        ``|t_i - t_inf| / |t_inf|`` per mesh and level from the last three meshes; None unless
        every level is asymptotic.
    """

    size_mm: NDArray
    change: NDArray
    spread: NDArray
    order: NDArray | None = None
    alignment: NDArray | None = None
    state: NDArray | None = None
    error: NDArray | None = None

    @property
    def asymptotic(self) -> bool:
        """Every level asymptotic (False with two meshes)."""
        return self.state is not None and bool(np.all(self.state == "asymptotic"))

    @property
    def drifting(self) -> bool:
        """Some level drifting (False with two meshes: nothing is known)."""
        return self.state is not None and bool(np.any(self.state == "drifting"))

    def converged_mesh(self, tolerance: float) -> int | None:
        """Index of the coarsest mesh within ``tolerance`` (a fraction) at every level: by its
        estimated error if the series is asymptotic, by its spread if no level drifts; None
        otherwise, or if no mesh is."""
        if self.state is None or self.drifting:
            return None
        worst = (self.error if self.asymptotic else self.spread[:-1]).max(axis=1)
        ok = np.flatnonzero(worst <= tolerance)
        return int(ok[0]) if ok.size else None

    def verdict(self, labels: list[str], pressures_mpa: ArrayLike, tolerance: float) -> str:
        """One sentence on the series: which mesh is within ``tolerance`` (a fraction), or why
        nothing can be said. ``labels`` name the meshes coarse to fine; ``pressures_mpa`` the
        L levels."""
        p = np.asarray(pressures_mpa, dtype=float)
        last = self.change[-1]
        finest = (f"{labels[-2]} -> {labels[-1]} changes the tip travel by {last.max():.2%} "
                  f"at most ({p[int(np.argmax(last))]:g} MPa)")
        if self.state is None:
            return f"{finest}; a third mesh is needed to judge convergence."

        def levels(state: str) -> str:
            at = p[self.state == state]
            return f"{len(at)} of {len(p)} levels ({', '.join(f'{v:g}' for v in at)} MPa)"

        if self.drifting:
            return (f"{finest}; DRIFTING at {levels('drifting')}: the finer meshes keep moving "
                    "the tip the same way without settling into a regular order, so no error "
                    "is estimated; refine further, or where the error sits (sharp chamber "
                    "corners: grade the cavity's edges, SIZE:WALL:EDGE meshes).")
        i = self.converged_mesh(tolerance)
        if self.asymptotic:
            err = self.error.max(axis=1)
            orders = f"observed order {np.min(self.order):.2g}-{np.max(self.order):.2g}"
            if i is None:
                return (f"no mesh is within {tolerance:.1%} of the extrapolated limit: the "
                        f"finest, {labels[-1]}, is estimated {err[-1]:.2%} from it ({orders}).")
            return (f"{labels[i]} is within {tolerance:.1%} of the extrapolated limit at every "
                    f"level (estimated {err[i]:.2%}; the finest, {labels[-1]}, {err[-1]:.2%}; "
                    f"{orders}).")
        spread = self.spread[:-1].max(axis=1)
        scatter = (f"the changes turn at {levels('scatter')}: the meshes scatter about the "
                   "limit, so this is their observed spread, not an extrapolated error")
        if i is None:
            return (f"{finest}; no mesh is within {tolerance:.1%} of every finer one "
                    f"({labels[-2]}: {spread[-1]:.2%}); {scatter}.")
        return (f"{labels[i]} is within {spread[i]:.2%} of every finer mesh at every level "
                f"(tolerance {tolerance:.1%}); {scatter}.")

    def to_dict(self) -> dict:
        """JSON-ready: every array as a list (NaN as None)."""
        def listed(a):
            if a is None:
                return None
            a = np.asarray(a)
            return a.tolist() if a.dtype.kind in "US" else \
                np.where(np.isfinite(a), a, None).tolist()

        return {"size_mm": listed(self.size_mm), "change": listed(self.change),
                "spread": listed(self.spread), "order": listed(self.order),
                "alignment": listed(self.alignment), "state": listed(self.state),
                "error": listed(self.error), "asymptotic": self.asymptotic,
                "drifting": self.drifting, "order_range": list(ORDER_RANGE),
                "min_alignment": MIN_ALIGNMENT, "drift_alignment": DRIFT_ALIGNMENT}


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
    """Changes, level states and error or spread of a mesh series (module docstring).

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
    norms = np.linalg.norm(t, axis=2)  # (m, L)
    if np.any(norms[1:] <= 0):
        raise ValueError("a finer mesh's tip travel is zero at some level")
    steps = np.diff(t, axis=0)  # (m - 1, L, 3)
    change = np.linalg.norm(steps, axis=2) / norms[-1]
    spread = np.full(norms.shape, np.nan)
    for i in range(len(h) - 1):
        spread[i] = np.max(np.linalg.norm(t[i] - t[i + 1:], axis=2) / norms[i + 1:], axis=0)
    if len(h) < 3:
        return MeshConvergence(h, change, spread)
    d1, d2 = steps[-2], steps[-1]
    e1, e2 = np.linalg.norm(d1, axis=1), np.linalg.norm(d2, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        alignment = np.sum(d1 * d2, axis=1) / (e1 * e2)
        p = np.array([_order(h[-3:], r) for r in e1 / e2])
    state = np.where(np.isfinite(p) & (alignment >= MIN_ALIGNMENT), "asymptotic",
                     np.where(alignment >= DRIFT_ALIGNMENT, "drifting", "scatter"))
    error = None
    if np.all(state == "asymptotic"):
        hp = h[-3:, None] ** p[None, :]  # (3, L)
        coef = -d2 / (hp[1] - hp[2])[:, None]  # C per level (L, 3)
        limit = t[-1] - coef * hp[2][:, None]  # t_inf = t_c - C h_c^p
        error = np.linalg.norm(t - limit[None], axis=2) / np.linalg.norm(limit, axis=1)
    return MeshConvergence(h, change, spread, p, alignment, state, error)
