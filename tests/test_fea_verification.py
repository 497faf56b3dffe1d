"""FEA against closed forms: uniaxial tension of a block, plane-strain inflation of a tube."""

from __future__ import annotations

import numpy as np
import pytest

from fea import MooneyRivlin, SolverSettings, solve
from fea.verification import (
    TUBE_SECTOR_SUPPORTS,
    VERIFICATION_MATERIAL,
    block_mesh,
    tube_inflation_pressure_pa,
    tube_sector_mesh,
    uniaxial_nominal_stress_pa,
)

MATERIAL = VERIFICATION_MATERIAL
TUBE_SUPPORTS = TUBE_SECTOR_SUPPORTS


def _uniaxial(settings: SolverSettings, stretches: np.ndarray):
    side = 0.01
    mesh = block_mesh((side, side, side), (1, 1, 1))
    res = solve(mesh, MATERIAL, np.zeros(len(stretches)), pressure_on=None,
                fixed={"x0": "x", "y0": "y", "z0": "z"},
                prescribed={"x1": ("x", (stretches - 1.0) * side)}, settings=settings,
                reactions=["x1"])
    assert res.converged, res.summary()
    return res.reactions_n["x1"][:, 0] / side**2


@pytest.mark.parametrize("settings", [SolverSettings(), SolverSettings(order=1, mixed=False)],
                         ids=["P2-P1 mixed", "P1 displacement"])
def test_uniaxial_tension_matches_incompressible_closed_form(settings):
    stretches = np.array([1.1, 1.25, 1.5])
    nominal = _uniaxial(settings, stretches)
    exact = uniaxial_nominal_stress_pa(MATERIAL, stretches)
    np.testing.assert_allclose(nominal, exact, rtol=5e-3)
    assert abs(nominal[-1] / exact[-1] - 1) <= 5e-3


def test_uniaxial_lateral_faces_stay_flat_and_volume_is_kept():
    side = 0.01
    mesh = block_mesh((side, side, side), (2, 2, 2))
    res = solve(mesh, MATERIAL, [0.0], pressure_on=None, fixed={"x0": "x", "y0": "y", "z0": "z"},
                prescribed={"x1": ("x", 0.5 * side)})
    deformed = mesh.points + res.displacement_m[-1]
    lateral = deformed[:, 1].max() / side
    # homogeneous deformation: lateral stretch 1/sqrt(1.5) for an incompressible solid
    assert lateral == pytest.approx(1.5**-0.5, rel=2e-3)
    on_y1 = np.isclose(mesh.points[:, 1], side)
    assert np.ptp(deformed[on_y1, 1]) < 1e-6 * side


def test_tube_inflation_matches_plane_strain_closed_form():
    r_in, r_out = 0.010, 0.020
    mesh = tube_sector_mesh(r_in, r_out, 0.002, (2, 8, 1))
    p_target = tube_inflation_pressure_pa(MATERIAL, r_in, r_out, 1.2)
    res = solve(mesh, MATERIAL, np.linspace(0.25, 1.0, 4) * p_target, pressure_on="inner",
                fixed=TUBE_SUPPORTS)
    assert res.converged, res.summary()
    inner = np.unique(mesh.cells[1].data[mesh.cell_sets["inner"][1]])
    ref = mesh.points[inner]
    cur = ref + res.displacement_m[-1][inner]
    stretch = np.linalg.norm(cur[:, :2], axis=1) / np.linalg.norm(ref[:, :2], axis=1)
    assert np.ptp(stretch) < 2e-3  # axisymmetric up to the coarse sector mesh
    assert stretch.mean() == pytest.approx(1.2, abs=0.01)
    exact = tube_inflation_pressure_pa(MATERIAL, r_in, r_out, stretch.mean())
    assert p_target / exact == pytest.approx(1.0, abs=0.01)


def test_levels_on_a_decimal_grid_take_one_increment_each():
    # 0.05 MPa steps are not exact in binary: the march must not leave a sliver increment (whose
    # vanishing out-of-balance force once made the tolerance unreachable)
    mesh = tube_sector_mesh(0.010, 0.020, 0.002, (1, 4, 1))
    levels = np.linspace(0.0, 0.6, 13)[1:] * 1e6  # 0.15 - 0.1 = 0.05 (1 - 2e-16) MPa
    settings = SolverSettings(order=1, mixed=False, growth=1.0,
                              first_step_pa=0.05e6)  # 0.05 MPa increments
    res = solve(mesh, MATERIAL, levels, pressure_on="inner", fixed=TUBE_SUPPORTS,
                settings=settings)
    assert res.converged, res.summary()
    assert [s.increments for s in res.status] == [1] * len(levels)


def test_pressure_beyond_the_limit_point_is_a_reported_failure():
    # c20 < 0 softens the material: the tube has a maximum pressure, above it no equilibrium
    soft = MooneyRivlin.from_mpa(c10=1.0, c01=0.0, c20=-0.05, bulk_modulus=500.0,
                                stable_range=None)  # unstable beyond stretch ~1.6
    mesh = tube_sector_mesh(0.010, 0.012, 0.002, (1, 6, 1))
    settings = SolverSettings(order=1, max_step_pa=0.5e6, min_step_pa=0.01e6, max_newton=8)
    res = solve(mesh, soft, [0.1e6, 20e6], pressure_on="inner", fixed=TUBE_SUPPORTS,
                settings=settings)
    assert not res.converged
    assert res.n_converged == 1 and res.status[0].converged
    assert not res.status[1].converged
    assert "MPa" in res.failure and "last converged" in res.failure
    assert res.displacement_m.shape == (1, len(mesh.points), 3)
    assert np.all(np.isfinite(res.displacement_m))


def test_bad_input_is_refused_with_named_parameters():
    mesh = block_mesh((0.01, 0.01, 0.01), (1, 1, 1))
    with pytest.raises(ValueError, match="fixed"):
        solve(mesh, MATERIAL, [0.0], pressure_on=None, fixed={"x0": "xq"})
    with pytest.raises(ValueError, match="facet group 'nope'"):
        solve(mesh, MATERIAL, [1e3], pressure_on="nope", fixed={"x0": "xyz"})
    with pytest.raises(ValueError, match="pressures_pa"):
        solve(mesh, MATERIAL, [np.nan], pressure_on="x1", fixed={"x0": "xyz"})
