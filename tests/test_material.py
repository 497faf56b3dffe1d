"""Mooney-Rivlin material: numpy energy/stress/tangent, our sfepy term, closed forms, the fit."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from fea.fit import fit_mooney_rivlin, read_test_csv, stability_check
from fea.material import (
    DEFAULT_BULK_TO_SHEAR,
    MooneyRivlin,
    path_derivatives,
    to_voigt_stress,
    to_voigt_tangent,
)
from fea.presets import (
    PROTOTYPE_TPU,
    TPU_85A_NINJAFLEX,
    TPU_95A,
    TPU_95A_OVERTURE,
    TPU_95A_SAINSMART,
)

FEA_DIR = Path(__file__).resolve().parents[1] / "fea"
# All five constants non-zero, a moderate bulk modulus so the volumetric part is exercised too.
MAT = MooneyRivlin.from_mpa(c10=1.5, c01=0.5, c20=0.3, c11=-0.1, c02=0.05, bulk_modulus=50.0)


def _random_c(n: int, seed: int, amplitude: float = 0.3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    f = np.eye(3) + amplitude * rng.standard_normal((n, 3, 3))
    f[np.linalg.det(f) < 0, 0] *= -1.0
    return np.einsum("nki,nkj->nij", f, f)


def _sym_perturbation(i: int, j: int, h: float) -> np.ndarray:
    d = np.zeros((3, 3))
    d[i, j] += 0.5 * h
    d[j, i] += 0.5 * h
    return d


def _rel(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


# ---------------------------------------------------------------------- numpy material
def test_stress_is_twice_energy_gradient_by_central_differences():
    c = _random_c(6, seed=0)
    h = 1e-6
    fd = np.zeros_like(c)
    for i in range(3):
        for j in range(3):
            d = _sym_perturbation(i, j, h)
            fd[:, i, j] = 2 * (MAT.strain_energy(c + d) - MAT.strain_energy(c - d)) / (2 * h)
    assert _rel(MAT.pk2_stress(c), fd) < 1e-8


def test_tangent_is_twice_stress_gradient_by_central_differences():
    c = _random_c(6, seed=1)
    h = 1e-6
    fd = np.zeros((6, 3, 3, 3, 3))
    for k in range(3):
        for m in range(3):
            d = _sym_perturbation(k, m, h)
            fd[..., k, m] = 2 * (MAT.pk2_stress(c + d) - MAT.pk2_stress(c - d)) / (2 * h)
    tangent = MAT.material_tangent(c)
    assert _rel(tangent, fd) < 1e-8
    assert _rel(tangent, np.swapaxes(tangent, 1, 2)) < 1e-13  # minor symmetry ij
    assert _rel(tangent, np.transpose(tangent, (0, 3, 4, 1, 2))) < 1e-12  # major symmetry


def test_reference_state_is_stress_free_with_isotropic_small_strain_moduli():
    c = np.eye(3)
    assert np.max(np.abs(MAT.pk2_stress(c))) < 1e-9
    mu, k = MAT.shear_modulus_pa, MAT.bulk_modulus_pa
    lame = k - 2.0 * mu / 3.0
    expected = np.zeros((6, 6))
    expected[:3, :3] = lame
    expected[np.arange(3), np.arange(3)] += 2.0 * mu
    expected[np.arange(3, 6), np.arange(3, 6)] = mu  # tensor components, no shear factor
    assert _rel(to_voigt_tangent(MAT.material_tangent(c)), expected) < 1e-12
    assert MAT.shear_modulus_pa == pytest.approx(4.0e6)
    assert MAT.poisson_ratio == pytest.approx((3 * k - 2 * mu) / (6 * k + 2 * mu))


def test_frame_indifference_and_isotropy():
    rng = np.random.default_rng(2)
    f = np.eye(3) + 0.3 * rng.standard_normal((5, 3, 3))
    q, _ = np.linalg.qr(rng.standard_normal((5, 3, 3)))
    q[np.linalg.det(q) < 0, :, 0] *= -1.0  # proper rotations
    c_of = lambda g: np.einsum("nki,nkj->nij", g, g)  # noqa: E731
    w = MAT.strain_energy(c_of(f))
    # Spatial rotation x -> Q x leaves C, hence W and S, unchanged.
    assert _rel(MAT.strain_energy(c_of(q @ f)), w) < 1e-13
    # Material rotation (isotropy): W(F Q) = W(F) and S(Q^T C Q) = Q^T S(C) Q.
    fq = f @ q
    assert _rel(MAT.strain_energy(c_of(fq)), w) < 1e-12
    s = MAT.pk2_stress(c_of(f))
    qt = np.swapaxes(q, 1, 2)
    assert _rel(MAT.pk2_stress(c_of(fq)), qt @ s @ q) < 1e-11


@pytest.mark.parametrize("stretch", [0.7, 1.0, 1.3, 1.6, 2.0])
def test_uniaxial_closed_form_matches_3d_stress_on_isochoric_uniaxial_c(stretch):
    c = np.diag([stretch**2, 1 / stretch, 1 / stretch])
    s = MAT.pk2_stress(c)
    # Cauchy stress sigma = F S F^T at J = 1; lateral traction-free -> sigma_11 - sigma_22.
    sigma_uniaxial = stretch**2 * s[0, 0] - s[1, 1] / stretch
    assert MAT.uniaxial_true_stress_pa(stretch) == pytest.approx(sigma_uniaxial, rel=1e-12,
                                                                 abs=1e-6)
    assert MAT.uniaxial_nominal_stress_pa(stretch) == pytest.approx(
        sigma_uniaxial / stretch, rel=1e-12, abs=1e-6)
    w1, w2 = MAT.W_derivatives(stretch**2 + 2 / stretch, 2 * stretch + stretch**-2)
    p_formula = 2 * (stretch - stretch**-2) * (w1 + w2 / stretch)
    assert MAT.uniaxial_nominal_stress_pa(stretch) == pytest.approx(p_formula, rel=1e-12,
                                                                    abs=1e-6)


@pytest.mark.parametrize("mode, stretches", [
    ("planar", lambda lam: (lam, 1.0, 1.0 / lam)),
    ("equibiaxial", lambda lam: (lam, lam, lam**-2)),
])
def test_path_closed_forms_match_3d_stress_and_energy(mode, stretches):
    """dW/dλ along a path equals the stress difference from the 3-D stress (σ1 - σ3 = λ dW/dλ
    for planar, used by the tube-inflation closed form) and d²W/dλ² its FD derivative."""
    lam = 1.35
    principal = np.array(stretches(lam))
    s = MAT.pk2_stress(np.diag(principal**2))
    sigma = principal**2 * np.diag(s)
    dw, ddw = path_derivatives(MAT.constants_pa, lam, mode)
    factor = 1.0 if mode == "planar" else 2.0
    assert (sigma[0] - sigma[2]) * factor == pytest.approx(lam * dw, rel=1e-10)
    h = 1e-5
    dwp = path_derivatives(MAT.constants_pa, [lam - h, lam + h], mode)[0]
    assert ddw == pytest.approx((dwp[1] - dwp[0]) / (2 * h), rel=1e-7)


# ---------------------------------------------------------------------- validation, identity
@pytest.mark.parametrize("kwargs, match", [
    ({"c10_pa": float("nan"), "c01_pa": 1e5}, "c10_pa must be a finite"),
    ({"c10_pa": 1e6, "c01_pa": 0.0, "c11_pa": float("inf")}, "c11_pa must be a finite"),
    ({"c10_pa": 1e6, "c01_pa": 0.0, "bulk_modulus_pa": -1.0}, "bulk_modulus_pa must be"),
    ({"c10_pa": 1e6, "c01_pa": 0.0, "bulk_modulus_pa": float("nan")}, "bulk_modulus_pa"),
    ({"c10_pa": 1e6, "c01_pa": -1e6}, r"initial shear modulus 2\*\(c10_pa \+ c01_pa\)"),
    ({"c10_pa": -2e6, "c01_pa": 1e6}, "must be > 0 for a stable material"),
])
def test_bad_constants_raise_value_error_naming_the_parameter(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MooneyRivlin(**kwargs)


def test_bad_deformation_raises():
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3, 3\)"):
        MAT.pk2_stress(np.eye(2))
    with pytest.raises(ValueError, match="det C must be > 0"):
        MAT.strain_energy(-np.eye(3))
    with pytest.raises(ValueError, match="stretch must be finite and > 0"):
        MAT.uniaxial_true_stress_pa([1.2, 0.0])


def test_mpa_constructor_defaults_dict_and_hash():
    m = MooneyRivlin.from_mpa(c10=1.5, c01=0.5)
    assert (m.c10_pa, m.c01_pa, m.c20_pa) == (1.5e6, 0.5e6, 0.0)
    assert m.bulk_modulus_pa == pytest.approx(DEFAULT_BULK_TO_SHEAR * 4.0e6)
    assert MooneyRivlin.from_dict(m.to_dict()) == m
    assert m.content_hash() == MooneyRivlin.from_mpa(1.5, 0.5).content_hash()
    assert len(m.content_hash()) == 64
    assert m.content_hash() != MooneyRivlin.from_mpa(1.5, 0.5, c02=1e-9).content_hash()
    assert m.content_hash() != MooneyRivlin.from_mpa(1.5, 0.5, bulk_modulus=300).content_hash()
    assert json.loads(json.dumps(m.to_dict())) == m.to_dict()


# ---------------------------------------------------------------------- sfepy kernels and term
def _family_data(c: np.ndarray) -> dict[str, np.ndarray]:
    """sfepy TL family data (n_el=len(c), n_qp=1) computed from C by numpy."""
    n = c.shape[0]
    col = lambda a: np.ascontiguousarray(a.reshape(n, 1, -1, 1))  # noqa: E731
    tr = np.trace(c, axis1=1, axis2=2)
    return {
        "det_f": col(np.sqrt(np.linalg.det(c))),
        "tr_c": col(tr),
        "sym_inv_c": col(to_voigt_stress(np.linalg.inv(c))),
        "sym_c": col(to_voigt_stress(c)),
        "in2_c": col(0.5 * (tr**2 - np.einsum("nij,nji->n", c, c))),
    }


def test_numpy_matches_sfepy_builtin_kernels_without_higher_order_terms():
    from sfepy.terms.terms import terms as k

    m = MooneyRivlin.from_mpa(c10=1.5, c01=0.5, bulk_modulus=50.0)
    c = _random_c(5, seed=3)
    fd = _family_data(c)
    n = c.shape[0]
    const = lambda v: np.full((1, 1, 1, 1), v)  # noqa: E731
    s = np.zeros((n, 1, 6, 1))
    d = np.zeros((n, 1, 6, 6))
    for stress_fun, tan_fun, value, args in [
        ("dq_tl_he_stress_neohook", "dq_tl_he_tan_mod_neohook", 2 * m.c10_pa,
         ("det_f", "tr_c", "sym_inv_c")),
        ("dq_tl_he_stress_mooney_rivlin", "dq_tl_he_tan_mod_mooney_rivlin", 2 * m.c01_pa,
         ("det_f", "tr_c", "sym_inv_c", "sym_c", "in2_c")),
        ("dq_tl_he_stress_bulk", "dq_tl_he_tan_mod_bulk", m.bulk_modulus_pa,
         ("det_f", "sym_inv_c")),
    ]:
        out_s, out_d = np.zeros_like(s), np.zeros_like(d)
        getattr(k, stress_fun)(out_s, const(value), *[fd[a] for a in args])
        getattr(k, tan_fun)(out_d, const(value), *[fd[a] for a in args])
        s += out_s
        d += out_d
    assert _rel(s[:, 0, :, 0], to_voigt_stress(m.pk2_stress(c))) < 1e-12
    assert _rel(d[:, 0], to_voigt_tangent(m.material_tangent(c))) < 1e-12


def test_term_functions_match_numpy_on_family_data():
    from fea.terms import MooneyRivlin5TLTerm, mr5_stress, mr5_tan_mod

    c = _random_c(7, seed=4)
    fd = _family_data(c)
    args = [fd[a] for a in MooneyRivlin5TLTerm.family_data_names]
    iso = MooneyRivlin(*MAT.constants_pa, bulk_modulus_pa=1e-300)  # isochoric part only
    mat = MAT.constants_pa.reshape(1, 1, 1, 5)
    s = np.empty((7, 1, 6, 1))
    d = np.empty((7, 1, 6, 6))
    mr5_stress(s, mat, *args)
    mr5_tan_mod(d, mat, *args)
    assert _rel(s[:, 0, :, 0], to_voigt_stress(iso.pk2_stress(c))) < 1e-12
    assert _rel(d[:, 0], to_voigt_tangent(iso.material_tangent(c))) < 1e-12


@pytest.fixture(scope="module")
def cube():
    """Unit cube of 6 quadratic tets with a random displacement field (J from ~0.4 to ~1.6)."""
    from sfepy.discrete import FieldVariable, Integral
    from sfepy.discrete.fem import FEDomain, Field, Mesh

    nodes = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], float)
    tets = np.array([[0, 1, 3, 7], [0, 5, 1, 7], [0, 3, 2, 7], [0, 2, 6, 7], [0, 4, 5, 7],
                     [0, 6, 4, 7]])
    a, b, c, d = (nodes[tets[:, i]] for i in range(4))
    assert np.all(np.einsum("ij,ij->i", np.cross(b - a, c - a), d - a) > 0)
    mesh = Mesh.from_data("cube", nodes, None, [tets.astype(np.int32)],
                          [np.zeros(6, np.int32)], ["3_4"])
    omega = FEDomain("cube", mesh).create_region("Omega", "all")
    field = Field.from_args("disp", np.float64, "vector", omega, approx_order=2)
    u = FieldVariable("u", "unknown", field)
    v = FieldVariable("v", "test", field, primary_var_name="u")
    rng = np.random.default_rng(5)
    u0 = 0.08 * rng.standard_normal(field.get_coor().shape).ravel()
    u.set_data(u0)
    return {"omega": omega, "u": u, "v": v, "u0": u0, "integral": Integral("i", order=2),
            "econn": field.get_econn("cell", omega)}


def _terms(cube, material, exprs):
    from sfepy.base.base import Struct
    from sfepy.discrete import Material
    from sfepy.terms import Term

    from fea.terms import register_terms, sfepy_isochoric_terms

    register_terms()
    _, values = sfepy_isochoric_terms(material)
    solid = Material("solid", values={**values, "mu": np.array([[2 * material.c10_pa]]),
                                      "kappa": np.array([[2 * material.c01_pa]])})
    terms = []
    for expr in exprs:
        t = Term.new(expr, cube["integral"], cube["omega"], solid=solid, v=cube["v"],
                     u=cube["u"])
        t.setup()
        terms.append(t)
    solid.time_update(None, [Struct(terms=terms)])
    return terms


def test_sfepy_term_stress_matches_numpy_at_quadrature_points(cube):
    from sfepy.terms import Term

    (term,) = _terms(cube, MAT, ["dw_tl_he_mooney_rivlin5(solid.mr5, v, u)"])
    s_qp = term.evaluate(mode="qp", term_mode="stress")
    s_avg = term.evaluate(mode="el_avg", term_mode="stress")
    t_f = Term.new("ev_def_grad(u)", cube["integral"], cube["omega"], u=cube["u"])
    t_f.setup()
    f = t_f.evaluate(mode="qp")
    c = np.einsum("...ki,...kj->...ij", f, f)
    jac = np.sqrt(np.linalg.det(c))
    assert jac.min() < 0.8 and jac.max() > 1.2  # a genuinely large deformation
    iso = MooneyRivlin(*MAT.constants_pa, bulk_modulus_pa=1e-300)
    assert _rel(s_qp[..., 0], to_voigt_stress(iso.pk2_stress(c))) < 1e-12
    assert s_avg.shape == (6, 1, 6, 1) and np.all(np.isfinite(s_avg))


def test_sfepy_term_tangent_matrix_is_derivative_of_residual(cube):
    (term,) = _terms(cube, MAT, ["dw_tl_he_mooney_rivlin5(solid.mr5, v, u)"])
    u, u0, econn = cube["u"], cube["u0"], cube["econn"]
    mtx = term.evaluate(mode="weak", diff_var="u")[0][:, 0]  # (n_el, 3 n_en, 3 n_en)
    n_en = econn.shape[1]
    h = 1e-7
    worst = 0.0
    for el, local in [(0, 0), (2, 5), (5, 9)]:
        node = econn[el, local]
        for comp in range(3):
            du = np.zeros_like(u0)
            du[3 * node + comp] = h
            u.set_data(u0 + du)
            r_p = term.evaluate(mode="weak")[0][el, 0, :, 0]
            u.set_data(u0 - du)
            r_m = term.evaluate(mode="weak")[0][el, 0, :, 0]
            column = mtx[el][:, comp * n_en + local]  # sfepy orders element DOFs by component
            worst = max(worst, _rel(column, (r_p - r_m) / (2 * h)))
    u.set_data(u0)
    assert worst < 1e-6


def test_sfepy_term_equals_builtin_terms_without_higher_order(cube):
    m = MooneyRivlin.from_mpa(c10=1.5, c01=0.5)
    ours, nh, mr = _terms(cube, m, ["dw_tl_he_mooney_rivlin5(solid.mr5, v, u)",
                                    "dw_tl_he_neohook(solid.mu, v, u)",
                                    "dw_tl_he_mooney_rivlin(solid.kappa, v, u)"])
    for kwargs in ({}, {"diff_var": "u"}):
        vals = [t.evaluate(mode="weak", **kwargs)[0] for t in (ours, nh, mr)]
        assert _rel(vals[0], vals[1] + vals[2]) < 1e-13


def test_register_terms_is_idempotent_and_helper_strings():
    from sfepy.terms import term_table

    from fea.terms import MR_HIGH_TERM, MooneyRivlin5TLTerm, register_terms, sfepy_isochoric_terms

    assert register_terms() == register_terms() == MR_HIGH_TERM
    assert term_table[MR_HIGH_TERM] is MooneyRivlin5TLTerm
    terms, values = sfepy_isochoric_terms(MAT, integral="i2", region="Body", v="w", u="d",
                                          material_name="tpu")
    assert terms == [f"{MR_HIGH_TERM}.i2.Body(tpu.mr5, w, d)"]
    np.testing.assert_array_equal(values["mr5"], MAT.constants_pa[None, :])


# ---------------------------------------------------------------------- fit and presets
def test_fit_recovers_known_constants_from_synthetic_data():
    truth = MooneyRivlin.from_mpa(c10=0.8, c01=1.2, c20=0.05, c11=-0.02, c02=0.01)
    lam = np.union1d(np.linspace(0.75, 2.0, 40), [1.0])
    sig = truth.uniaxial_true_stress_pa(lam) * 1e-6
    res = fit_mooney_rivlin(lam, sig, min_stretch=0.7, regularization=0.0)
    np.testing.assert_allclose(res.material.constants_pa, truth.constants_pa, rtol=1e-4,
                               atol=1e-4 * truth.c10_pa)
    assert res.rmse_mpa < 1e-6 and res.n_points == 40  # the λ = 1 point is skipped
    assert res.material.bulk_modulus_pa == pytest.approx(100 * truth.shear_modulus_pa, rel=1e-4)


def test_fit_constrains_an_unstable_optimum():
    """Data from an unstable material (softening to a negative slope by λ = 1.8) are fitted
    with a model that stays stable over the requested range."""
    unstable = MooneyRivlin.from_mpa(c10=1.0, c01=0.2, c20=-0.25, stable_range=None)
    lam = np.linspace(1.05, 2.0, 20)
    assert path_derivatives(unstable.constants_pa, lam, "uniaxial")[1].min() < 0
    sig = unstable.uniaxial_true_stress_pa(lam) * 1e-6
    res = fit_mooney_rivlin(lam, sig, stable_range=(0.7, 2.0))
    assert res.min_path_stiffness_mpa > 0
    assert stability_check(res.material, (0.7, 2.0)) == pytest.approx(
        res.min_path_stiffness_mpa)
    assert res.rmse_mpa > 1e-4  # it could not (and must not) follow the unstable data exactly


def test_fit_input_errors():
    with pytest.raises(ValueError, match="equal length"):
        fit_mooney_rivlin([1.1, 1.2], [1.0])
    with pytest.raises(ValueError, match="true_stress_mpa must be finite"):
        fit_mooney_rivlin([1.1, 1.2, 1.3], [1.0, float("nan"), 2.0])
    with pytest.raises(ValueError, match="need >= 2 data points"):
        fit_mooney_rivlin([1.0, 1.5, 2.5], [0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match="stable_range"):
        fit_mooney_rivlin([1.1, 1.2], [1.0, 2.0], stable_range=(1.1, 2.0))


def test_read_test_csv_reports_file_row_and_column(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("stretch,true_stress_mpa\n1.0,0\n1.2,abc\n")
    with pytest.raises(ValueError, match=r"bad\.csv: row 3, column 'true_stress_mpa'"):
        read_test_csv(bad)
    bad.write_text("stretch,stress\n1.0,0\n")
    with pytest.raises(ValueError, match=r"missing column\(s\) \['true_stress_mpa'\]"):
        read_test_csv(bad)


@pytest.mark.parametrize("preset, csv_name", [
    (TPU_95A_SAINSMART, "sainsmart-tpu-95a"),
    (TPU_95A_OVERTURE, "overture-tpu-95a"),
    (TPU_85A_NINJAFLEX, "ninjatek-ninjaflex-85a"),
])
def test_presets_are_reproduced_by_refitting_the_packaged_data(preset, csv_name):
    lam, sig, _ = read_test_csv(FEA_DIR / "data" / f"{csv_name}.csv")
    res = fit_mooney_rivlin(lam, sig)
    scale = preset.shear_modulus_pa
    np.testing.assert_allclose(res.material.constants_pa, preset.constants_pa, rtol=0,
                               atol=1e-5 * scale)
    record = json.loads((FEA_DIR / "tpu_fits.json").read_text())[csv_name]
    np.testing.assert_allclose([record[f"{k}_mpa"] for k in
                                ("c10", "c01", "c20", "c11", "c02")],
                               preset.constants_pa * 1e-6, rtol=1e-5, atol=1e-8)
    # The fit passes through the data in range; the next (unfitted) point is within 4 %.
    assert res.max_rel_error < 1e-3
    above = lam > 2.0
    first = np.argmax(above)
    model = preset.uniaxial_true_stress_pa(lam[first]) * 1e-6
    assert abs(model / sig[first] - 1.0) < 0.04


@pytest.mark.parametrize("preset", [TPU_95A, TPU_95A_OVERTURE, TPU_85A_NINJAFLEX,
                                    PROTOTYPE_TPU])
def test_presets_are_strongly_elliptic_over_the_wall_stretch_range(preset):
    """Acoustic tensor Q_ik = A_iJkL N_J N_L of A = dP/dF positive definite for principal
    stretches in [0.5, 2.5] and random directions N (material stability in 3-D)."""
    rng = np.random.default_rng(6)
    l1, l2 = np.exp(rng.uniform(np.log(0.5), np.log(2.5), (2, 600)))
    l3 = 1.0 / (l1 * l2)
    keep = (l3 >= 0.5) & (l3 <= 2.5)
    f = np.zeros((keep.sum(), 3, 3))
    f[:, [0, 1, 2], [0, 1, 2]] = np.stack([l1[keep], l2[keep], l3[keep]], axis=1)
    c = f**2
    s, d = preset.pk2_stress(c), preset.material_tangent(c)
    a = (np.einsum("ik,nJL->niJkL", np.eye(3), s)
         + np.einsum("niI,nkK,nIJKL->niJkL", f, f, d))
    normals = rng.standard_normal((60, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    q = np.einsum("niJkL,mJ,mL->nmik", a, normals, normals)
    assert np.linalg.eigvalsh(q).min() > 0.0
    assert stability_check(preset) > 0.0


def test_default_preset_is_the_sainsmart_fit_and_stiffer_than_the_prototype():
    assert TPU_95A is TPU_95A_SAINSMART
    assert TPU_95A.shear_modulus_pa == pytest.approx(8.102e6, rel=1e-3)
    assert PROTOTYPE_TPU.shear_modulus_pa == pytest.approx(4.0e6)
    assert TPU_95A.bulk_modulus_pa == pytest.approx(100 * TPU_95A.shear_modulus_pa)
