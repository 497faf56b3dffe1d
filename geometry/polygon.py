"""Convex polygons in the plane: area and intersection (exact, for analytic volumes)."""

from __future__ import annotations

import numpy as np


def polygon_area(poly: np.ndarray) -> float:
    """Signed area of a simple polygon (shoelace formula).

    Parameters
    ----------
    poly : (n, 2) array
        Vertices in order; counter-clockwise gives a positive area.
    """
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def clip_convex(subject: np.ndarray, clip: np.ndarray) -> np.ndarray:
    """Intersection of a polygon with a convex counter-clockwise polygon (Sutherland-Hodgman).

    Parameters
    ----------
    subject : (n, 2) array
        Polygon to clip (any orientation, convex for an exact result).
    clip : (m, 2) array
        Convex clip polygon, counter-clockwise.

    Returns
    -------
    (k, 2) array
        Vertices of the intersection; ``k == 0`` when it is empty.
    """
    out = [np.asarray(p, dtype=float) for p in subject]
    for a, b in zip(clip, np.roll(clip, -1, axis=0), strict=True):
        if not out:
            break
        edge = b - a

        def side(p: np.ndarray, a: np.ndarray = a, edge: np.ndarray = edge) -> float:
            return float(edge[0] * (p[1] - a[1]) - edge[1] * (p[0] - a[0]))

        pts, out = out, []
        for p, q in zip(pts, pts[1:] + pts[:1], strict=True):
            sp, sq = side(p), side(q)
            if sp >= 0.0:
                out.append(p)
            if sp * sq < 0.0:
                out.append(p + (q - p) * (sp / (sp - sq)))
    return np.array(out, dtype=float).reshape(-1, 2)
