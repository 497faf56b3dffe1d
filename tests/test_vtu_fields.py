"""Stress and strain cell data of the VTU series (`fea.fields`, `fea.export`)."""

from __future__ import annotations

import meshio
import numpy as np
import pytest

from fea import SolverSettings, solve
from fea.fields import QP_BARYCENTRIC, deformation_gradients, element_fields
from fea.verification import VERIFICATION_MATERIAL, block_mesh, uniaxial_nominal_stress_pa

SIDE = 0.01
#: VTK tetra10 mid-side nodes: the corner pairs of their edges.
VTK_EDGES = [(0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3)]


def _tetra10(mesh: meshio.Mesh) -> meshio.Mesh:
    """The tetra block of ``mesh`` with mid-side nodes added (VTK order)."""
    tets = mesh.cells[0].data
    edges = np.sort(np.concatenate([tets[:, list(e)] for e in VTK_EDGES]), axis=1)
    unique, inverse = np.unique(edges, axis=0, return_inverse=True)
    mids = 0.5 * (mesh.points[unique[:, 0]] + mesh.points[unique[:, 1]])
    conn = np.hstack([tets, len(mesh.points) + inverse.reshape(6, -1).T])
    return meshio.Mesh(np.vstack([mesh.points, mids]), [("tetra10", conn)])


def test_exported_cauchy_stress_of_a_stretched_block_is_the_closed_form(tmp_path):
    stretch = 1.5
    mesh = block_mesh((SIDE, SIDE, SIDE), (1, 1, 1))
    res = solve(mesh, VERIFICATION_MATERIAL, [0.0], pressure_on=None,
                fixed={"x0": "x", "y0": "y", "z0": "z"},
                prescribed={"x1": ("x", (stretch - 1.0) * SIDE)}, settings=SolverSettings())
    assert res.converged, res.summary()
    pvd = res.write_vtu_series(tmp_path)
    back = meshio.read(pvd.parent / "level_000.vtu")
    sigma = back.cell_data["cauchy_stress_mpa"][0].reshape(-1, 3, 3)
    true_mpa = stretch * uniaxial_nominal_stress_pa(VERIFICATION_MATERIAL, stretch) * 1e-6
    np.testing.assert_allclose(sigma[:, 0, 0], true_mpa, rtol=2e-3)
    off = sigma - np.einsum("eii->ei", sigma)[:, :, None] * np.eye(3)
    assert np.abs(sigma[:, 1:, 1:]).max() < 2e-3 * true_mpa  # free lateral faces
    assert np.abs(off).max() < 2e-3 * true_mpa
    np.testing.assert_allclose(back.cell_data["von_mises_mpa"][0], true_mpa, rtol=3e-3)
    np.testing.assert_allclose(back.cell_data["max_principal_stretch"][0], stretch, rtol=1e-3)
    np.testing.assert_allclose(back.cell_data["J"][0], 1.0, atol=2e-3)
    assert res.min_jacobian()[0] > 0.99


@pytest.mark.parametrize("quadratic", [False, True], ids=["tetra", "tetra10"])
def test_isochoric_stretch_gives_the_incompressible_stress_difference(quadratic):
    # u = (lam - 1, lam^-1/2 - 1, lam^-1/2 - 1) X: J = 1, no volumetric stress; the uniaxial
    # closed form is sigma_xx - sigma_yy (its hydrostatic pressure makes sigma_yy vanish)
    mesh = block_mesh((SIDE, SIDE, SIDE), (1, 2, 1))
    mesh = _tetra10(mesh) if quadratic else meshio.Mesh(mesh.points, [mesh.cells[0]])
    lam = 1.3
    u = mesh.points * (np.array([lam, lam**-0.5, lam**-0.5]) - 1.0)
    out = element_fields(mesh, u, VERIFICATION_MATERIAL)
    s = out["cauchy_stress_mpa"]
    exact = lam * uniaxial_nominal_stress_pa(VERIFICATION_MATERIAL, lam) * 1e-6
    np.testing.assert_allclose(s[:, 0, 0] - s[:, 1, 1], exact, rtol=1e-10)
    np.testing.assert_allclose(out["J_min"], 1.0, rtol=1e-12)
    np.testing.assert_allclose(out["max_principal_stretch"], lam, rtol=1e-12)


def test_quadratic_elements_differentiate_a_quadratic_field_exactly():
    mesh = _tetra10(block_mesh((SIDE, SIDE, SIDE), (1, 1, 1)))
    a = 3.0  # 1/m: u_x = a x^2, so F_xx = 1 + 2 a x
    u = np.zeros_like(mesh.points)
    u[:, 0] = a * mesh.points[:, 0] ** 2
    f = deformation_gradients(mesh, u)
    corners = mesh.points[mesh.cells[0].data[:, :4]]
    x_qp = np.einsum("qa,eai->eqi", QP_BARYCENTRIC, corners)[..., 0]
    np.testing.assert_allclose(f[..., 0, 0], 1.0 + 2.0 * a * x_qp, rtol=1e-12)
    np.testing.assert_allclose(f[..., 1:, :], np.broadcast_to(np.eye(3)[1:], f[..., 1:, :].shape),
                               atol=1e-12)


def test_inverted_element_is_refused():
    mesh = block_mesh((SIDE, SIDE, SIDE), (1, 1, 1))
    mesh = meshio.Mesh(mesh.points, [mesh.cells[0]])
    u = mesh.points * np.array([-2.0, 0.0, 0.0])  # x -> -x
    with pytest.raises(ValueError, match="inverted"):
        element_fields(mesh, u, VERIFICATION_MATERIAL)
