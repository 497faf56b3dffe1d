"""An actuator body from a file: STEP (OpenCASCADE), STL (a closed surface) or MSH (a volume mesh).

:func:`import_cad` reads the file, applies the user's :class:`CADTransform` (units, then a
4x4 matrix or a rotation and a translation), tags the boundary (:mod:`geometry.cad_groups`:
clamp face, tip face, cavity, outer surface), meshes STEP and STL bodies with the settings
and options of :func:`geometry.mesh_design`, and moves the result into the frame of
docs/INTERFACES.md: origin at the centre of the clamp face's bounding box (a hole such as the
inlet does not move it), x toward the tip. A ``.msh`` is taken as it is (its tetrahedra,
and its physical groups ``clamp``, ``cavity`` and ``tip`` if it names them).

>>> t = CADTransform(units="m", rotate_deg=(0.0, 0.0, 90.0))
>>> (t.affine() @ [0.1, 0.0, 0.0, 1.0]).round(9).tolist()   # 0.1 m along x -> 100 mm along y
[0.0, 100.0, 0.0, 1.0]
"""

from __future__ import annotations

import hashlib
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import gmsh
import meshio
import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from geometry.cad import SolidTags
from geometry.cad_groups import split_boundary
from geometry.errors import GeometryError
from geometry.estimate import check_volume_mesh_size
from geometry.hashing import content_hash
from geometry.meshing import (
    FACET_GROUPS,
    MESHER_VERSION,
    MeshSettings,
    _extract,
    _gmsh_model,
    _set_options,
)
from geometry.orientation import orient_facets_outward, orient_tets_positive
from geometry.spamesh import SPAMesh, _linear_triangles
from geometry.store import load_spamesh, save_spamesh

__all__ = ["CAD_SUFFIXES", "CADBody", "CADImportError", "CADMesh", "CADTransform", "import_cad"]

logger = logging.getLogger(__name__)

#: File kinds :func:`import_cad` reads, by suffix (lower case).
CAD_SUFFIXES = (".step", ".stp", ".stl", ".msh")
#: Bumped whenever the import changes what a cached imported mesh holds.
CAD_IMPORT_VERSION = 1
_UNIT_MM = {"mm": 1.0, "m": 1e3}
#: Angle (deg) between facets of an STL at which gmsh starts a new surface.
_STL_FEATURE_ANGLE_DEG = 40.0
#: Corner-node faces of a tetrahedron, and the same faces as triangle6 of a VTK tetra10.
_TET_FACES = {4: np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]),
              10: np.array([[0, 1, 2, 4, 5, 6], [0, 1, 3, 4, 8, 7], [0, 2, 3, 6, 9, 7],
                            [1, 2, 3, 5, 9, 8]])}


class CADImportError(GeometryError):
    """A CAD or mesh file that cannot be read, is of an unknown kind, or holds no closed body."""


@dataclass(frozen=True)
class CADTransform:
    """How the user places the file's body before the frame convention applies.

    ``x_mm = T R M (scale x_file)``: the file's coordinates in ``units`` are scaled to mm,
    then multiplied by ``matrix`` or turned by ``rotate_deg`` and moved by ``translate_mm``.

    Parameters
    ----------
    units : {"mm", "m"}
        Unit of the coordinates of STL and MSH files (they carry none). STEP files declare
        their unit, and OpenCASCADE reads them in mm: keep "mm" for them.
    rotate_deg : (3,) floats
        Rotations (deg) about the x, then the y, then the z axis through the origin.
    translate_mm : (3,) floats
        Translation (mm), after the rotation.
    matrix : (16,) floats or None
        A 4x4 affine matrix by rows, acting on mm; instead of ``rotate_deg``/``translate_mm``.
    """

    units: str = "mm"
    rotate_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    translate_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    matrix: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.units not in _UNIT_MM:
            raise CADImportError(f"units must be 'mm' or 'm', got {self.units!r}")
        for name, size in (("rotate_deg", 3), ("translate_mm", 3), ("matrix", 16)):
            value = getattr(self, name)
            if value is None:
                continue
            value = tuple(float(v) for v in value)
            if len(value) != size or not all(map(math.isfinite, value)):
                raise CADImportError(f"{name} must be {size} finite numbers, got {value!r}")
            object.__setattr__(self, name, value)
        if self.matrix is None:
            return
        m = np.reshape(self.matrix, (4, 4))
        if any(self.rotate_deg) or any(self.translate_mm):
            raise CADImportError("give either matrix or rotate_deg/translate_mm, not both")
        if not np.allclose(m[3], [0, 0, 0, 1]) or abs(np.linalg.det(m[:3, :3])) < 1e-12:
            raise CADImportError(f"matrix must be affine (last row 0 0 0 1) and invertible, "
                                 f"got {self.matrix!r}")

    def affine(self) -> np.ndarray:
        """The whole transform as a 4x4 matrix from file coordinates to mm."""
        scale = np.diag([_UNIT_MM[self.units]] * 3 + [1.0])
        if self.matrix is not None:
            return np.reshape(self.matrix, (4, 4)) @ scale
        move = np.eye(4)
        for axis, angle in enumerate(self.rotate_deg):
            c, s = math.cos(math.radians(angle)), math.sin(math.radians(angle))
            i, j = [k for k in range(3) if k != axis]
            turn = np.eye(4)
            turn[i, i], turn[i, j], turn[j, i], turn[j, j] = c, -s, s, c
            move = turn @ move
        move[:3, 3] = self.translate_mm
        return move @ scale


@dataclass(frozen=True)
class CADBody:
    """An actuator body in a file and how to place and tag it; the ``design`` of a
    :class:`CADMesh`.

    Build it with :meth:`from_file`, which hashes the file's content.

    Attributes
    ----------
    path : str
    sha256 : str
        Hex digest of the file's bytes.
    transform : CADTransform
    clamp_x_mm, tip_x_mm : float or None
        Planes ``x = value`` (mm, after the transform) of the clamp and the tip face; None:
        the flat end faces at the smallest and the largest x.
    """

    path: str
    sha256: str
    transform: CADTransform = field(default_factory=CADTransform)
    clamp_x_mm: float | None = None
    tip_x_mm: float | None = None

    @classmethod
    def from_file(cls, path: str | Path, transform: CADTransform | None = None, *,
                  clamp_x_mm: float | None = None, tip_x_mm: float | None = None) -> CADBody:
        """Check the suffix and hash the file (``OSError`` if it cannot be read)."""
        path = Path(path)
        if path.suffix.lower() not in CAD_SUFFIXES:
            raise CADImportError(f"{path}: unknown CAD file kind {path.suffix!r}; give a "
                                 f"{', '.join(CAD_SUFFIXES)} file")
        transform = transform or CADTransform()
        if path.suffix.lower() in (".step", ".stp") and transform.units != "mm":
            raise CADImportError(f"{path}: a STEP file declares its own unit (it is read in "
                                 f"mm); units {transform.units!r} apply to STL and MSH only")
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        return cls(str(path), digest, transform, clamp_x_mm, tip_x_mm)

    @property
    def kind(self) -> str:
        """``"step"``, ``"stl"`` or ``"msh"``."""
        suffix = Path(self.path).suffix.lower()
        return "step" if suffix == ".stp" else suffix[1:]

    @property
    def theta_deg(self) -> float:
        """An imported body has no chamber angle: NaN (where curves record one)."""
        return math.nan

    def content_hash(self) -> str:
        """SHA-256 of the file's content, its kind, the transform and the planes (not the
        path: the same file elsewhere is the same body)."""
        text = ":".join([self.sha256, self.kind, content_hash(self.transform),
                         repr(self.clamp_x_mm), repr(self.tip_x_mm)])
        return hashlib.sha256(text.encode()).hexdigest()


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
        mesh, shift_mm, min_sicn = _read_msh(body)
    else:
        with _gmsh_model("cad"):
            tags, volume_mm3 = (_load_step if body.kind == "step" else _load_stl)(body)
            if max_elements is not None:
                check_volume_mesh_size(volume_mm3, settings.size_mm,
                                       settings.wall_size_mm, max_elements)
            shift_mm = _clamp_centre_mm(tags.clamp)
            _set_options(None, settings, tags)  # the design is not used for the options
            gmsh.model.mesh.generate(3)
            if settings.order == 2:
                gmsh.model.mesh.setOrder(2)
            mesh, min_sicn = _extract(tags, settings.order)
        mesh.points = mesh.points - shift_mm * 1e-3
    meta = {
        "n_nodes": int(len(mesh.points)),
        "n_tets": int(len(mesh.cells[0].data)),
        "n_facets": int(len(mesh.cells[1].data)),
        "min_sicn": float(min_sicn),
        "mesh_time_s": time.perf_counter() - t0,
        "wall_size_mm": settings.wall_size_for(None),
        "gmsh_version": gmsh.__version__,
        "mesher_version": MESHER_VERSION,
        "design_hash": body.content_hash(),
        "settings_hash": settings.content_hash(),
        "cad_hash": body.sha256,
        "cad_kind": body.kind,
        "frame_shift_mm": [float(v) for v in shift_mm],
        "cache_hit": False,
    }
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


def touching_pairs(owner: np.ndarray, key: np.ndarray) -> np.ndarray:
    """Pairs (m, 2) of owners that share a key (a curve, an edge): consecutive owners of each
    key after sorting by key."""
    order = np.lexsort((owner, key))
    owner, key = owner[order], key[order]
    same = key[1:] == key[:-1]
    return np.column_stack([owner[:-1][same], owner[1:][same]])


def _read_msh(body: CADBody) -> tuple[meshio.Mesh, np.ndarray, float]:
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
