"""Strain and stress fields of a solved state, per element, from the nodal displacements.

The deformation gradient ``F = I + du/dX`` is evaluated at the 4 points of the degree-2
tetrahedron rule (the solver's default volume quadrature) from the element's shape
functions: linear on ``tetra`` meshes, quadratic on ``tetra10`` meshes (meshio/VTK node
order; straight-sided elements, as the solver's field). At each point

- ``J = det F`` (> 0 everywhere for a converged state: the solver refuses inverted points);
- the Cauchy stress ``sigma = F S F^T / J`` with ``S`` the material's second Piola-Kirchhoff
  stress (`fea.material.MooneyRivlin.pk2_stress`, the pure-displacement form's energy: in
  the mixed form the solver's independent pressure differs from ``-K (J - 1)`` by the
  discretisation error of the volume constraint);
- the von Mises stress ``sqrt(3/2 s:s)``, ``s`` the deviator of ``sigma``;
- the largest principal stretch ``sqrt(max eig C)``.

Per element the four points are averaged (equal weights: the elements are affine), except
``J``, of which `element_fields` also gives the minimum.
"""

from __future__ import annotations

import meshio
import numpy as np
from numpy.typing import NDArray

from fea.material import MooneyRivlin

__all__ = ["QP_BARYCENTRIC", "deformation_gradients", "element_fields", "volume_block"]

_A, _B = 0.5854101966249685, 0.1381966011250105
#: Degree-2 tetrahedron rule: barycentric coordinates (4 points x 4), equal weights.
QP_BARYCENTRIC = np.full((4, 4), _B) + np.eye(4) * (_A - _B)
#: meshio/VTK tetra10 mid-side nodes: the corner pairs of their edges.
_TETRA10_EDGES = np.array([[0, 1], [1, 2], [0, 2], [0, 3], [1, 3], [2, 3]])


def volume_block(mesh: meshio.Mesh) -> meshio.CellBlock:
    """The mesh's single ``tetra`` or ``tetra10`` block."""
    blocks = [b for b in mesh.cells if b.type in ("tetra", "tetra10")]
    if len(blocks) != 1:
        raise ValueError(f"mesh must have exactly one tetra/tetra10 block, got "
                         f"{[b.type for b in mesh.cells]}")
    return blocks[0]


def _shape_gradients_barycentric(kind: str) -> NDArray:
    """dN_a/dL_k at the quadrature points, shape (n_qp, n_nodes, 4)."""
    n_qp = len(QP_BARYCENTRIC)
    if kind == "tetra":
        return np.broadcast_to(np.eye(4), (n_qp, 4, 4)).copy()
    out = np.zeros((n_qp, 10, 4))
    for a in range(4):
        out[:, a, a] = 4.0 * QP_BARYCENTRIC[:, a] - 1.0
    for e, (i, j) in enumerate(_TETRA10_EDGES):
        out[:, 4 + e, i] = 4.0 * QP_BARYCENTRIC[:, j]
        out[:, 4 + e, j] = 4.0 * QP_BARYCENTRIC[:, i]
    return out


def deformation_gradients(mesh: meshio.Mesh, displacement_m: NDArray) -> NDArray:
    """``F`` at the quadrature points of every element, shape (n_el, n_qp, 3, 3).

    Parameters
    ----------
    mesh : meshio.Mesh
        Reference mesh (points in m) with one tetra/tetra10 block.
    displacement_m : ndarray, shape (n_points, 3)
    """
    block = volume_block(mesh)
    conn = np.asarray(block.data)
    x = np.asarray(mesh.points, dtype=float)[:, :3]
    corners = x[conn[:, :4]]  # (n_el, 4, 3)
    jac = np.transpose(corners[:, 1:] - corners[:, :1], (0, 2, 1))  # columns X_k - X_0
    grad_l = np.zeros((len(conn), 4, 3))
    grad_l[:, 1:] = np.linalg.inv(jac)  # dL_k/dX for k = 1..3 (rows)
    grad_l[:, 0] = -grad_l[:, 1:].sum(axis=1)
    dn_dl = _shape_gradients_barycentric(block.type)  # (n_qp, n_nodes, 4)
    dn_dx = np.einsum("qak,ekj->eqaj", dn_dl, grad_l)  # (n_el, n_qp, n_nodes, 3)
    u = np.asarray(displacement_m, dtype=float)[conn]  # (n_el, n_nodes, 3)
    return np.eye(3) + np.einsum("eai,eqaj->eqij", u, dn_dx)


def element_fields(mesh: meshio.Mesh, displacement_m: NDArray, material: MooneyRivlin
                   ) -> dict[str, NDArray]:
    """Per-element fields of one state (module doc).

    Returns
    -------
    dict
        ``cauchy_stress_mpa`` (n_el, 3, 3), ``von_mises_mpa`` (n_el,),
        ``max_principal_stretch`` (n_el,), ``J`` (n_el,) (means over the quadrature points)
        and ``J_min`` (n_el,) (the smallest quadrature-point value).
    """
    f = deformation_gradients(mesh, displacement_m)
    j = np.linalg.det(f)
    if np.any(j <= 0.0):
        raise ValueError(f"inverted elements: det F = {j.min():.3g} <= 0 at a quadrature point")
    c = np.einsum("...ki,...kj->...ij", f, f)
    s = material.pk2_stress(c)
    sigma = np.einsum("...ik,...kl,...jl->...ij", f, s, f) / j[..., None, None]
    dev = sigma - np.trace(sigma, axis1=-2, axis2=-1)[..., None, None] / 3.0 * np.eye(3)
    mises = np.sqrt(1.5 * np.einsum("...ij,...ij->...", dev, dev))
    stretch = np.sqrt(np.linalg.eigvalsh(c)[..., -1])
    return {"cauchy_stress_mpa": sigma.mean(axis=1) * 1e-6,
            "von_mises_mpa": mises.mean(axis=1) * 1e-6,
            "max_principal_stretch": stretch.mean(axis=1),
            "J": j.mean(axis=1), "J_min": j.min(axis=1)}
