"""Files for printing and viewing: STL of the solid's surface, VTU/MSH of the volume mesh."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import meshio
import numpy as np
import trimesh

from geometry.design import SPADesign
from geometry.plot import plot_design
from geometry.plot_body import plot_body
from geometry.spamesh import SPAMesh
from geometry.store import atomic_write

#: The files :func:`write_all` writes, by suffix.
EXPORT_KINDS = ("stl", "vtu", "msh", "png")
#: Integer region ids written as ``gmsh:physical`` (MSH) and ``region`` (VTU) cell data.
REGION_IDS = {"body": 1, "clamp": 2, "tip": 3, "cavity": 4, "outer": 5}


def write_stl(spa: SPAMesh, path: str | Path) -> trimesh.Trimesh:
    """Write the whole boundary of the solid (outer faces, open inlet, cavity walls) as a
    binary STL in MILLIMETRES (what slicers expect), atomically.

    Returns
    -------
    trimesh.Trimesh
        The written surface (mm); watertight.
    """
    points_m, faces = spa.boundary_surface_m()
    surface = trimesh.Trimesh(points_m * 1e3, faces, process=False)
    if not surface.is_watertight:
        raise RuntimeError("boundary surface is not watertight; refusing to write the STL")
    atomic_write(path, lambda tmp: surface.export(tmp, file_type="stl"))
    return surface


def write_volume_mesh(spa: SPAMesh, path: str | Path) -> None:
    """Write the tetra mesh (metres) with region ids, atomically.

    ``.vtu``: cell data ``region`` (ids in ``REGION_IDS``), for ParaView.
    ``.msh``: gmsh 2.2 format with the regions as named physical groups.
    """
    path = Path(path)
    region = _region_ids(spa)
    if path.suffix == ".vtu":
        mesh = meshio.Mesh(spa.points_m, spa.mesh.cells, cell_data={"region": region})
        fmt = "vtu"
    elif path.suffix == ".msh":
        mesh = meshio.Mesh(
            spa.points_m,
            spa.mesh.cells,
            cell_data={"gmsh:physical": region, "gmsh:geometrical": region},
            field_data={k: np.array([v, 3 if k == "body" else 2]) for k, v in REGION_IDS.items()},
        )
        fmt = "gmsh22"
    else:
        raise ValueError(f"volume mesh path must end in .vtu or .msh, got {str(path)!r}")
    atomic_write(path, lambda tmp: meshio.write(tmp, mesh, file_format=fmt))


def _region_ids(spa: SPAMesh) -> list[np.ndarray]:
    tri = np.zeros(len(spa.mesh.cells[1].data), dtype=np.int32)
    for name in spa.facet_names:
        tri[spa.mesh.cell_sets[name][1]] = REGION_IDS[name]
    return [np.full(len(spa.tetra), REGION_IDS["body"], dtype=np.int32), tri]


def output_paths(prefix: str | Path) -> dict[str, Path]:
    """The files of :func:`write_all`: kind (``"stl"``, ``"vtu"``, ``"msh"``, ``"png"``) to
    ``<prefix>.<kind>``."""
    prefix = Path(prefix)
    return {kind: prefix.with_name(f"{prefix.name}.{kind}") for kind in EXPORT_KINDS}


def write_all(spa: SPAMesh, prefix: str | Path,
              stage: Callable[[Path], Path] | None = None) -> dict[str, Path]:
    """Write ``<prefix>.stl`` (mm), ``.vtu`` and ``.msh`` (m) and the ``.png`` drawing.

    Parameters
    ----------
    spa
        The meshed design, or a body read from a file (``geometry.cad_import.CADMesh``: its
        PNG shows the projected facets).
    prefix
        Output prefix.
    stage
        ``stage(final) -> path to write final's content to`` (keeping final's suffix), e.g.
        ``studies.atomic.OutputSet.file`` to write the four files as one all-or-nothing set.
        Default: each file is written to its place directly (each atomically).

    Returns
    -------
    dict
        Kind to the final path (see :func:`output_paths`).
    """
    paths = output_paths(prefix)
    to = {kind: (stage or Path)(path) for kind, path in paths.items()}
    write_stl(spa, to["stl"])
    write_volume_mesh(spa, to["vtu"])
    write_volume_mesh(spa, to["msh"])
    if isinstance(spa.design, SPADesign):
        plot_design(spa.design, to["png"])
    else:  # a body read from a file: its facets
        plot_body(spa, to["png"], title=Path(spa.design.path).name)
    return paths
