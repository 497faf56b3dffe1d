"""Reading a meshio tetra mesh with named facet groups into plain arrays for the solver.

Accepts a :class:`meshio.Mesh` (blocks ``tetra`` or ``tetra10`` and ``triangle`` or
``triangle6``; ``cell_sets[name] = [indices per block]``) or any object with a ``.mesh``
attribute holding one (such as ``geometry.SPAMesh``). Quadratic meshes are reduced to their
corner nodes (the solver builds its own quadratic field on straight-sided tetrahedra); the
mid-side nodes are remembered as edges so results can be given back on every input point.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import meshio
import numpy as np
from numpy.typing import NDArray

__all__ = ["MeshData", "mesh_data"]

_VOLUME_TYPES = {"tetra": 4, "tetra10": 4}
_FACET_TYPES = {"triangle": 3, "triangle6": 3}
#: meshio/VTK ordering of the mid-side nodes of a tetra10: the edges they sit on.
_TETRA10_EDGES = np.array([[0, 1], [1, 2], [0, 2], [0, 3], [1, 3], [2, 3]])


@dataclass(frozen=True)
class MeshData:
    """Corner-node tetra mesh with named facet groups, in solver numbering.

    Attributes
    ----------
    points_m : ndarray, shape (n_vertices, 3)
        Corner-node coordinates (m).
    tets : ndarray, shape (n_el, 4)
        Positively oriented tetrahedra (indices into ``points_m``).
    groups : dict of str to ndarray (n_f, 3)
        Facet groups as corner-node triangles.
    input_vertex : ndarray, shape (n_vertices,)
        Index of each corner node in the input mesh's points.
    input_edges : ndarray, shape (n_input_points, 2)
        For every input point the two solver vertices of the edge it sits on (a corner node
        has both entries equal).
    """

    points_m: NDArray
    tets: NDArray
    groups: dict[str, NDArray] = field(repr=False)
    input_vertex: NDArray = field(repr=False)
    input_edges: NDArray = field(repr=False)

    def volume_m3(self) -> float:
        """Volume of the mesh (m^3)."""
        p = self.points_m[self.tets]
        return float(np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]),
                               p[:, 3] - p[:, 0]).sum() / 6.0)

    def facet_group(self, name: str) -> NDArray:
        """Triangles (n_f, 3) of facet group ``name``."""
        if name not in self.groups:
            raise ValueError(f"facet group {name!r} not in the mesh; it has {sorted(self.groups)}")
        return self.groups[name]


def _as_meshio(mesh: object) -> meshio.Mesh:
    if isinstance(mesh, meshio.Mesh):
        return mesh
    inner = getattr(mesh, "mesh", None)
    if isinstance(inner, meshio.Mesh):
        return inner
    raise ValueError(f"mesh must be a meshio.Mesh or have a .mesh meshio.Mesh, got {type(mesh)!r}")


def mesh_data(mesh: object) -> MeshData:
    """Convert a meshio tetra mesh (or an ``SPAMesh``) into :class:`MeshData`.

    Raises
    ------
    ValueError
        If there is not exactly one tetra block, or a facet group refers to no triangles.
    """
    m = _as_meshio(mesh)
    vol = [i for i, b in enumerate(m.cells) if b.type in _VOLUME_TYPES]
    if len(vol) != 1:
        raise ValueError(f"mesh must have exactly one tetra/tetra10 block, got "
                         f"{[b.type for b in m.cells]}")
    block = m.cells[vol[0]]
    conn = np.asarray(block.data)
    corners = conn[:, :4]
    used = np.unique(corners)
    renumber = np.full(len(m.points), -1, dtype=np.int64)
    renumber[used] = np.arange(len(used))
    points = np.asarray(m.points, dtype=float)[used, :3]
    tets = renumber[corners]
    p = points[tets]
    vol6 = np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]),
                     p[:, 3] - p[:, 0])
    if np.any(vol6 == 0.0):
        raise ValueError(f"mesh has {int(np.sum(vol6 == 0.0))} degenerate tetrahedra")
    neg = vol6 < 0
    tets[neg, 1], tets[neg, 2] = tets[neg, 2], tets[neg, 1].copy()

    edges = np.full((len(m.points), 2), -1, dtype=np.int64)
    edges[used] = np.arange(len(used))[:, None]
    if block.type == "tetra10":
        mids = conn[:, 4:10].ravel()
        ends = renumber[corners[:, _TETRA10_EDGES]].reshape(-1, 2)
        edges[mids] = ends

    groups: dict[str, NDArray] = {}
    for name, per_block in m.cell_sets.items():
        tris = [np.asarray(m.cells[i].data)[np.asarray(idx, dtype=np.int64), :3]
                for i, idx in enumerate(per_block)
                if m.cells[i].type in _FACET_TYPES and len(idx)]
        if tris:
            groups[name] = renumber[np.concatenate(tris)]
            if np.any(groups[name] < 0):
                raise ValueError(f"facet group {name!r} uses points that are in no tetrahedron")
    return MeshData(points, tets, groups, used, edges)
