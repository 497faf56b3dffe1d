"""The meshed actuator: :class:`SPAMesh`, a thin wrapper around a :class:`meshio.Mesh`."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import meshio
import numpy as np
import trimesh

from geometry.design import SPADesign
from geometry.orientation import TET_FLIP, TRI_FLIP, tet_signed_volumes, triangle_normals

if TYPE_CHECKING:
    from geometry.meshing import MeshSettings

#: The four linear sub-triangles of a triangle6 (VTK order), for area-exact centroids.
_TRI6_SPLIT = np.array([[0, 3, 5], [3, 1, 4], [5, 4, 2], [3, 4, 5]])


@dataclass(frozen=True, eq=False)
class SPAMesh:
    """A tetrahedral mesh of an :class:`SPADesign`, with named facet groups.

    Attributes
    ----------
    mesh : meshio.Mesh
        Points in metres; cell blocks ``[tetra|tetra10, triangle|triangle6]``; cell sets
        ``"body"`` (all tets) and ``"clamp"``, ``"tip"``, ``"cavity"``, ``"outer"`` on the
        triangle block (together the whole boundary; facets oriented out of the body). The
        cavity facets are real tet faces; the inlet opening at x = 0 is left open
        (:meth:`cavity_surface_m` closes it for volumes).
    design : SPADesign
    settings : MeshSettings
    meta : dict
        Counts, ``min_sicn`` (gmsh's minimum signed inverse condition number; > 0 means no
        inverted tet), mesh time, versions, hashes, ``cache_hit``.
    """

    mesh: meshio.Mesh
    design: SPADesign
    settings: MeshSettings
    meta: dict[str, Any]

    @property
    def points_m(self) -> np.ndarray:
        """Node coordinates in metres; shape (n_nodes, 3)."""
        return self.mesh.points

    @property
    def tetra(self) -> np.ndarray:
        """Tetrahedra (VTK node order); shape (n_el, 4) or (n_el, 10)."""
        return self.mesh.cells[0].data

    @property
    def facet_names(self) -> tuple[str, ...]:
        """Names of the facet groups on the triangle block."""
        return tuple(k for k in self.mesh.cell_sets if k != "body")

    def facets(self, name: str) -> np.ndarray:
        """Node indices of facet group ``name``; shape (n_f, 3) or (n_f, 6)."""
        if name not in self.facet_names:
            raise ValueError(f"facet group must be one of {self.facet_names}, got {name!r}")
        return self.mesh.cells[1].data[self.mesh.cell_sets[name][1]]

    def facet_centroid_m(self, name: str, points_m: np.ndarray | None = None) -> np.ndarray:
        """Area-weighted centroid (m) of facet group ``name``; shape (3,).

        Parameters
        ----------
        points_m : (n_nodes, 3) array, optional
            Node positions, e.g. deformed ones ``points_m + u``; default the mesh's points.
            Quadratic facets are split into four flat triangles through their mid nodes.
        """
        pts = self.points_m if points_m is None else np.asarray(points_m, dtype=float)
        tris = _linear_triangles(self.facets(name))
        area = 0.5 * np.linalg.norm(triangle_normals(pts, tris), axis=1)
        centres = pts[tris].mean(axis=1)
        return (area[:, None] * centres).sum(axis=0) / area.sum()

    def tip_centroid_m(self, points_m: np.ndarray | None = None) -> np.ndarray:
        """Centroid (m) of the free-end face: the tracked tip; shape (3,)."""
        return self.facet_centroid_m("tip", points_m)

    def boundary_surface_m(self) -> tuple[np.ndarray, np.ndarray]:
        """Whole boundary of the solid as flat triangles: ``(points_m, faces)``, outward.

        A closed (watertight) surface; the printable STL.
        """
        return self.points_m, _linear_triangles(self.mesh.cells[1].data)

    def cavity_surface_m(self) -> tuple[np.ndarray, np.ndarray]:
        """Closed cavity surface as flat triangles ``(points_m, faces)``, normals out of the
        cavity: the cavity facets plus a fan cap over the inlet opening (no new nodes)."""
        faces = _linear_triangles(self.facets("cavity"))[:, ::-1]
        ring = _boundary_loop(faces)
        pts = self.points_m
        turn = np.linalg.norm(
            np.cross(pts[ring] - pts[np.roll(ring, 1)], pts[np.roll(ring, -1)] - pts[ring]), axis=1
        )
        # fan from a straight-edge mid node (order 2): no fan triangle has 3 collinear nodes
        ring = np.roll(ring, -int(np.argmin(turn)))
        cap = np.column_stack([np.full(len(ring) - 2, ring[0]), ring[1:-1], ring[2:]])
        outward_x = triangle_normals(pts, cap)[:, 0] > 0.0  # the cavity lies at x > 0
        cap[outward_x] = cap[outward_x][:, ::-1]
        return pts, np.concatenate([faces, cap])

    def body_volume_mm3(self) -> float:
        """Volume of the solid (mm^3): sum of the (straight-sided) tetrahedra."""
        return float(tet_signed_volumes(self.points_m, self.tetra).sum()) * 1e9

    def cavity_volume_mm3(self) -> float:
        """Volume enclosed by the closed cavity surface (mm^3), via trimesh."""
        return float(trimesh.Trimesh(*self.cavity_surface_m(), process=False).volume) * 1e9

    def mirrored_y(self) -> SPAMesh:
        """Exact mirror image ``y -> -y``: the mesh of ``theta -> 180 - theta``, still with
        positively oriented tets and outward facets."""
        pts = self.points_m * np.array([1.0, -1.0, 1.0])
        tets, tris = self.tetra, self.mesh.cells[1].data
        cells = [
            (self.mesh.cells[0].type, tets[:, TET_FLIP[tets.shape[1]]]),
            (self.mesh.cells[1].type, tris[:, TRI_FLIP[tris.shape[1]]]),
        ]
        mesh = meshio.Mesh(pts, cells, cell_sets=self.mesh.cell_sets)
        design = dataclasses.replace(self.design, theta_deg=180.0 - self.design.theta_deg)
        meta = dict(self.meta, mirrored_from=self.design.content_hash())
        return SPAMesh(mesh=mesh, design=design, settings=self.settings, meta=meta)


def _linear_triangles(tris: np.ndarray) -> np.ndarray:
    """Flat corner triangles: (n, 3) as is, (n, 6) split into 4 each through mid nodes."""
    if tris.shape[1] == 3:
        return tris
    return tris[:, _TRI6_SPLIT].reshape(-1, 3)


def _boundary_loop(faces: np.ndarray) -> np.ndarray:
    """Ordered node indices of the single boundary loop of an open triangle surface."""
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    uniq, count = np.unique(edges, axis=0, return_counts=True)
    border = uniq[count == 1]
    if len(border) < 3:
        raise ValueError(f"cavity facets have {len(border)} open edges, expected one loop")
    nbrs: dict[int, list[int]] = {}
    for a, b in border.tolist():
        nbrs.setdefault(a, []).append(b)
        nbrs.setdefault(b, []).append(a)
    loop = [int(border[0, 0])]
    prev = -1
    while True:
        nxt = [v for v in nbrs[loop[-1]] if v != prev]
        prev, cur = loop[-1], nxt[0]
        if cur == loop[0]:
            break
        loop.append(cur)
    if len(loop) != len(border) or any(len(v) != 2 for v in nbrs.values()):
        raise ValueError("cavity facets are open along more than one loop (inlet only expected)")
    return np.array(loop)
