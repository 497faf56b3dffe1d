"""Self weight against physics: a cantilever sagging as Euler-Bernoulli says, the clamp carrying
the weight, gravity along any direction, and the input checks."""

from __future__ import annotations

import numpy as np
import pytest

from fea import solve
from fea.gravity import STANDARD_GRAVITY_M_S2, GravityError, body_force_n_m3
from fea.verification import VERIFICATION_MATERIAL, block_mesh

L_M, SIDE_M = 0.1, 0.005  # a 20:1 square cantilever
DENSITY = 100.0  # kg/m^3: sags 0.75 % of its length, small deflection


def _cantilever(direction, shape=(40, 2, 2)):
    mesh = block_mesh((L_M, SIDE_M, SIDE_M), shape)
    res = solve(mesh, VERIFICATION_MATERIAL, [0.0], pressure_on=None, fixed={"x0": "xyz"},
                tip="x1", reactions=["x0"], body_force_n_m3=body_force_n_m3(DENSITY, direction))
    assert res.converged, res.summary()
    return res


def test_cantilever_under_self_weight_sags_as_euler_bernoulli():
    """w = q L^4 / (8 E I), q = rho g A, E = 3 mu (incompressible), I = a^4 / 12."""
    res = _cantilever((0.0, 0.0, -1.0))
    q = DENSITY * STANDARD_GRAVITY_M_S2 * SIDE_M**2
    e_pa = 3.0 * VERIFICATION_MATERIAL.shear_modulus_pa
    w_m = q * L_M**4 / (8.0 * e_pa * SIDE_M**4 / 12.0)
    undeformed_tip = np.array([L_M, SIDE_M / 2, SIDE_M / 2])
    sag = res.reference_tip_m - undeformed_tip  # the rest state is the sagged one
    assert w_m / L_M < 0.01
    # the fully clamped, incompressible root is a little stiffer than the beam theory's
    assert -sag[2] == pytest.approx(w_m, rel=0.03)
    assert abs(sag[0]) < 0.05 * w_m and abs(sag[1]) < 1e-3 * w_m  # the tets are not y-symmetric
    np.testing.assert_allclose(res.tip_m[-1], res.reference_tip_m)


def test_clamp_carries_the_weight_along_any_direction():
    direction = np.array([0.0, 1.0, -1.0]) / np.sqrt(2.0)
    res = _cantilever(direction, shape=(20, 1, 1))
    weight = DENSITY * STANDARD_GRAVITY_M_S2 * L_M * SIDE_M**2
    # the clamp pushes against the weight: its reaction is minus the weight
    np.testing.assert_allclose(res.reactions_n["x0"][-1], -weight * direction, rtol=1e-9,
                               atol=1e-9 * weight)
    sag = res.reference_tip_m - np.array([L_M, SIDE_M / 2, SIDE_M / 2])
    # square section: the tip sags along gravity
    assert np.dot(sag, direction) / np.linalg.norm(sag) == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize("density, direction, match", [
    (0.0, (0, 0, -1), "density must be a finite number > 0"),
    (float("nan"), (0, 0, -1), "density must be"),
    (1200.0, (0, 0, 0), "gravity direction must be three finite numbers, not all zero"),
    (1200.0, (0, 1), "gravity direction"),
])
def test_bad_density_or_direction_is_refused(density, direction, match):
    with pytest.raises(GravityError, match=match):
        body_force_n_m3(density, direction)


def test_spatwin_fea_gravity_needs_the_material_density(tmp_path, capsys):
    from studies import cli

    code = cli.main(["fea", "--out", str(tmp_path / "out"), "--gravity", "--order", "1",
                     "--mesh-size", "10", "--mesh-cache", str(tmp_path / "m")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "--gravity needs the material's density" in err and "density_kg_m3" in err
    assert not (tmp_path / "out" / "tip_curve.parquet").exists()
