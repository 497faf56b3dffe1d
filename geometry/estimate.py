"""How many tetrahedra a mesh will have, estimated before meshing (to refuse hopeless sizes).

A regular tetrahedron of edge ``h`` has volume ``h^3 / (6 sqrt 2)``, so a body of volume ``V``
meshed at size ``h`` holds about ``V 6 sqrt(2) / h^3`` of them. With a finer size ``w`` on
the cavity walls, ``w`` is used for the whole body: almost all of the thin-walled body lies
within ``h`` of a cavity wall, so this is close to an upper bound. Measured on the default
design (benchmarks/RESULTS.md): 2 mm -> estimate 35.2k, gmsh 35.4k; 4 mm with 2 mm walls ->
35.2k, gmsh 22.9k; 4 mm -> 4.4k, gmsh 9.3k (elements coarser than the 1 mm walls are capped
by them; that only matters for small meshes).

>>> from geometry import SPADesign
>>> round(estimate_n_tets(SPADesign(), 2.0), -2)
35200.0
"""

from __future__ import annotations

import math

from geometry.design import SPADesign
from geometry.errors import MeshTooLargeError
from geometry.volumes import cad_body_volume_mm3

__all__ = ["check_mesh_size", "check_volume_mesh_size", "estimate_n_tets"]

_TET_VOLUME_PER_H3 = 1.0 / (6.0 * math.sqrt(2.0))


def estimate_n_tets(design: SPADesign, size_mm: float, wall_size_mm: float | None = None
                    ) -> float:
    """Estimated tetrahedra of ``design`` meshed at ``size_mm`` (``wall_size_mm`` on the
    cavity walls, if finer), from the CAD body volume (see module doc)."""
    return _n_tets(cad_body_volume_mm3(design), size_mm, wall_size_mm)


def _n_tets(volume_mm3: float, size_mm: float, wall_size_mm: float | None) -> float:
    h = size_mm if wall_size_mm is None else min(size_mm, wall_size_mm)
    return volume_mm3 / (_TET_VOLUME_PER_H3 * h**3)


def check_mesh_size(design: SPADesign, size_mm: float, wall_size_mm: float | None,
                    max_elements: int, *, override: str = "--max-elements") -> float:
    """Raise :class:`MeshTooLargeError` if the estimate exceeds ``max_elements``.

    ``override`` names the setting that raises the limit (in the message). Returns the
    estimate.
    """
    return check_volume_mesh_size(cad_body_volume_mm3(design), size_mm, wall_size_mm,
                                  max_elements, override=override)


def check_volume_mesh_size(volume_mm3: float, size_mm: float, wall_size_mm: float | None,
                           max_elements: int, *, override: str = "--max-elements") -> float:
    """:func:`check_mesh_size` for any body of volume ``volume_mm3`` (e.g. one read from CAD)."""
    n = _n_tets(volume_mm3, size_mm, wall_size_mm)
    if n > max_elements:
        h = size_mm if wall_size_mm is None else min(size_mm, wall_size_mm)
        finest = (volume_mm3 / (_TET_VOLUME_PER_H3 * max_elements)) ** (1 / 3)
        raise MeshTooLargeError(
            f"element size {h:g} mm gives about {n:.3g} tetrahedra, above the limit of "
            f"{max_elements:,} (meshing would run for a long time and run out of memory); use "
            f"a size >= {finest:.2g} mm, or raise the limit with {override} N")
    return n
