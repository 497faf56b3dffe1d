"""Node orderings of tetra/tetra10 and triangle/triangle6 (VTK/meshio order) and orientation.

VTK order: tetra10 = 4 corners, then mid-edge nodes of edges (0,1), (1,2), (0,2), (0,3),
(1,3), (2,3); triangle6 = 3 corners, then edges (0,1), (1,2), (2,0).
"""

from __future__ import annotations

import numpy as np

#: Reorderings that swap corners 1 and 2 (reverse orientation) with the matching mid nodes.
TET_FLIP = {4: np.array([0, 2, 1, 3]), 10: np.array([0, 2, 1, 3, 6, 5, 4, 7, 9, 8])}
TRI_FLIP = {3: np.array([0, 2, 1]), 6: np.array([0, 2, 1, 5, 4, 3])}


def tet_signed_volumes(points: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """Signed volumes of the corner tetrahedra; shape (n_el,), units of ``points`` cubed.

    Parameters
    ----------
    points : (n_nodes, 3) array
    tets : (n_el, 4 or 10) int array
    """
    p = points[tets[:, :4]]
    a, b, c = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]
    return np.einsum("ij,ij->i", np.cross(a, b), c) / 6.0


def orient_tets_positive(points: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """Copy of ``tets`` with every negatively oriented element reordered by ``TET_FLIP``."""
    out = tets.copy()
    neg = tet_signed_volumes(points, tets) < 0.0
    out[neg] = tets[neg][:, TET_FLIP[tets.shape[1]]]
    return out


def triangle_normals(points: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Area-weighted normals (twice the area) of the corner triangles; shape (n_f, 3)."""
    p = points[tris[:, :3]]
    return np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])


def orient_facets_outward(points: np.ndarray, tets: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Copy of boundary facets ``tris`` ordered so their normals point out of the tets.

    Each facet is matched to the tetrahedron that owns it (by its three corner nodes) and
    flipped when its normal points toward that tet's fourth corner.

    Raises
    ------
    ValueError
        If a facet is not a face of any tetrahedron.
    """
    corners = tets[:, :4]
    n = int(points.shape[0])
    faces = np.concatenate(
        [corners[:, [1, 2, 3]], corners[:, [0, 2, 3]], corners[:, [0, 1, 3]], corners[:, [0, 1, 2]]]
    )
    opposite = np.concatenate([corners[:, 0], corners[:, 1], corners[:, 2], corners[:, 3]])
    keys = _face_keys(faces, n)
    order = np.argsort(keys)
    tri_keys = _face_keys(tris[:, :3], n)
    pos = np.clip(np.searchsorted(keys[order], tri_keys), 0, len(keys) - 1)
    if not np.array_equal(keys[order][pos], tri_keys):
        raise ValueError("a boundary facet is not a face of any tetrahedron")
    apex = points[opposite[order][pos]]
    inward = np.einsum("ij,ij->i", triangle_normals(points, tris), apex - points[tris[:, 0]]) > 0
    out = tris.copy()
    out[inward] = tris[inward][:, TRI_FLIP[tris.shape[1]]]
    return out


def _face_keys(faces: np.ndarray, n_nodes: int) -> np.ndarray:
    s = np.sort(faces, axis=1).astype(np.int64)
    return (s[:, 0] * n_nodes + s[:, 1]) * n_nodes + s[:, 2]
