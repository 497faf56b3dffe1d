"""The orientation of the tip face: best-fit rotation, bending angle and twist.

The deformed tip face is not quite planar or rigid, so its rotation is the best-fit one
(Kabsch): the proper rotation ``R`` minimising ``sum_i w_i |(x_i - x_c) - R (X_i - X_c)|^2``
over the face's vertices (reference ``X``, deformed ``x``, weights ``w`` = a third of the
area of each facet at its vertices, ``X_c``, ``x_c`` the weighted centroids). With the tip
face's reference normal ``e_x`` (the frame of docs/INTERFACES.md):

- ``n = R e_x`` is the deformed face normal;
- ``bend_deg = atan2(-n_z, n_x)``: the angle of ``n`` from ``x`` in the x-z plane, positive
  when the tip turns toward ``-z`` (toward the strain-limiting base, the way the SPAs bend);
  90 when the face points down, up to 180;
- ``twist_deg``: the rotation about ``n`` left after the swing, the smallest rotation taking
  ``e_x`` to ``n`` (swing-twist decomposition ``R = R_twist(n) R_swing``); measured as the
  signed angle about ``n`` from ``R_swing e_y`` to ``R e_y``. Zero for bending in the x-z
  plane; mirroring the design in y (theta -> 180 - theta) keeps ``bend_deg`` and flips the
  sign of ``twist_deg``. Undefined when ``n = -e_x`` (the tip folded back on itself).

>>> import numpy as np
>>> pts = np.array([[0.1, 0.0, 0.0], [0.1, 0.01, 0.0], [0.1, 0.0, 0.01]])
>>> tris = np.array([[0, 1, 2]])
>>> c, s = np.cos(np.radians(30.0)), np.sin(np.radians(30.0))
>>> about_y = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # x toward -z
>>> u = pts @ about_y.T - pts
>>> (np.round(tip_angles_deg(pts, tris, u[None]), 9) + 0.0).tolist()
[[30.0, 0.0]]
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["best_fit_rotation", "tip_angles_deg", "tip_rotations"]

_EX, _EY = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])


def _vertex_weights(points: NDArray, tris: NDArray) -> tuple[NDArray, NDArray]:
    """The face's vertices (m,) and their lumped reference areas (m,)."""
    p = points[tris]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    nodes, inverse = np.unique(tris, return_inverse=True)
    weights = np.bincount(inverse.ravel(), np.repeat(area / 3.0, 3), minlength=len(nodes))
    return nodes, weights


def best_fit_rotation(ref: NDArray, cur: NDArray, weights: NDArray) -> NDArray:
    """Proper rotation (3, 3) best mapping ``ref`` (n, 3) onto ``cur`` (n, 3) about their
    weighted centroids (Kabsch, weights (n,)). The points must not all lie on one line."""
    w = weights / weights.sum()
    a = ref - w @ ref
    b = cur - w @ cur
    h = (a * w[:, None]).T @ b
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    return vt.T @ np.diag([1.0, 1.0, d]) @ u.T


def _angles_deg(rot: NDArray) -> tuple[float, float]:
    n = rot @ _EX
    bend = np.degrees(np.arctan2(-n[2], n[0]))
    axis = np.cross(_EX, n)
    s, c = np.linalg.norm(axis), float(n @ _EX)
    if s > 1e-12:  # swing: rotation by atan2(s, c) about axis / s (Rodrigues)
        k = axis / s
        kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
        swing = np.eye(3) + s * kx + (1.0 - c) * kx @ kx
    else:
        swing = np.eye(3)
    a, b = swing @ _EY, rot @ _EY
    twist = np.degrees(np.arctan2(n @ np.cross(a, b), a @ b))
    return float(bend) + 0.0, float(twist) + 0.0  # no -0.0


def tip_rotations(points_m: NDArray, tip_tris: NDArray, displacement_m: NDArray) -> NDArray:
    """Best-fit rotations (k, 3, 3) of the tip face per level (module doc).

    Parameters
    ----------
    points_m : ndarray, shape (n_points, 3)
        Reference mesh points (m).
    tip_tris : ndarray, shape (n_f, 3) or (n_f, 6)
        The tip face's triangles (the first three columns, the vertices, are used).
    displacement_m : ndarray, shape (k, n_points, 3)
    """
    nodes, weights = _vertex_weights(points_m, np.asarray(tip_tris)[:, :3])
    ref = points_m[nodes]
    return np.array([best_fit_rotation(ref, ref + u[nodes], weights)
                     for u in np.asarray(displacement_m)]).reshape(-1, 3, 3)


def tip_angles_deg(points_m: NDArray, tip_tris: NDArray, displacement_m: NDArray) -> NDArray:
    """Bending angle and twist (deg) of the tip face per level, shape (k, 2): ``bend_deg``,
    ``twist_deg`` (module doc; arguments as `tip_rotations`)."""
    rots = tip_rotations(points_m, tip_tris, displacement_m)
    return np.array([_angles_deg(r) for r in rots], dtype=float).reshape(-1, 2)
