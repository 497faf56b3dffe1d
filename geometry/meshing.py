"""Tetrahedral meshing of an :class:`SPADesign` with gmsh, and the mesh cache."""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import logging
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import gmsh
import meshio
import numpy as np

from geometry.cad import SolidTags, build_solid
from geometry.design import SPADesign
from geometry.hashing import fields_hash
from geometry.orientation import orient_facets_outward, orient_tets_positive
from geometry.spamesh import SPAMesh
from geometry.store import load_spamesh, save_spamesh

logger = logging.getLogger(__name__)

#: Bumped whenever the CAD or meshing procedure changes what a cached mesh holds.
MESHER_VERSION = 1

#: Edge refinement (``MeshSettings.edge_size_mm``): the size grows by this many mm per mm of
#: distance from the cavity's edges; the distance is sampled at this many points per curve.
_EDGE_GRADING = 1.0
_EDGE_SAMPLING = 200
#: gmsh element type codes: (tetra, triangle) for order 1 and 2.
_GMSH_TYPES = {1: (4, 2), 2: (11, 9)}
#: gmsh tet10 node order -> VTK/meshio tetra10 (gmsh's last two edges are (3,2), (3,1)).
_TET10_GMSH_TO_VTK = np.array([0, 1, 2, 3, 4, 5, 6, 7, 9, 8])
_MM_TO_M = 1e-3
#: Facet groups on the triangle block; together they are the whole boundary of the body.
FACET_GROUPS = ("clamp", "tip", "cavity", "outer")


@dataclass(frozen=True)
class MeshSettings:
    """How to mesh a design. Sizes in mm.

    Parameters
    ----------
    size_mm : float
        Target tetrahedron edge length away from the chamber walls.
    order : int
        1 (tetra/triangle) or 2 (tetra10/triangle6, mid-edge nodes on straight edges).
    wall_size_mm : float or None
        Element size on the cavity walls, growing to ``size_mm`` over a distance of
        ``size_mm`` (a gmsh distance/threshold field). None or >= ``size_mm``: no extra
        refinement; both faces of every wall are meshed, so even then each 1 mm wall has
        one (P2) element through its thickness. Default design at 4 mm, P2: 52k DOFs
        without the field, 131k with ``wall_size_mm=2`` (benchmarks/RESULTS.md).
    seed : int
        gmsh ``Mesh.RandomSeed``; equal settings give the same mesh.
    edge_size_mm : float or None
        Element size at the cavity's edges (every curve where two cavity faces meet: the
        chambers' corners, the channel's and the inlet's rims), growing by 1 mm per mm of
        distance up to ``size_mm`` (a gmsh distance/threshold field on the curves). The sharp
        re-entrant edges are stress singularities: at theta = 35 deg the chambers' acute
        corners make the tip's direction converge slowly under wall refinement alone, and
        grading toward the edges is what converges (benchmarks/RESULTS.md). None or >= the
        wall size: no edge refinement. Left out of :meth:`to_dict` and :meth:`content_hash`
        when None, so meshes, curves and files made before this field existed read the same.
    """

    size_mm: float = 4.0
    order: int = 2
    wall_size_mm: float | None = None
    seed: int = 0
    edge_size_mm: float | None = None

    def __post_init__(self) -> None:
        if isinstance(self.size_mm, bool) or not (0.0 < float(self.size_mm) < float("inf")):
            raise ValueError(f"size_mm must be finite and > 0, got {self.size_mm!r}")
        object.__setattr__(self, "size_mm", float(self.size_mm))
        if self.order not in (1, 2) or isinstance(self.order, bool):
            raise ValueError(f"order must be 1 or 2, got {self.order!r}")
        object.__setattr__(self, "order", int(self.order))
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")
        for name in ("wall_size_mm", "edge_size_mm"):
            value = getattr(self, name)
            if value is not None:
                if isinstance(value, bool) or not 0.0 < float(value) < float("inf"):
                    raise ValueError(f"{name} must be None or finite and > 0, got {value!r}")
                object.__setattr__(self, name, float(value))

    def wall_size_for(self, design: SPADesign) -> float:
        """Effective wall element size (mm) for ``design``, at most ``size_mm``."""
        return self.size_mm if self.wall_size_mm is None else min(self.wall_size_mm, self.size_mm)

    def edge_size_for(self, design: SPADesign | None) -> float | None:
        """Effective edge element size (mm), or None where it would not refine (>= the wall
        size)."""
        wall = self.wall_size_for(design)
        return None if self.edge_size_mm is None or self.edge_size_mm >= wall else self.edge_size_mm

    def to_dict(self) -> dict:
        """The fields as plain data, ``edge_size_mm`` only when set (so files and keys made
        before it existed read the same)."""
        fields = dataclasses.asdict(self)
        if self.edge_size_mm is None:
            del fields["edge_size_mm"]
        return fields

    def content_hash(self) -> str:
        """Stable SHA-256 hex digest of :meth:`to_dict`."""
        return fields_hash(type(self).__name__, self.to_dict())


def cache_key(design: SPADesign, settings: MeshSettings) -> str:
    """File stem of the cached mesh: design hash + settings hash + mesher version."""
    text = f"{design.content_hash()}:{settings.content_hash()}:{MESHER_VERSION}"
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def mesh_design(
    design: SPADesign,
    settings: MeshSettings | None = None,
    cache_dir: str | Path | None = None,
) -> SPAMesh:
    """Mesh ``design`` (or load the cached mesh).

    Parameters
    ----------
    design : SPADesign
    settings : MeshSettings, optional
        Defaults to ``MeshSettings()``.
    cache_dir : path, optional
        Folder of cached meshes ``<cache_key>.npz``; written atomically. None: no cache.

    Returns
    -------
    SPAMesh
        Points in metres; ``meta["cache_hit"]`` tells whether it came from the cache.

    Notes
    -----
    gmsh is a process-wide singleton: mesh in parallel with processes, not threads. Equal
    design, settings and gmsh version give the identical mesh (seeded, one thread).
    """
    settings = MeshSettings() if settings is None else settings
    path = None if cache_dir is None else Path(cache_dir) / f"{cache_key(design, settings)}.npz"
    if path is not None and path.exists():
        logger.debug("mesh cache hit %s", path)
        return load_spamesh(path, design, settings)
    t0 = time.perf_counter()
    with _gmsh_model("spa"):
        tags = build_solid(design)
        mesh, min_sicn = generate_volume_mesh(tags, settings, design)
    meta = mesh_meta(mesh, min_sicn, t0, settings, design)
    logger.info(
        "meshed theta=%g: %d nodes, %d tets, minSICN %.3f in %.1f s",
        design.theta_deg,
        meta["n_nodes"],
        meta["n_tets"],
        min_sicn,
        meta["mesh_time_s"],
    )
    spa = SPAMesh(mesh=mesh, design=design, settings=settings, meta=meta)
    if path is not None:
        save_spamesh(spa, path)
    return spa


@contextlib.contextmanager
def _gmsh_model(name: str) -> Iterator[None]:
    """A fresh gmsh model; initialises and finalises gmsh unless it is already running."""
    owner = not gmsh.isInitialized()
    if owner:
        gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add(name)
        yield
    finally:
        gmsh.model.remove()
        if owner:
            gmsh.finalize()


def _set_options(design: SPADesign, settings: MeshSettings, tags: SolidTags) -> None:
    wall = settings.wall_size_for(design)
    opt = gmsh.option.setNumber
    opt("General.NumThreads", 1)
    opt("Mesh.RandomSeed", settings.seed)
    opt("Mesh.Algorithm", 6)  # Frontal-Delaunay surfaces
    opt("Mesh.Algorithm3D", 1)  # Delaunay
    opt("Mesh.OptimizeNetgen", 1)
    opt("Mesh.MeshSizeMax", settings.size_mm)
    opt("Mesh.MeshSizeMin", wall)
    opt("Mesh.MeshSizeFromCurvature", 0)
    opt("Mesh.SecondOrderLinear", 1)  # straight mid-edge nodes: P2 elements as valid as P1
    opt("Mesh.ElementOrder", 1)
    sizes = []
    if wall < settings.size_mm:
        sizes.append(_threshold("SurfacesList", list(tags.cavity), 40, wall, settings.size_mm,
                                settings.size_mm))
    edge = settings.edge_size_for(design)
    if edge is not None:
        opt("Mesh.MeshSizeMin", edge)
        sizes.append(_threshold("CurvesList", cavity_edges(tags), _EDGE_SAMPLING, edge,
                                settings.size_mm, (settings.size_mm - edge) / _EDGE_GRADING))
    if len(sizes) > 1:
        both = gmsh.model.mesh.field.add("Min")
        gmsh.model.mesh.field.setNumbers(both, "FieldsList", sizes)
        sizes = [both]
    if sizes:
        gmsh.model.mesh.field.setAsBackgroundMesh(sizes[0])


def _threshold(entities: str, tags: list[int], sampling: int, size_min: float,
               size_max: float, dist_max: float) -> int:
    """A gmsh threshold field: ``size_min`` at the entities (``"SurfacesList"`` or
    ``"CurvesList"``), growing linearly to ``size_max`` at ``dist_max`` mm; its tag."""
    field = gmsh.model.mesh.field
    dist = field.add("Distance")
    field.setNumbers(dist, entities, tags)
    field.setNumber(dist, "Sampling", sampling)
    thr = field.add("Threshold")
    field.setNumber(thr, "InField", dist)
    field.setNumber(thr, "SizeMin", size_min)
    field.setNumber(thr, "SizeMax", size_max)
    field.setNumber(thr, "DistMin", 0.0)
    field.setNumber(thr, "DistMax", dist_max)
    return thr


def cavity_edges(tags: SolidTags) -> list[int]:
    """The curves bounding the cavity's faces (gmsh tags; the model must be synchronised)."""
    return sorted({abs(c) for s in tags.cavity
                   for _, c in gmsh.model.getBoundary([(2, s)], oriented=False)})


def cavity_edge_length(tags: SolidTags) -> float:
    """Total length of :func:`cavity_edges`, in the model's units: OpenCASCADE curves by
    their exact length, discrete ones (an STL's) by their line segments."""
    total = 0.0
    for c in cavity_edges(tags):
        if gmsh.model.getType(1, c) != "Discrete curve":
            total += gmsh.model.occ.getMass(1, c)
            continue
        _, _, nodes = gmsh.model.mesh.getElements(1, c)
        for pair in np.concatenate(nodes or [[]]).astype(np.int64).reshape(-1, 2):
            a, b = (gmsh.model.mesh.getNode(int(t))[0] for t in pair)
            total += float(np.linalg.norm(np.subtract(a, b)))
    return total


def generate_volume_mesh(tags: SolidTags, settings: MeshSettings,
                         design: SPADesign | None) -> tuple[meshio.Mesh, float]:
    """Mesh the solid in the current gmsh model; ``(mesh in metres, min SICN)``.

    ``design`` sizes the cavity walls (None: ``settings.wall_size_mm`` or the global size).
    """
    _set_options(design, settings, tags)
    gmsh.model.mesh.generate(3)
    if settings.order == 2:
        gmsh.model.mesh.setOrder(2)
    return _extract(tags, settings.order)


def mesh_meta(mesh: meshio.Mesh, min_sicn: float, t0: float, settings: MeshSettings,
              design) -> dict:
    """The metadata every mesh carries: counts, quality, time since ``t0`` (s), versions and
    the hashes of ``design`` (an `SPADesign` or any body with ``content_hash()``) and settings,
    and ``edge_size_mm`` where the edges were refined."""
    edge = settings.edge_size_for(design if isinstance(design, SPADesign) else None)
    return ({} if edge is None else {"edge_size_mm": edge}) | {
        "n_nodes": int(len(mesh.points)),
        "n_tets": int(len(mesh.cells[0].data)),
        "n_facets": int(len(mesh.cells[1].data)),
        "min_sicn": float(min_sicn),
        "mesh_time_s": time.perf_counter() - t0,
        "wall_size_mm": settings.wall_size_for(design if isinstance(design, SPADesign) else None),
        "gmsh_version": gmsh.__version__,
        "mesher_version": MESHER_VERSION,
        "design_hash": design.content_hash(),
        "settings_hash": settings.content_hash(),
        "cache_hit": False,
    }

def _extract(tags: SolidTags, order: int) -> tuple[meshio.Mesh, float]:
    """Body tets and tagged boundary facets as a meshio mesh in metres; also min SICN."""
    tet_type, tri_type = _GMSH_TYPES[order]
    node_tags, coords, _ = gmsh.model.mesh.getNodes()
    coords = coords.reshape(-1, 3)
    el_tags, el_nodes = gmsh.model.mesh.getElementsByType(tet_type, tags.body)
    tets = el_nodes.reshape(len(el_tags), -1).astype(np.int64)
    min_sicn = float(np.min(gmsh.model.mesh.getElementQualities(el_tags, "minSICN")))
    if order == 2:
        tets = tets[:, _TET10_GMSH_TO_VTK]
    used = np.unique(tets)
    tag_to_coord = dict(zip(node_tags.tolist(), range(len(node_tags)), strict=True))
    points = coords[[tag_to_coord[t] for t in used.tolist()]] * _MM_TO_M
    tets = np.searchsorted(used, tets)
    tri_blocks, sets = [], {}
    start = 0
    for name in FACET_GROUPS:
        faces = [gmsh.model.mesh.getElementsByType(tri_type, s)[1] for s in getattr(tags, name)]
        tri = np.concatenate(faces).reshape(-1, 3 * order).astype(np.int64)
        if not np.isin(tri, used).all():
            raise RuntimeError(f"facet group {name!r} has nodes outside the tetrahedra")
        tri_blocks.append(np.searchsorted(used, tri))
        sets[name] = np.arange(start, start + len(tri))
        start += len(tri)
    tets = orient_tets_positive(points, tets)
    tris = orient_facets_outward(points, tets, np.concatenate(tri_blocks))
    names = ("tetra", "triangle") if order == 1 else ("tetra10", "triangle6")
    empty = np.zeros(0, dtype=np.int64)
    cell_sets = {"body": [np.arange(len(tets)), empty]}
    cell_sets.update({k: [empty, v] for k, v in sets.items()})
    mesh = meshio.Mesh(points, [(names[0], tets), (names[1], tris)], cell_sets=cell_sets)
    return mesh, min_sicn
