"""Verification geometries with closed-form answers: a block and a thick-walled tube sector.

Both meshes are structured hexahedral grids split into six tetrahedra each (Kuhn
triangulation, conforming across neighbours), returned in the project's meshio layout:
blocks ``[tetra, triangle]``, ``cell_sets["body"]`` on the tetra block and one named facet
group per face on the triangle block. Points are in metres.

Closed forms (incompressible, isochoric invariants; see `fea.material`):

- uniaxial tension, nominal stress ``P(λ) = dW/dλ`` along ``(λ, λ^-1/2, λ^-1/2)``;
- plane-strain inflation of a thick-walled tube (Rivlin): with inner stretch ``λ_i = r_i/R_i``
  the material maps ``r^2 = R^2 + R_i^2 (λ_i^2 - 1)`` and the inner pressure is
  ``p = ∫ (σ_θ - σ_r) / r dr = ∫_{λ_o}^{λ_i} P(λ) / (λ^2 - 1) dλ`` with ``P = dW/dλ`` along the
  planar path ``(λ, 1, 1/λ)``.
"""

from __future__ import annotations

import itertools

import meshio
import numpy as np
from numpy.typing import NDArray
from scipy.integrate import quad

from fea.material import MooneyRivlin, path_derivatives

__all__ = [
    "TUBE_SECTOR_SUPPORTS",
    "VERIFICATION_MATERIAL",
    "block_mesh",
    "boundary_facets",
    "random_state",
    "tube_inflation_pressure_pa",
    "tube_sector_mesh",
    "uniaxial_nominal_stress_pa",
]

#: All five constants non-zero; K / mu0 ~ 770, so the incompressible closed forms apply.
VERIFICATION_MATERIAL = MooneyRivlin.from_mpa(c10=1.0, c01=0.3, c20=0.05, c11=0.02, c02=0.01,
                                              bulk_modulus=2000.0)
#: Supports of `tube_sector_mesh` for plane strain: symmetry planes and both z faces.
TUBE_SECTOR_SUPPORTS = {"sym_x": "x", "sym_y": "y", "z0": "z", "z1": "z"}

#: Relative tolerance on a parametric coordinate to put a boundary facet on a face.
_FACE_TOL = 1e-9


def _kuhn_tets(shape: tuple[int, int, int]) -> NDArray:
    """Tetrahedra (n, 4) of a structured grid of ``shape`` cells, nodes numbered C-order."""
    nx, ny, nz = shape
    idx = np.arange((nx + 1) * (ny + 1) * (nz + 1)).reshape(nx + 1, ny + 1, nz + 1)
    i, j, k = (a.ravel() for a in np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz),
                                              indexing="ij"))
    tets = []
    for perm in itertools.permutations(range(3)):
        corner = np.zeros((3, i.size), dtype=int)
        path = [idx[i, j, k]]
        for axis in perm:
            corner[axis] += 1
            path.append(idx[i + corner[0], j + corner[1], k + corner[2]])
        tets.append(np.stack(path, axis=1))
    return np.concatenate(tets)


def _orient(points: NDArray, tets: NDArray) -> NDArray:
    """Tetrahedra reordered to positive volume."""
    p = points[tets]
    vol = np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p[:, 3] - p[:, 0])
    tets = tets.copy()
    tets[vol < 0, 1], tets[vol < 0, 2] = tets[vol < 0, 2], tets[vol < 0, 1].copy()
    return tets


def boundary_facets(points: NDArray, tets: NDArray) -> NDArray:
    """Boundary triangles (n_f, 3) of a tetra mesh, numbered with outward normals.

    Parameters
    ----------
    points : ndarray, shape (n_nodes, 3)
    tets : ndarray, shape (n_el, 4)
        Positively oriented tetrahedra.
    """
    faces = tets[:, [[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]]].reshape(-1, 3)
    key = np.sort(faces, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    outer = faces[counts[inverse.ravel()] == 1]
    return outer


def _as_meshio(points: NDArray, tets: NDArray, groups: dict[str, NDArray]) -> meshio.Mesh:
    tris = np.concatenate(list(groups.values()))
    offsets = np.cumsum([0] + [len(g) for g in groups.values()])
    cell_sets = {"body": [np.arange(len(tets)), np.array([], dtype=int)]}
    for (name, _), start, stop in zip(groups.items(), offsets[:-1], offsets[1:], strict=True):
        cell_sets[name] = [np.array([], dtype=int), np.arange(start, stop)]
    return meshio.Mesh(points, [("tetra", tets), ("triangle", tris)], cell_sets=cell_sets)


def _grid_mesh(param: NDArray, points: NDArray, shape: tuple[int, int, int],
               names: tuple[str, str, str, str, str, str]) -> meshio.Mesh:
    """Mesh of a mapped grid; ``param`` holds node coordinates in [0, 1]^3, ``names`` the faces
    at (u=0, u=1, v=0, v=1, w=0, w=1)."""
    tets = _orient(points, _kuhn_tets(shape))
    facets = boundary_facets(points, tets)
    centre = param[facets].mean(axis=1)
    groups = {}
    for axis in range(3):
        for side in (0, 1):
            on = np.abs(centre[:, axis] - side) < _FACE_TOL
            groups[names[2 * axis + side]] = facets[on]
    return _as_meshio(points, tets, groups)


def _unit_grid(shape: tuple[int, int, int]) -> NDArray:
    axes = [np.linspace(0.0, 1.0, n + 1) for n in shape]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def block_mesh(size_m: tuple[float, float, float], shape: tuple[int, int, int]) -> meshio.Mesh:
    """Box ``[0, a] x [0, b] x [0, c]`` (m) with ``shape`` grid cells, split into tetrahedra.

    Facet groups: ``x0``, ``x1``, ``y0``, ``y1``, ``z0``, ``z1`` (the faces at the lower and upper
    coordinate of each axis).
    """
    if len(size_m) != 3 or min(size_m) <= 0:
        raise ValueError(f"size_m must be three positive lengths in m, got {size_m!r}")
    if len(shape) != 3 or min(shape) < 1:
        raise ValueError(f"shape must be three cell counts >= 1, got {shape!r}")
    param = _unit_grid(shape)
    return _grid_mesh(param, param * np.asarray(size_m, dtype=float), tuple(shape),
                      ("x0", "x1", "y0", "y1", "z0", "z1"))


def tube_sector_mesh(inner_radius_m: float, outer_radius_m: float, thickness_m: float,
                     shape: tuple[int, int, int] = (4, 12, 1)) -> meshio.Mesh:
    """Quarter of a thick-walled tube, ``x, y >= 0``, ``z`` in ``[0, thickness]`` (m).

    ``shape`` counts cells along (radius, angle, z). Facet groups: ``inner``, ``outer``,
    ``sym_y`` (the face on y = 0), ``sym_x`` (on x = 0), ``z0``, ``z1``.
    """
    if not 0 < inner_radius_m < outer_radius_m or thickness_m <= 0:
        raise ValueError(
            "need 0 < inner_radius_m < outer_radius_m and thickness_m > 0, got "
            f"{inner_radius_m!r}, {outer_radius_m!r}, {thickness_m!r}")
    param = _unit_grid(shape)
    r = inner_radius_m + (outer_radius_m - inner_radius_m) * param[:, 0]
    phi = 0.5 * np.pi * param[:, 1]
    points = np.stack([r * np.cos(phi), r * np.sin(phi), thickness_m * param[:, 2]], axis=1)
    return _grid_mesh(param, points, tuple(shape),
                      ("inner", "outer", "sym_y", "sym_x", "z0", "z1"))


def uniaxial_nominal_stress_pa(material: MooneyRivlin, stretch: float | NDArray) -> NDArray:
    """Incompressible uniaxial nominal (first Piola-Kirchhoff) stress (Pa) at ``stretch``."""
    return path_derivatives(material.constants_pa, stretch, "uniaxial")[0]


def tube_inflation_pressure_pa(material: MooneyRivlin, inner_radius_m: float,
                               outer_radius_m: float, inner_stretch: float) -> float:
    """Inner pressure (Pa) that inflates an incompressible plane-strain tube to ``inner_stretch``.

    Parameters
    ----------
    material : MooneyRivlin
        Only the isochoric constants enter (incompressible limit).
    inner_radius_m, outer_radius_m : float
        Reference radii (m).
    inner_stretch : float
        Hoop stretch ``r_i / R_i`` of the inner surface (> 1 inflates).
    """
    if inner_stretch <= 0:
        raise ValueError(f"inner_stretch must be > 0, got {inner_stretch!r}")
    shift = inner_radius_m**2 * (inner_stretch**2 - 1.0)  # r^2 - R^2, the same for all R
    outer_stretch = np.sqrt(1.0 + shift / outer_radius_m**2)
    c = material.constants_pa

    def integrand(lam: float) -> float:
        return float(path_derivatives(c, lam, "planar")[0]) / (lam**2 - 1.0)

    if abs(inner_stretch - 1.0) < 1e-12:
        return 0.0
    value, _ = quad(integrand, outer_stretch, inner_stretch, epsabs=0.0, epsrel=1e-12)
    return float(value)


def random_state(model, u_scale_m: float, p_scale_pa: float = 0.0, seed: int = 0) -> NDArray:
    """A random free-DOF vector of a `fea.problem.TLModel`: displacements ~ N(0, u_scale_m),
    pressures (mixed form) ~ N(0, p_scale_pa) - a deformed, out-of-balance state for checking
    and timing tangents and residuals (keep ``u_scale_m`` well below the element size)."""
    rng = np.random.default_rng(seed)
    x = np.zeros(model.n_free)
    for name, scale in (("u", u_scale_m), ("p", p_scale_pa)):
        rows = model.problem.equations.variables.adi.indx.get(name)
        if rows is not None:
            x[rows] = scale * rng.standard_normal(rows.stop - rows.start)
    return x
