"""Deformed-mesh time series for ParaView: one VTU per level plus a ``.pvd`` collection.

Point data ``u`` (m); with the material, cell data per element (`fea.fields`): the Cauchy
stress tensor ``cauchy_stress_mpa`` (9 components, row-major), ``von_mises_mpa``,
``max_principal_stretch``, ``J`` and ``J_min``.
"""

from __future__ import annotations

import os
from pathlib import Path

import meshio
import numpy as np
from numpy.typing import NDArray

from fea.fields import element_fields, volume_block
from fea.material import MooneyRivlin

__all__ = ["write_vtu_series"]


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_vtu_series(mesh: meshio.Mesh, displacement_m: NDArray, pressures_pa: NDArray,
                     folder: str | Path, stem: str = "level",
                     material: MooneyRivlin | None = None) -> Path:
    """Write ``<stem>_NNN.vtu`` per level and ``<stem>.pvd`` (time = pressure in MPa).

    Parameters
    ----------
    mesh : meshio.Mesh
        Reference mesh, points in m; its volume and facet blocks are written.
    displacement_m : ndarray, shape (k, n_points, 3)
    pressures_pa : ndarray, shape (k,)
    folder : path
        Created if missing.
    stem : str
        File name stem.
    material : MooneyRivlin, optional
        Adds the stress and strain cell data (module doc); without it only ``u`` is written.

    Returns
    -------
    Path of the ``.pvd`` file. Use ParaView's "Warp By Vector" on ``u`` to see the deformation.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    displacement_m = np.asarray(displacement_m, dtype=float)
    if displacement_m.ndim != 3 or displacement_m.shape[1:] != (len(mesh.points), 3):
        raise ValueError(f"displacement_m must have shape (k, {len(mesh.points)}, 3), got "
                         f"{displacement_m.shape}")
    block = volume_block(mesh)
    cells = [(block.type, block.data)]
    entries = []
    for i, (u, p) in enumerate(zip(displacement_m, pressures_pa, strict=True)):
        name = f"{stem}_{i:03d}.vtu"
        cell_data = {}
        if material is not None:
            fields = element_fields(mesh, u, material)
            fields["cauchy_stress_mpa"] = fields["cauchy_stress_mpa"].reshape(-1, 9)
            cell_data = {k: [v] for k, v in fields.items()}
        out = meshio.Mesh(np.asarray(mesh.points, dtype=float), cells, point_data={"u": u},
                          cell_data=cell_data)
        tmp = folder / (name + ".tmp")
        meshio.write(tmp, out, file_format="vtu")
        os.replace(tmp, folder / name)
        entries.append(f'    <DataSet timestep="{p / 1e6:.9g}" part="0" file="{name}"/>')
    pvd = folder / f"{stem}.pvd"
    _atomic_write_text(pvd, '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
                       "  <Collection>\n" + "\n".join(entries) + "\n  </Collection>\n"
                       "</VTKFile>\n")
    return pvd
