"""A volume mesh read as it is from a gmsh ``.msh`` file, with its boundary tagged.

The tetrahedra (``tetra`` or ``tetra10``) are kept; the boundary facets are the faces of one
tetrahedron only, and are tagged by the file's physical groups ``clamp``, ``cavity`` and
``tip`` if it names them (every other boundary facet is ``outer``), else from the geometry
(:func:`geometry.cad_groups.split_boundary`).
"""

from __future__ import annotations

import math

import meshio
import numpy as np

from geometry.cad_body import CADBody, CADImportError
from geometry.cad_groups import split_boundary, touching_pairs
from geometry.meshing import FACET_GROUPS
from geometry.orientation import orient_facets_outward, orient_tets_positive

__all__ = ["read_msh"]

#: Corner-node faces of a tetrahedron, and the same faces as triangle6 of a VTK tetra10.
_TET_FACES = {4: np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]),
              10: np.array([[0, 1, 2, 4, 5, 6], [0, 1, 3, 4, 8, 7], [0, 2, 3, 6, 9, 7],
                            [1, 2, 3, 5, 9, 8]])}


def read_msh(body: CADBody) -> tuple[meshio.Mesh, np.ndarray, float]:
    """The tetrahedra of a .msh file, transformed, with tagged boundary facets (points in m);
    the frame shift (mm); NaN for the min SICN (gmsh's quality is not recomputed)."""
    try:
        raw = meshio.read(body.path, file_format="gmsh")
    except Exception as exc:  # meshio raises ReadError, ValueError, KeyError...
        raise CADImportError(f"{body.path}: not a readable gmsh .msh file ({exc})") from None
    blocks = [b for b in raw.cells if b.type in ("tetra", "tetra10")]
    if len({b.type for b in blocks}) != 1:
        raise CADImportError(f"{body.path}: needs one kind of tetrahedra (tetra or tetra10), "
                             f"has {sorted({b.type for b in raw.cells})}; give a volume mesh")
    tets = np.concatenate([b.data for b in blocks]).astype(np.int64)
    used = np.unique(tets)
    a = body.transform.affine()
    points_mm = raw.points[used, :3] @ a[:3, :3].T + a[:3, 3]
    tets = orient_tets_positive(points_mm, np.searchsorted(used, tets))
    facets = _boundary_facets(tets)
    groups = _named_groups(body, raw, used[facets[:, :3]])
    if groups is None:
        x = points_mm[facets[:, :3], 0]
        edges = np.sort(facets[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        links = touching_pairs(np.repeat(np.arange(len(facets)), 3),
                               edges[:, 0] * len(points_mm) + edges[:, 1])
        groups = split_boundary(np.column_stack([x.min(axis=1), x.max(axis=1)]), links,
                                clamp_x_mm=body.clamp_x_mm, tip_x_mm=body.tip_x_mm,
                                source=body.path)
    clamp = points_mm[np.unique(facets[groups["clamp"], :3])]
    shift = 0.5 * (clamp.min(axis=0) + clamp.max(axis=0))
    points_m = (points_mm - shift) * 1e-3
    order = np.concatenate([groups[name] for name in FACET_GROUPS])
    tris = orient_facets_outward(points_m, tets, facets[order])
    start = np.cumsum([0] + [len(groups[name]) for name in FACET_GROUPS])
    empty = np.zeros(0, dtype=np.int64)
    cell_sets = {"body": [np.arange(len(tets)), empty]}
    cell_sets.update({name: [empty, np.arange(start[i], start[i + 1])]
                      for i, name in enumerate(FACET_GROUPS)})
    types = ("tetra", "triangle") if tets.shape[1] == 4 else ("tetra10", "triangle6")
    mesh = meshio.Mesh(points_m, list(zip(types, [tets, tris], strict=True)),
                       cell_sets=cell_sets)
    return mesh, shift, math.nan


def _boundary_facets(tets: np.ndarray) -> np.ndarray:
    """Faces (n_f, 3|6) that belong to one tetrahedron only: the boundary of the mesh."""
    faces = tets[:, _TET_FACES[tets.shape[1]]].reshape(-1, 3 if tets.shape[1] == 4 else 6)
    keys = np.sort(faces[:, :3], axis=1)
    _, first, count = np.unique(keys, axis=0, return_index=True, return_counts=True)
    return faces[np.sort(first[count == 1])]


def _named_groups(body: CADBody, raw: meshio.Mesh, corners: np.ndarray
                  ) -> dict[str, np.ndarray] | None:
    """Facet groups from the file's named physical groups ``clamp``, ``cavity``, ``tip``
    (every other boundary facet is ``outer``); None if the file names none of them.

    ``corners`` (n_f, 3) are the boundary facets' corner nodes in the file's numbering."""
    wanted = ("clamp", "cavity", "tip")
    ids = {name: int(raw.field_data[name][0]) for name in wanted
           if name in raw.field_data and int(raw.field_data[name][1]) == 2}
    if not ids:
        return None
    missing = [name for name in wanted if name not in ids]
    if missing:
        raise CADImportError(
            f"{body.path}: names the physical groups {sorted(ids)} but not "
            f"{', '.join(repr(m) for m in missing)}; add the missing surface group, or remove "
            "the names to find every group from the geometry")
    physical = raw.cell_data.get("gmsh:physical")
    if physical is None:
        raise CADImportError(f"{body.path}: names physical groups but tags no element")
    n = int(raw.points.shape[0])

    def key(tri: np.ndarray) -> np.ndarray:
        s = np.sort(tri[:, :3], axis=1).astype(np.int64)
        return (s[:, 0] * n + s[:, 1]) * n + s[:, 2]

    facet_keys = key(corners)
    label = np.full(len(corners), "outer", dtype=object)
    for name, pid in ids.items():
        tris = [b.data[np.asarray(tag) == pid] for b, tag in zip(raw.cells, physical,
                                                                 strict=True)
                if b.type in ("triangle", "triangle6")]
        on = np.isin(facet_keys, key(np.concatenate(tris))) if tris else np.zeros(0, bool)
        if not on.any():
            raise CADImportError(f"{body.path}: physical group {name!r} holds no boundary "
                                 "triangle of the tetrahedra")
        label[on] = name
    return {name: np.flatnonzero(label == name) for name in FACET_GROUPS}
