"""Uniaxial, equibiaxial and planar fitting: closed forms against the strain energy, recovery
of known constants from synthetic data, the mode column, the Drucker range of a fit."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fea import MooneyRivlin
from fea.errors import FitDataError
from fea.fit import (
    FIT_MODES,
    fit_mooney_rivlin,
    nominal_stress_mpa,
    read_test_csv,
    stability_check,
    true_stress_mpa,
)
from fea.material import path_stiffness, stable_interval
from fea.material_file import load_material
from studies import cli

#: Known constants (MPa) the synthetic data are made from: stable, all five terms active.
TRUTH_MPA = np.array([0.4, 0.15, 0.03, 0.01, 0.004])

#: Principal stretches of each mode's path at stretch lam (incompressible).
PATHS = {
    "uniaxial": lambda lam: (lam, lam**-0.5, lam**-0.5),
    "equibiaxial": lambda lam: (lam, lam, lam**-2.0),
    "planar": lambda lam: (lam, 1.0, 1.0 / lam),
}
#: Directions that do work as lam grows (dW = n P dlam).
LOADED = {"uniaxial": 1, "equibiaxial": 2, "planar": 1}


def _energy_mpa(material: MooneyRivlin, stretches) -> float:
    c = np.diag(np.square(stretches))
    return float(material.strain_energy(c)) * 1e-6


@pytest.mark.parametrize("mode", FIT_MODES)
def test_nominal_stress_is_the_derivative_of_the_strain_energy(mode):
    """P = (dW/dlam) / n with W of the 3-D material on the path's stretches (J = 1)."""
    mat = MooneyRivlin.from_mpa(*TRUTH_MPA, bulk_modulus=1000.0)
    h = 1e-6
    for lam in (0.8, 1.0 + 1e-3, 1.3, 1.9, 2.6):
        dw = (_energy_mpa(mat, PATHS[mode](lam + h))
              - _energy_mpa(mat, PATHS[mode](lam - h))) / (2 * h)
        expected = dw / LOADED[mode]
        got = float(nominal_stress_mpa(TRUTH_MPA, lam, mode))
        assert got == pytest.approx(expected, rel=1e-6, abs=1e-9), (mode, lam)
        assert float(true_stress_mpa(TRUTH_MPA, lam, mode)) == pytest.approx(lam * got)


def test_true_stress_matches_the_textbook_closed_forms():
    c10, c01, c20, c11, c02 = TRUTH_MPA
    lam = np.linspace(0.7, 2.5, 7)
    for mode, (i1, i2), form in (
        ("uniaxial", (lam**2 + 2 / lam, 2 * lam + lam**-2),
         lambda w1, w2: 2 * (lam**2 - 1 / lam) * (w1 + w2 / lam)),
        ("equibiaxial", (2 * lam**2 + lam**-4, lam**4 + 2 * lam**-2),
         lambda w1, w2: 2 * (lam**2 - lam**-4) * (w1 + lam**2 * w2)),
        ("planar", (lam**2 + 1 + lam**-2,) * 2,
         lambda w1, w2: 2 * (lam**2 - lam**-2) * (w1 + w2)),
    ):
        w1 = c10 + 2 * c20 * (i1 - 3) + c11 * (i2 - 3)
        w2 = c01 + c11 * (i1 - 3) + 2 * c02 * (i2 - 3)
        np.testing.assert_allclose(true_stress_mpa(TRUTH_MPA, lam, mode), form(w1, w2),
                                   rtol=1e-12, err_msg=mode)


def _synthetic(modes=FIT_MODES, n=12):
    lam = np.concatenate([np.linspace(1.05, 2.0, n) for _ in modes])
    mode = np.repeat(modes, n)
    sig = np.concatenate([true_stress_mpa(TRUTH_MPA, np.linspace(1.05, 2.0, n), m)
                          for m in modes])
    return lam, sig, mode


def test_joint_fit_recovers_known_constants_from_all_three_modes():
    lam, sig, mode = _synthetic()
    res = fit_mooney_rivlin(lam, sig, modes=mode, regularization=0.0)
    np.testing.assert_allclose(res.material.constants_pa * 1e-6, TRUTH_MPA, rtol=1e-5,
                               atol=1e-7)
    assert res.points_per_mode == {"uniaxial": 12, "equibiaxial": 12, "planar": 12}
    assert res.max_rel_error < 1e-6


@pytest.mark.parametrize("mode", FIT_MODES)
def test_each_mode_alone_is_fitted_with_its_own_formula(mode):
    """Noise-free data of one mode, fitted as that mode: uniaxial and equibiaxial data each
    pin all five constants; on the planar path I1 = I2, so only c10 + c01 and
    c20 + c11 + c02 are seen, and those are recovered. Read as uniaxial, the other modes'
    data give another (stiffer) material."""
    lam, sig, modes = _synthetic((mode,), n=15)
    res = fit_mooney_rivlin(lam, sig, modes=modes, regularization=0.0)
    c = res.material.constants_pa * 1e-6
    np.testing.assert_allclose(true_stress_mpa(c, lam, mode), sig, rtol=1e-5)
    if mode == "planar":
        np.testing.assert_allclose([c[0] + c[1], c[2:].sum()],
                                   [TRUTH_MPA[0] + TRUTH_MPA[1], TRUTH_MPA[2:].sum()],
                                   rtol=1e-5)
    else:
        np.testing.assert_allclose(c, TRUTH_MPA, rtol=1e-4, atol=1e-7)
    if mode != "uniaxial":
        wrong = fit_mooney_rivlin(lam, sig, regularization=0.0)
        assert wrong.material.shear_modulus_pa > 1.3 * res.material.shear_modulus_pa


def test_drucker_range_is_where_every_path_stiffness_is_positive():
    lam, sig, mode = _synthetic()
    res = fit_mooney_rivlin(lam, sig, modes=mode)
    lo, hi = res.drucker_range
    assert res.drucker_range == stable_interval(res.material.constants_pa)
    assert lo < 0.7 and hi > 2.0
    c = res.material.constants_pa * 1e-6
    assert (path_stiffness(c, np.linspace(lo, hi, 200)) > 0).all()
    assert stability_check(res.material, (0.7, 2.0)) > 0
    # a softening material: the range ends where a path stiffness crosses zero
    soft = np.array([0.381641, 2.69387, -0.00559751, -0.00213694, -0.000524472])
    lo, hi = stable_interval(soft)
    assert (path_stiffness(soft, [lo, hi]) > 0).all()
    assert (path_stiffness(soft, [0.97 * lo]) <= 0).any()
    assert (path_stiffness(soft, [1.03 * hi]) <= 0).any()


def _csv(path, lam, sig, mode=None, modes_text=None):
    rows = ["stretch,true_stress_mpa" + (",mode" if mode is not None else "")]
    for i, (x, y) in enumerate(zip(lam, sig, strict=True)):
        m = "" if mode is None else "," + (modes_text[i] if modes_text else mode[i])
        rows.append(f"{float(x)!r},{float(y)!r}{m}")
    path.write_text("\n".join(rows) + "\n")
    return path


def test_mode_column_is_read_and_defaults_to_uniaxial(tmp_path):
    lam, sig, mode = _synthetic(n=4)
    shouted = [f" {m.upper()} " for m in mode]
    got = read_test_csv(_csv(tmp_path / "m.csv", lam, sig, mode, shouted))
    np.testing.assert_array_equal(got[2], mode)
    np.testing.assert_allclose(got[0], lam)
    no_column = read_test_csv(_csv(tmp_path / "u.csv", lam, sig))
    assert set(no_column[2]) == {"uniaxial"}
    bad = list(mode)
    bad[5] = "biaxial"
    with pytest.raises(FitDataError, match=r"b.csv: row 7, column 'mode': expected one of "
                                           r"uniaxial, equibiaxial, planar, got 'biaxial'"):
        read_test_csv(_csv(tmp_path / "b.csv", lam, sig, bad))


def test_fit_material_cli_fits_modes_and_writes_a_material_file(tmp_path, capsys):
    lam, sig, mode = _synthetic()
    data = _csv(tmp_path / "synthetic-tpu.csv", lam, sig, mode)
    out = tmp_path / "fits.json"
    assert cli.main(["fit-material", str(data), "--json", str(out), "--regularization", "0",
                     "--source", "synthetic, made from known constants"]) == 0
    printed = capsys.readouterr().out
    assert "12 uniaxial, 12 equibiaxial, 12 planar" in printed
    assert "Drucker-stable on all three paths for stretch in [" in printed
    record = json.loads(out.read_text())["synthetic-tpu"]
    assert record["source"] == "synthetic-tpu.csv: synthetic, made from known constants"
    assert record["points_per_mode"] == {"uniaxial": 12, "equibiaxial": 12, "planar": 12}
    lo, hi = record["drucker_stable_stretch_range"]
    assert lo < 0.7 < 2.0 < hi
    mat, info = load_material(str(out))
    np.testing.assert_allclose(mat.constants_pa * 1e-6, TRUTH_MPA, rtol=1e-5, atol=1e-7)
    assert info["name"] == "synthetic-tpu" and info["metadata"]["rmse_mpa"] < 1e-6
