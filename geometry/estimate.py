"""How many tetrahedra a mesh will have, estimated before meshing (to refuse hopeless sizes).

A regular tetrahedron of edge ``h`` has volume ``h^3 / (6 sqrt 2)``, so a body of volume ``V``
meshed at size ``h`` holds about ``V 6 sqrt(2) / h^3`` of them. With a finer size ``w`` on
the cavity walls, ``w`` is used for the whole body: almost all of the thin-walled body lies
within ``h`` of a cavity wall, so this is close to an upper bound. Measured on the default
design (benchmarks/RESULTS.md): 2 mm -> estimate 35.2k, gmsh 35.4k; 4 mm with 2 mm walls ->
35.2k, gmsh 22.9k; 4 mm -> 4.4k, gmsh 9.3k (elements coarser than the 1 mm walls are capped
by them; that only matters for small meshes).

Edge refinement (``edge_size_mm`` e, growing by g = 1 mm per mm to the size h) adds a tube
around the cavity's edges, of total length L: ``L * int_0^D 2 pi r / (c (e + g r)^3) dr``
with D = (h - e) / g and c = 1 / (6 sqrt 2), which is ``L (2 pi / c) (1/(2e) - 1/h +
e/(2h^2))`` for g = 1, times ``_EDGE_FACTOR`` = 2. gmsh puts 1.3-1.8 times the formula there:
the default design at theta = 35 deg (L = 3.08 m of edges) gains 76k tetrahedra at e = 1 mm
(formula 46k), 16k at 2 mm (10k) and, with 2 mm walls, 145k at 0.7 mm (80k).

>>> from geometry import SPADesign
>>> round(estimate_n_tets(SPADesign(), 2.0), -2)
35200.0
"""

from __future__ import annotations

import math

from geometry.design import SPADesign
from geometry.errors import MeshTooLargeError
from geometry.volumes import cad_body_volume_mm3

__all__ = ["cavity_edge_length_mm", "check_mesh_size", "check_volume_mesh_size",
           "estimate_n_tets"]

_TET_VOLUME_PER_H3 = 1.0 / (6.0 * math.sqrt(2.0))
#: gmsh's edge refinement against the tube formula (module doc): 1.3-1.8 measured, 2 kept.
_EDGE_FACTOR = 2.0


def estimate_n_tets(design: SPADesign, size_mm: float, wall_size_mm: float | None = None,
                    edge_size_mm: float | None = None) -> float:
    """Estimated tetrahedra of ``design`` meshed at ``size_mm`` (``wall_size_mm`` on the
    cavity walls and ``edge_size_mm`` at the cavity's edges, if finer), from the CAD body
    volume and, with edge refinement, the cavity's edge length (see module doc)."""
    return _n_tets(cad_body_volume_mm3(design), size_mm, wall_size_mm, edge_size_mm,
                   _edge_length_mm(design, size_mm, wall_size_mm, edge_size_mm))


def cavity_edge_length_mm(design: SPADesign) -> float:
    """Total length (mm) of the curves bounding the cavity's faces (builds the solid in a
    gmsh model of its own, ~1 s)."""
    from geometry.cad import build_solid
    from geometry.meshing import _gmsh_model, cavity_edge_length

    with _gmsh_model("edges"):
        return cavity_edge_length(build_solid(design))


def _refines(size_mm: float, wall_size_mm: float | None, edge_size_mm: float | None) -> bool:
    """Whether the edge size is below the wall size (as `MeshSettings.edge_size_for`)."""
    h = size_mm if wall_size_mm is None else min(size_mm, wall_size_mm)
    return edge_size_mm is not None and edge_size_mm < h


def _edge_length_mm(design: SPADesign, size_mm: float, wall_size_mm: float | None,
                    edge_size_mm: float | None) -> float:
    """The cavity's edge length where the edges are refined, else 0 (no gmsh build)."""
    refined = _refines(size_mm, wall_size_mm, edge_size_mm)
    return cavity_edge_length_mm(design) if refined else 0.0


def _n_tets(volume_mm3: float, size_mm: float, wall_size_mm: float | None,
            edge_size_mm: float | None = None, edge_length_mm: float = 0.0) -> float:
    h = size_mm if wall_size_mm is None else min(size_mm, wall_size_mm)
    n = volume_mm3 / (_TET_VOLUME_PER_H3 * h**3)
    if _refines(size_mm, wall_size_mm, edge_size_mm):
        e = edge_size_mm
        per_mm = 2.0 * math.pi / _TET_VOLUME_PER_H3 * (
            1 / (2 * e) - 1 / size_mm + e / (2 * size_mm**2))
        n += _EDGE_FACTOR * edge_length_mm * per_mm
    return n


def check_mesh_size(design: SPADesign, size_mm: float, wall_size_mm: float | None,
                    max_elements: int, *, override: str = "--max-elements",
                    edge_size_mm: float | None = None) -> float:
    """Raise :class:`MeshTooLargeError` if the estimate exceeds ``max_elements``.

    ``override`` names the setting that raises the limit (in the message). Returns the
    estimate.
    """
    return check_volume_mesh_size(
        cad_body_volume_mm3(design), size_mm, wall_size_mm, max_elements, override=override,
        edge_size_mm=edge_size_mm,
        edge_length_mm=_edge_length_mm(design, size_mm, wall_size_mm, edge_size_mm))


def check_volume_mesh_size(volume_mm3: float, size_mm: float, wall_size_mm: float | None,
                           max_elements: int, *, override: str = "--max-elements",
                           edge_size_mm: float | None = None, edge_length_mm: float = 0.0
                           ) -> float:
    """:func:`check_mesh_size` for any body of volume ``volume_mm3`` (e.g. one read from CAD)
    whose cavity edges are ``edge_length_mm`` long in all."""
    n = _n_tets(volume_mm3, size_mm, wall_size_mm, edge_size_mm, edge_length_mm)
    if n > max_elements:
        h = size_mm if wall_size_mm is None else min(size_mm, wall_size_mm)
        if _refines(size_mm, wall_size_mm, edge_size_mm):
            raise MeshTooLargeError(
                f"edge size {edge_size_mm:g} mm gives about {n:.3g} tetrahedra, above the "
                f"limit of {max_elements:,} (meshing and solving would run for a long time and "
                f"run out of memory); use a coarser edge size, or raise the limit with "
                f"{override} N")
        finest = (volume_mm3 / (_TET_VOLUME_PER_H3 * max_elements)) ** (1 / 3)
        raise MeshTooLargeError(
            f"element size {h:g} mm gives about {n:.3g} tetrahedra, above the limit of "
            f"{max_elements:,} (meshing would run for a long time and run out of memory); use "
            f"a size >= {finest:.2g} mm, or raise the limit with {override} N")
    return n
