"""The SPA through the solver: mirror symmetry, cavity volume, response curves and caching.

Fast cases use a coarse linear mesh (P1, pure displacement: it locks, which does not matter for
symmetry and bookkeeping); the slow ones run the default discretisation.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fea import ResponseCurve, SolverSettings, response_curve, simulate, solve
from fea.convergence import mesh_series
from fea.presets import PROTOTYPE_TPU, TPU_95A
from geometry import MeshSettings, SPADesign, mesh_design

COARSE = MeshSettings(size_mm=10.0, wall_size_mm=10.0, order=1)
FAST = SolverSettings(order=1, mixed=False)
PRESSURES_PA = [0.1e6, 0.2e6]


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("fea-cache")


@pytest.fixture(scope="module")
def mesh60(cache):
    return mesh_design(SPADesign(theta_deg=60.0), COARSE, cache_dir=cache / "meshes")


@pytest.fixture(scope="module")
def solved60(mesh60):
    return solve(mesh60, PROTOTYPE_TPU, PRESSURES_PA, settings=FAST)


def test_mirrored_mesh_gives_mirrored_tip(mesh60, solved60):
    a = solved60
    b = solve(mesh60.mirrored_y(), PROTOTYPE_TPU, PRESSURES_PA, settings=FAST)
    assert a.converged and b.converged, (a.summary(), b.summary())
    travel = np.linalg.norm(a.tip_m[-1] - a.reference_tip_m)
    assert travel > 1e-3  # it bends
    mirror = np.array([1.0, -1.0, 1.0])
    np.testing.assert_allclose(b.tip_m, a.tip_m * mirror, rtol=0, atol=1e-6 * travel)
    np.testing.assert_allclose(b.cavity_volume_m3, a.cavity_volume_m3, rtol=1e-9)
    # a slanted actuator twists: the tip moves sideways
    assert abs(a.tip_m[-1, 1] - a.reference_tip_m[1]) > 1e-3 * travel


def test_reference_cavity_volume_is_the_geometry_volume_and_grows(mesh60, solved60):
    res = solved60
    assert res.reference_cavity_volume_m3 * 1e9 == pytest.approx(mesh60.cavity_volume_mm3(),
                                                                   rel=1e-9)
    assert np.all(np.diff(np.r_[res.reference_cavity_volume_m3, res.cavity_volume_m3]) > 0)
    np.testing.assert_allclose(res.reference_tip_m, mesh60.tip_centroid_m(), atol=1e-12)


def test_theta_90_moves_sideways_far_less_than_a_slanted_design(cache, solved60):
    mesh = mesh_design(SPADesign(theta_deg=90.0), COARSE, cache_dir=cache / "meshes")
    res = solve(mesh, PROTOTYPE_TPU, PRESSURES_PA[-1:], settings=FAST)
    u90 = res.tip_m[-1] - res.reference_tip_m
    u60 = solved60.tip_m[-1] - solved60.reference_tip_m
    assert u90[2] < 0  # bends toward the strain-limiting base
    # y at theta = 90 comes from the (very coarse, unsymmetric) mesh only; see the slow test
    assert abs(u90[1]) < 0.5 * abs(u60[1])


@pytest.mark.slow
def test_theta_90_sideways_motion_is_mesh_noise_at_the_default_mesh(tmp_path):
    spa = mesh_design(SPADesign(theta_deg=90.0), MeshSettings(), cache_dir=tmp_path)
    res = solve(spa, PROTOTYPE_TPU, [0.3e6])
    u = res.tip_m[-1] - res.reference_tip_m
    assert abs(u[1]) < 0.02 * np.linalg.norm(u)


def test_response_curve_is_cached_and_read_back(cache, mesh60, monkeypatch):
    design = SPADesign(theta_deg=60.0)
    curve = response_curve(design, TPU_95A, 0.2, COARSE, FAST, cache_dir=cache)
    assert curve.pressures_mpa.tolist() == pytest.approx([0.0, 0.05, 0.1, 0.15, 0.2])
    files = list(cache.glob("*.parquet"))
    assert len(files) == 1

    def no_solve(*args, **kwargs):
        raise AssertionError("a cached curve must not be solved again")

    monkeypatch.setattr("fea.solver.solve", no_solve)
    again = response_curve(design, TPU_95A, 0.2, COARSE, FAST, cache_dir=cache)
    np.testing.assert_array_equal(again.tip_mm, curve.tip_mm)
    assert again.meta["stats"]["n_dofs"] == curve.meta["stats"]["n_dofs"]
    loaded = ResponseCurve.load(files[0])
    np.testing.assert_array_equal(loaded.cavity_volume_mm3, curve.cavity_volume_mm3)
    tips = simulate(design, TPU_95A, [0.0, 0.2, 0.1], COARSE, FAST, cache_dir=cache,
                    p_max_mpa=0.2)
    np.testing.assert_allclose(tips, curve.tip_mm[[0, 4, 2]], rtol=1e-12)


@pytest.mark.slow
def test_curve_agrees_with_direct_solves_within_half_a_percent(tmp_path):
    design = SPADesign(theta_deg=60.0)
    mesh = MeshSettings(size_mm=4.0, wall_size_mm=4.0)
    curve = response_curve(design, PROTOTYPE_TPU, 0.6, mesh, cache_dir=tmp_path)
    sequence = np.array([0.37, 0.12, 0.58, 0.23])
    spa = mesh_design(design, mesh, cache_dir=tmp_path / "meshes")
    travel = curve.tip_mm - curve.tip_mm[0]
    for p in sequence:
        direct = solve(spa, PROTOTYPE_TPU, [p * 1e6])
        assert direct.converged, direct.summary()
        d_tip = direct.tip_m[-1] * 1e3 - curve.tip_mm[0]
        c_tip = curve.tip_at([p])[0] - curve.tip_mm[0]
        assert np.linalg.norm(c_tip - d_tip) <= 5e-3 * np.linalg.norm(d_tip), p
    assert np.linalg.norm(travel[-1]) > 5.0  # mm


@pytest.mark.slow
def test_quadratic_elements_are_softer_than_locking_linear_ones(tmp_path):
    spa = mesh_design(SPADesign(theta_deg=90.0), MeshSettings(size_mm=4.0, wall_size_mm=4.0),
                      cache_dir=tmp_path)
    p2 = solve(spa, PROTOTYPE_TPU, [0.3e6])
    p1 = solve(spa, PROTOTYPE_TPU, [0.3e6], settings=dataclasses.replace(FAST))
    u2 = np.linalg.norm(p2.tip_m[-1] - p2.reference_tip_m)
    u1 = np.linalg.norm(p1.tip_m[-1] - p1.reference_tip_m)
    assert u1 < 0.9 * u2


@pytest.mark.slow
def test_mesh_convergence_of_the_tip_travel(tmp_path):
    """Cavity-wall element size 4 (the default mesh), 3, 2 and 1.41 mm at the default 4 mm
    elsewhere, TPU_95A at 0.2, 0.4, 0.6 MPa (`fea.convergence`): no level drifts (the last
    change turns back: the meshes scatter about the limit), and the default mesh is within 2 %
    of every finer one.

    (The walls are one element thick at every uniform size from 3 to 8 mm, so the uniform size
    is not a refinement parameter: see benchmarks/RESULTS.md.)"""
    walls = [4.0, 3.0, 2.0, 1.41]
    travel = []
    for w in walls:
        spa = mesh_design(SPADesign(theta_deg=90.0), MeshSettings(wall_size_mm=w),
                          cache_dir=tmp_path)
        res = solve(spa, TPU_95A, [0.2e6, 0.4e6, 0.6e6])
        assert res.converged, res.summary()
        travel.append((res.tip_m - res.reference_tip_m) * 1e3)
    report = mesh_series(walls, travel)
    assert not report.drifting, report.to_dict()
    assert report.converged_mesh(0.02) == 0, report.to_dict()
