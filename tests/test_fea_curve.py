"""ResponseCurve: interpolation, IO, and agreement with direct solves (hyperelastic path)."""

from __future__ import annotations

import numpy as np
import pytest

from fea import ResponseCurve, solve
from fea.curve import curve_pressures_mpa
from fea.verification import TUBE_SECTOR_SUPPORTS as TUBE_SUPPORTS
from fea.verification import VERIFICATION_MATERIAL as MATERIAL
from fea.verification import tube_sector_mesh


def _curve() -> ResponseCurve:
    p = np.array([0.0, 0.1, 0.2, 0.4])
    tip = np.stack([p, -p**2, 10 * p**3], axis=1)
    return ResponseCurve(60.0, p, tip, 1000 + 50 * p, {"note": "synthetic", "n": 3})


def test_tip_at_goes_through_the_nodes_and_refuses_extrapolation():
    c = _curve()
    np.testing.assert_allclose(c.tip_at(c.pressures_mpa), c.tip_mm, atol=1e-15)
    mid = c.tip_at([0.3])[0]
    assert c.tip_mm[2, 2] < mid[2] < c.tip_mm[3, 2]  # monotone between nodes
    with pytest.raises(ValueError, match="pressure_mpa must be in"):
        c.tip_at([0.41])
    with pytest.raises(ValueError, match="pressure_mpa must be in"):
        c.tip_at([-0.01])


def test_curve_parquet_round_trip_keeps_numbers_and_metadata(tmp_path):
    c = _curve()
    path = c.save(tmp_path / "sub" / "curve.parquet")
    back = ResponseCurve.load(path)
    assert back.theta_deg == 60.0
    np.testing.assert_array_equal(back.tip_mm, c.tip_mm)
    np.testing.assert_array_equal(back.cavity_volume_mm3, c.cavity_volume_mm3)
    assert back.meta == c.meta
    assert list(back.to_frame().columns) == ["pressure_mpa", "x_mm", "y_mm", "z_mm",
                                             "cavity_volume_mm3"]
    assert not list(tmp_path.glob("sub/*.tmp"))


def test_curve_rejects_bad_pressures():
    with pytest.raises(ValueError, match="pressures_mpa"):
        ResponseCurve(90.0, np.array([0.1, 0.2]), np.zeros((2, 3)), np.zeros(2))
    assert curve_pressures_mpa(0.6, 0.05)[[0, -1]].tolist() == [0.0, 0.6]
    assert len(curve_pressures_mpa(0.6, 0.05)) == 13


def test_curve_agrees_with_direct_solves_within_half_a_percent():
    """One ramp gives tip(p) for every p: direct solves from rest at a sequence's pressures
    land on the interpolated curve (tube sector; its z1 face plays the tip)."""
    mesh = tube_sector_mesh(0.010, 0.020, 0.002, (2, 8, 1))
    p_mpa = curve_pressures_mpa(0.6, 0.05)
    ramp = solve(mesh, MATERIAL, p_mpa[1:] * 1e6, pressure_on="inner", fixed=TUBE_SUPPORTS,
                 tip="z1")
    assert ramp.converged, ramp.summary()
    curve = ResponseCurve(0.0, p_mpa, np.vstack([ramp.reference_tip_m, ramp.tip_m]) * 1e3,
                          np.r_[ramp.reference_cavity_volume_m3, ramp.cavity_volume_m3])
    for p in (0.37, 0.12, 0.58):
        direct = solve(mesh, MATERIAL, [p * 1e6], pressure_on="inner", fixed=TUBE_SUPPORTS,
                       tip="z1")
        assert direct.converged, direct.summary()
        d_travel = direct.tip_m[-1] * 1e3 - curve.tip_mm[0]
        c_travel = curve.tip_at([p])[0] - curve.tip_mm[0]
        assert np.linalg.norm(c_travel - d_travel) <= 5e-3 * np.linalg.norm(d_travel), p
