"""Tagging an imported body's boundary: clamp face, tip face, cavity and outer surface.

The boundary is given as pieces (CAD surfaces, or mesh facets) with the pairs of pieces that
touch (share a curve or an edge). The clamp is every flat piece in the clamp plane ``x = x_c``
(default: the body's smallest x), the tip every flat piece in the tip plane (default: the
largest x). Taking the clamp out of the boundary leaves the outer surface, which holds the
tip, and one part per inner boundary: a cavity open through a hole in the clamp face (the
inlet) falls apart from the outside there, and a closed void is apart already. Everything that
is connected neither to the tip nor to a part behind the clamp plane (a peg, a barb: outside
too) is the cavity.

>>> import numpy as np
>>> # a ring of 4 outer pieces around the tip (4), the clamp (5) and a closed void (6, 7)
>>> links = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [0, 4], [0, 5], [6, 7]])
>>> x = np.array([[0, 9], [0, 9], [0, 9], [0, 9], [9, 9], [0, 0], [3, 5], [3, 5]], float)
>>> g = split_boundary(x, links, clamp_x_mm=None, tip_x_mm=None)
>>> {k: v.tolist() for k, v in g.items()}
{'clamp': [5], 'tip': [4], 'cavity': [6, 7], 'outer': [0, 1, 2, 3]}
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from geometry.errors import GeometryError

__all__ = ["PLANE_TOL_MM", "CADGroupError", "split_boundary", "touching_pairs"]

#: How far (mm) a piece may stray from a plane in x and still lie in it: far below any wall
#: thickness, far above the round-off of STEP (1e-7 mm) and float32 STL coordinates.
PLANE_TOL_MM = 1e-3


class CADGroupError(GeometryError):
    """A group the solver needs (clamp, tip or cavity) is not found on an imported body."""


def split_boundary(x_range_mm: np.ndarray, links: np.ndarray, *, clamp_x_mm: float | None,
                   tip_x_mm: float | None, source: str = "the body") -> dict[str, np.ndarray]:
    """Sort the boundary pieces into ``clamp``, ``tip``, ``cavity`` and ``outer``.

    Parameters
    ----------
    x_range_mm : ndarray, shape (n, 2)
        Smallest and largest x (mm) of each piece.
    links : ndarray, shape (m, 2)
        Index pairs of touching pieces.
    clamp_x_mm, tip_x_mm : float or None
        The planes ``x = value`` (mm) of the clamp and the tip face; None: the smallest and
        the largest x of the body.
    source : str
        The file, for the messages.

    Returns
    -------
    dict of str to ndarray of int
        Piece indices of each group; the four groups partition the pieces.

    Raises
    ------
    CADGroupError
        If a group is empty: the message says which and how to give it.
    """
    lo, hi = x_range_mm[:, 0], x_range_mm[:, 1]
    flat = hi - lo < PLANE_TOL_MM
    planes = {"clamp": (clamp_x_mm, lo.min(), "--clamp-plane"),
              "tip": (tip_x_mm, hi.max(), "--tip-plane")}
    groups = {}
    for name, (given, extreme, flag) in planes.items():
        x = extreme if given is None else given
        groups[name] = np.flatnonzero(flat & (np.abs(lo - x) < PLANE_TOL_MM))
        if len(groups[name]) == 0:
            where = f"at the {'smallest' if name == 'clamp' else 'largest'} x" if given is None \
                else "in the given plane"
            raise CADGroupError(
                f"{source}: no {name} face found: no flat face normal to x {where} "
                f"(x = {x:g} mm); give its plane with {flag} x=VALUE (mm, after the transform), "
                "or turn the body with --cad-rotate so that its length runs along x")
    clamp_x, tip_x = lo[groups["clamp"]].min(), lo[groups["tip"]].min()
    if tip_x <= clamp_x:
        raise CADGroupError(
            f"{source}: the tip face (x = {tip_x:g} mm) must lie beyond the clamp face (x = "
            f"{clamp_x:g} mm) along x; give other planes with --clamp-plane/--tip-plane, or "
            "turn the body with --cad-rotate 0,0,180")
    keep = np.ones(len(x_range_mm), dtype=bool)
    keep[groups["clamp"]] = False
    links = links[keep[links].all(axis=1)]
    n = len(x_range_mm)
    graph = coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])), shape=(n, n))
    _, part = connected_components(graph, directed=False)
    behind = np.unique(part[keep & (lo < clamp_x - PLANE_TOL_MM)])  # e.g. a peg, a barb
    outer = keep & np.isin(part, np.concatenate([part[groups["tip"]], behind]))
    cavity = keep & ~outer
    if not cavity.any():
        raise CADGroupError(
            f"{source}: no cavity found: no inner surface is left apart from the outside "
            "once the clamp face is taken out; the cavity must be closed, or open only through "
            "a hole in the clamp face (the inlet; parts behind the clamp face, such as a peg, "
            "count as outside); give the clamp face with --clamp-plane x=VALUE, or a .msh "
            "with a physical group named 'cavity'")
    groups["cavity"] = np.flatnonzero(cavity)
    groups["outer"] = np.flatnonzero(outer & ~np.isin(np.arange(n), groups["tip"]))
    return groups


def touching_pairs(owner: np.ndarray, key: np.ndarray) -> np.ndarray:
    """Pairs (m, 2) of owners that share a key (a curve, an edge): consecutive owners of each
    key after sorting by key."""
    order = np.lexsort((owner, key))
    owner, key = owner[order], key[order]
    same = key[1:] == key[:-1]
    return np.column_stack([owner[:-1][same], owner[1:][same]])
