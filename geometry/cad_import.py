"""An actuator body from a file: STEP (OpenCASCADE), STL (a closed surface) or MSH (a volume mesh).

:func:`import_cad` reads the file, applies the user's :class:`CADTransform` (units, then a
4x4 matrix or a rotation and a translation), tags the boundary (:mod:`geometry.cad_groups`:
clamp face, tip face, cavity, outer surface), meshes STEP and STL bodies with the settings
and options of :func:`geometry.mesh_design`, and moves the result into the frame of
docs/INTERFACES.md: origin at the centre of the clamp face's bounding box (a hole such as the
inlet does not move it), x toward the tip. A ``.msh`` is taken as it is (its tetrahedra,
and its physical groups ``clamp``, ``cavity`` and ``tip`` if it names them).

What to read and how to place it is a :class:`geometry.cad_body.CADBody`; the ``.msh``
reader is :mod:`geometry.cad_msh`.
"""

from __future__ import annotations

import hashlib
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path

import gmsh
import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from geometry.cad import SolidTags
from geometry.cad_body import CAD_SUFFIXES, CADBody, CADImportError, CADTransform
from geometry.cad_groups import split_boundary, touching_pairs
from geometry.cad_msh import read_msh
from geometry.estimate import check_volume_mesh_size
from geometry.meshing import (
    MESHER_VERSION,
    MeshSettings,
    _gmsh_model,
    cavity_edge_length,
    generate_volume_mesh,
    mesh_meta,
)
from geometry.spamesh import SPAMesh, _linear_triangles
from geometry.store import load_spamesh, save_spamesh

__all__ = ["CAD_SUFFIXES", "CADBody", "CADImportError", "CADMesh", "CADTransform", "import_cad"]

logger = logging.getLogger(__name__)

#: Bumped whenever the import changes what a cached imported mesh holds.
CAD_IMPORT_VERSION = 1
#: Angle (deg) between facets of an STL at which gmsh starts a new surface.
_STL_FEATURE_ANGLE_DEG = 40.0


@dataclass(frozen=True, eq=False)
class CADMesh(SPAMesh):
    """An :class:`SPAMesh` of an imported body; ``design`` is its :class:`CADBody`.

    Its cavity may be closed (no inlet opening): then :meth:`cavity_surface_m` is the cavity
    facets as they are.
    """

    design: CADBody

    def cavity_surface_m(self) -> tuple[np.ndarray, np.ndarray]:
        """Closed cavity surface (flat triangles, normals out of the cavity), see
        :meth:`SPAMesh.cavity_surface_m`."""
        tris = _linear_triangles(self.facets("cavity"))
        if trimesh.Trimesh(self.points_m, tris, process=False).is_watertight:
            return self.points_m, tris[:, ::-1]
        return super().cavity_surface_m()


def cad_cache_key(body: CADBody, settings: MeshSettings) -> str:
    """File stem of a cached imported mesh: body hash + settings hash + versions."""
    text = (f"{body.content_hash()}:{settings.content_hash()}:{MESHER_VERSION}:"
            f"{CAD_IMPORT_VERSION}")
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def import_cad(body: CADBody, settings: MeshSettings | None = None,
               cache_dir: str | Path | None = None,
               max_elements: int | None = None) -> CADMesh:
    """Tetrahedral mesh of an imported body, with the facet groups the solver needs.

    Parameters
    ----------
    body : CADBody
    settings : MeshSettings, optional
        As for :func:`geometry.mesh_design` (``wall_size_mm`` refines along the cavity); a
        ``.msh`` keeps its own elements. Default ``MeshSettings()``.
    cache_dir : path, optional
        Folder of cached meshes ``<cad_cache_key>.npz``. None: no cache.
    max_elements : int, optional
        Refuse (:class:`geometry.errors.MeshTooLargeError`) a STEP/STL mesh estimated above
        this many tetrahedra, before meshing.

    Returns
    -------
    CADMesh
        Points in metres in the frame of docs/INTERFACES.md; facet groups ``clamp``,
        ``tip``, ``cavity`` and ``outer``; ``meta`` as for ``mesh_design`` plus
        ``"cad_hash"``, ``"cad_kind"`` and ``"frame_shift_mm"`` (what was subtracted).

    Raises
    ------
    CADImportError
        Unreadable file, unknown kind, no solid, or an STL that is not closed.
    geometry.cad_groups.CADGroupError
        A group is not found (the message says how to give it).
    """
    settings = MeshSettings() if settings is None else settings
    path = None if cache_dir is None else Path(cache_dir) / f"{cad_cache_key(body, settings)}.npz"
    if path is not None and path.exists():
        logger.debug("CAD mesh cache hit %s", path)
        spa = load_spamesh(path, body, settings)
        return CADMesh(mesh=spa.mesh, design=body, settings=settings, meta=spa.meta)
    t0 = time.perf_counter()
    if body.kind == "msh":
        mesh, shift_mm, min_sicn = read_msh(body)
    else:
        with _gmsh_model("cad"):
            tags, volume_mm3 = (_load_step if body.kind == "step" else _load_stl)(body)
            if max_elements is not None:
                edges = settings.edge_size_for(None)
                length = 0.0 if edges is None else cavity_edge_length(tags)
                check_volume_mesh_size(volume_mm3, settings.size_mm, settings.wall_size_mm,
                                       max_elements, edge_size_mm=edges, edge_length_mm=length)
            shift_mm = _clamp_centre_mm(tags.clamp)
            mesh, min_sicn = generate_volume_mesh(tags, settings, None)
        mesh.points = mesh.points - shift_mm * 1e-3
    meta = mesh_meta(mesh, min_sicn, t0, settings, body)
    meta.update(cad_hash=body.sha256, cad_kind=body.kind,
                frame_shift_mm=[float(v) for v in shift_mm])
    logger.info("imported %s: %d nodes, %d tets in %.1f s", body.path, meta["n_nodes"],
                meta["n_tets"], meta["mesh_time_s"])
    spa = CADMesh(mesh=mesh, design=body, settings=settings, meta=meta)
    if path is not None:
        save_spamesh(spa, path)
    return spa


def _load_step(body: CADBody) -> tuple[SolidTags, float]:
    """Read the STEP file into the current gmsh model (mm), transform it, tag its faces;
    also its volume (mm^3)."""
    occ = gmsh.model.occ
    gmsh.option.setString("Geometry.OCCTargetUnit", "MM")
    try:
        shapes = occ.importShapes(body.path)
    except Exception as exc:  # gmsh raises a bare Exception with OCC's message
        raise CADImportError(f"{body.path}: not a readable STEP file ({exc})") from None
    solids = [(d, t) for d, t in shapes if d == 3]
    if not solids:
        raise CADImportError(f"{body.path}: holds no solid (only {len(shapes)} surfaces or "
                             "curves); export the actuator as a closed solid body")
    if len(solids) > 1:  # e.g. a body and its strain-limiting layer as two solids
        solids, _ = occ.fuse(solids[:1], solids[1:])
    if len(solids) != 1:
        raise CADImportError(f"{body.path}: holds {len(solids)} separate solids; give one body")
    _place_solid(solids, body.transform.affine())
    occ.synchronize()
    return _tag_surfaces(body, solids[0][1]), abs(occ.getMass(*solids[0]))


def _place_solid(solids: list[tuple[int, int]], affine: np.ndarray) -> None:
    """Apply ``affine`` (4, 4) to OCC solids. A turn, a move and a uniform scale are applied
    as such, which keeps planes planes and cylinders cylinders; a general matrix turns the
    surfaces into B-splines (OpenCASCADE's general transform), so it is used only if needed."""
    occ = gmsh.model.occ
    linear = affine[:3, :3]
    scale = abs(np.linalg.det(linear)) ** (1.0 / 3.0)
    turn = linear / scale
    if not (np.allclose(turn @ turn.T, np.eye(3), atol=1e-12) and np.linalg.det(turn) > 0):
        occ.affineTransform(solids, affine[:3].ravel().tolist())
        return
    if not math.isclose(scale, 1.0, rel_tol=1e-12):
        occ.dilate(solids, 0.0, 0.0, 0.0, scale, scale, scale)
    axis_angle = Rotation.from_matrix(turn).as_rotvec()
    angle = float(np.linalg.norm(axis_angle))
    if angle > 1e-12:
        occ.rotate(solids, 0.0, 0.0, 0.0, *(axis_angle / angle), angle)
    if np.any(affine[:3, 3]):
        occ.translate(solids, *affine[:3, 3])


def _load_stl(body: CADBody) -> tuple[SolidTags, float]:
    """Read a closed STL surface, transform it, split it into faces at sharp edges, make the
    volume inside it (the gmsh STL-remeshing recipe) and tag its faces; also its volume
    (mm^3)."""
    try:
        surface = trimesh.load_mesh(body.path, file_type="stl")
    except Exception as exc:  # trimesh raises many kinds for a broken file
        raise CADImportError(f"{body.path}: not a readable STL file ({exc})") from None
    if not isinstance(surface, trimesh.Trimesh) or len(surface.faces) == 0:
        raise CADImportError(f"{body.path}: holds no triangles")
    if not surface.is_watertight:
        raise CADImportError(
            f"{body.path}: the STL surface is not closed (open or non-manifold edges), so it "
            "bounds no solid; repair it (close the holes) or export a STEP solid")
    gmsh.merge(body.path)
    gmsh.model.mesh.affineTransform(body.transform.affine()[:3].ravel().tolist())
    gmsh.model.mesh.classifySurfaces(math.radians(_STL_FEATURE_ANGLE_DEG), True, True)
    gmsh.model.mesh.createGeometry()
    surfaces = [t for _, t in gmsh.model.getEntities(2)]
    loop = gmsh.model.geo.addSurfaceLoop(surfaces)
    volume = gmsh.model.geo.addVolume([loop])
    gmsh.model.geo.synchronize()
    affine = body.transform.affine()[:3, :3]
    return _tag_surfaces(body, volume), abs(surface.volume * np.linalg.det(affine))


def _tag_surfaces(body: CADBody, volume: int) -> SolidTags:
    """Clamp, tip, cavity and outer surfaces of ``volume`` (see :mod:`geometry.cad_groups`)."""
    surfaces = [abs(t) for _, t in gmsh.model.getBoundary([(3, volume)], combined=False,
                                                           oriented=False)]
    boxes = np.array([gmsh.model.getBoundingBox(2, s) for s in surfaces])
    owner, curve = [], []
    for i, s in enumerate(surfaces):
        for _, c in gmsh.model.getBoundary([(2, s)], combined=False, oriented=False):
            owner.append(i)
            curve.append(abs(c))
    groups = split_boundary(boxes[:, [0, 3]], touching_pairs(np.array(owner), np.array(curve)),
                            clamp_x_mm=body.clamp_x_mm, tip_x_mm=body.tip_x_mm,
                            source=body.path)
    tags = {k: tuple(surfaces[i] for i in v) for k, v in groups.items()}
    return SolidTags(body=volume, **tags)


def _clamp_centre_mm(clamp: tuple[int, ...]) -> np.ndarray:
    """Centre (mm) of the bounding box of the clamp surfaces in the current gmsh model."""
    boxes = np.array([gmsh.model.getBoundingBox(2, s) for s in clamp])
    return 0.5 * (boxes[:, :3].min(axis=0) + boxes[:, 3:].max(axis=0))
