"""Atomic on-disk storage of an :class:`SPAMesh` (the mesh cache)."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import meshio
import numpy as np

from geometry.design import SPADesign
from geometry.spamesh import SPAMesh

if TYPE_CHECKING:
    from geometry.meshing import MeshSettings


def atomic_write(path: str | Path, write: Callable[[str], object]) -> None:
    """Call ``write(tmp)`` on a temporary sibling of ``path``, then rename it to ``path``.

    Readers see either the old file or the complete new one, never a partial write; the
    temporary file is removed if ``write`` fails.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the usual permissions
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)


def save_spamesh(spa: SPAMesh, path: str | Path) -> None:
    """Write ``spa`` to ``path`` (.npz) atomically: temp file in the same folder + rename."""
    arrays = {
        "points_m": spa.points_m,
        "tetra": spa.tetra,
        "triangles": spa.mesh.cells[1].data,
        "cell_types": np.array([c.type for c in spa.mesh.cells]),
        "meta_json": np.array(json.dumps(spa.meta, sort_keys=True)),
    }
    arrays.update({f"set_{k}": v[1] for k, v in spa.mesh.cell_sets.items() if k != "body"})

    def write(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)

    atomic_write(path, write)


def load_spamesh(path: str | Path, design: SPADesign, settings: MeshSettings) -> SPAMesh:
    """Read a mesh written by :func:`save_spamesh`; ``meta["cache_hit"]`` is set True."""
    with np.load(Path(path), allow_pickle=False) as z:
        tet_type, tri_type = (str(t) for t in z["cell_types"])
        tets, tris = z["tetra"], z["triangles"]
        empty = np.zeros(0, dtype=np.int64)
        cell_sets = {"body": [np.arange(len(tets)), empty]}
        cell_sets.update({k[4:]: [empty, z[k]] for k in z.files if k.startswith("set_")})
        mesh = meshio.Mesh(z["points_m"], [(tet_type, tets), (tri_type, tris)], cell_sets=cell_sets)
        meta = json.loads(str(z["meta_json"]))
    meta["cache_hit"] = True
    return SPAMesh(mesh=mesh, design=design, settings=settings, meta=meta)
