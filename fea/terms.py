"""Our sfepy terms: the 5-parameter Mooney-Rivlin energy, alone or with the u-p pressure.

``dw_tl_he_mooney_rivlin5`` is a total-Lagrangian hyperelastic term (subclass of sfepy's
``HyperElasticTLBase``) with a ``1 x 5`` material argument ``(c10, c01, c20, c11, c02)`` in Pa for
``W_iso = c10 (Ī1-3) + c01 (Ī2-3) + c20 (Ī1-3)^2 + c11 (Ī1-3)(Ī2-3) + c02 (Ī2-3)^2``.
It covers all five constants in one term, so the tangent is assembled once instead of three
times (neo-Hooke + Mooney-Rivlin + a higher-order term); the volumetric part stays with the
solver (``dw_tl_bulk_penalty`` with ``K``) or goes into our second term.

``dw_tl_he_mooney_rivlin5_up`` (arguments ``material, v, u, p``) is the same energy plus the
hydrostatic stress ``-p J C^-1`` of the mixed u-p form: the two stresses and moduli are summed
per quadrature point and integrated by one ``B^T D B`` kernel call, so the displacement block of
the tangent is computed and assembled once, not twice (mr5 + sfepy's ``dw_tl_bulk_pressure``;
measured 0.50 + 0.44 s of evaluation and 2 x 0.26 s of assembly per tangent at θ = 35°).
Its derivative by ``p`` is sfepy's ``dw_tl_volume`` kernel, as in ``dw_tl_bulk_pressure``.

How it is computed, vectorised over all cells and quadrature points: sfepy's compiled neo-Hooke
and Mooney-Rivlin kernels with unit moduli give ``B1 = dĪ1/dC``, ``B2 = dĪ2/dC`` (stress kernels)
and ``D1 = 2 dB1/dC``, ``D2 = 2 dB2/dC`` (tangent kernels); then, with ``W1, W2`` from
`fea.material.invariant_derivatives`::

    S = 2 W1 B1 + 2 W2 B2
    D = 2 W1 D1 + 2 W2 D2 + 4 [2 c20 B1 B1^T + c11 (B1 B2^T + B2 B1^T) + 2 c02 B2 B2^T]

Voigt order 11, 22, 33, 12, 13, 23 with plain tensor components (sfepy's convention; the weak
form ``dw_he_rtm`` handles the shear factors). Supports the 'weak' mode (residual and tangent)
and 'el_avg' / 'qp' evaluation with ``term_mode='stress'`` or ``'strain'`` (from the base class).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from fea import sfepy_terms
from fea.material import MooneyRivlin, invariant_derivatives

sfepy_terms.load()  # before any other sfepy.terms import: keeps sfepy's JAX note off the screen

from sfepy.terms import register_term, term_table  # noqa: E402
from sfepy.terms.terms import terms as _kernels  # noqa: E402
from sfepy.terms.terms_hyperelastic_tl import HyperElasticTLBase  # noqa: E402

__all__ = [
    "MR5_TERM",
    "MR5_UP_TERM",
    "MR_HIGH_TERM",
    "MooneyRivlin5MixedTLTerm",
    "MooneyRivlin5TLTerm",
    "mr5_stress",
    "mr5_tan_mod",
    "register_terms",
    "sfepy_isochoric_terms",
]

#: Name of our term in sfepy's term table.
MR5_TERM = "dw_tl_he_mooney_rivlin5"
#: Name of the isochoric + hydrostatic-pressure (mixed u-p) term.
MR5_UP_TERM = "dw_tl_he_mooney_rivlin5_up"
#: The name the solver imports (the brief's name); the term covers all five constants.
MR_HIGH_TERM = MR5_TERM


def _unit_moduli(det_f: NDArray) -> NDArray:
    return np.ones((1, det_f.shape[1], 1, 1))


def _invariant_gradients(det_f, tr_c, sym_inv_c, sym_c, in2_c):
    """B1, B2 (n_el, n_qp, 6, 1) and isochoric invariants Ī1, Ī2 (n_el, n_qp, 1, 1)."""
    ones = _unit_moduli(det_f)
    b1 = np.empty_like(sym_c)
    b2 = np.empty_like(sym_c)
    _kernels.dq_tl_he_stress_neohook(b1, ones, det_f, tr_c, sym_inv_c)
    _kernels.dq_tl_he_stress_mooney_rivlin(b2, ones, det_f, tr_c, sym_inv_c, sym_c, in2_c)
    return b1, b2, det_f ** (-2.0 / 3.0) * tr_c, det_f ** (-4.0 / 3.0) * in2_c


def _constants(mat: NDArray) -> NDArray:
    """(n_el|1, n_qp, 1, 1, 5) view of the (n_el|1, n_qp, 1, 5) material for broadcasting."""
    return np.asarray(mat)[..., 0, :][..., None, None, :]


def mr5_stress(out, mat, det_f, tr_c, sym_inv_c, sym_c, in2_c, **kwargs):
    """Second Piola-Kirchhoff stress into out (n_el, n_qp, 6, 1), Pa; mat (…, n_qp, 1, 5)."""
    b1, b2, i1b, i2b = _invariant_gradients(det_f, tr_c, sym_inv_c, sym_c, in2_c)
    w1, w2 = invariant_derivatives(_constants(mat), i1b, i2b)
    out[...] = 2.0 * (w1 * b1 + w2 * b2)
    return 0


def mr5_tan_mod(out, mat, det_f, tr_c, sym_inv_c, sym_c, in2_c, **kwargs):
    """Material tangent dS/dE into out (n_el, n_qp, 6, 6), Pa; mat (…, n_qp, 1, 5).

    Written in place with one (n_el, n_qp, 6, 6) temporary: ``out = 2 W1 D1``, then
    ``+= 2 W2 D2`` and the rank-two part as one product ``[g1 g2] [B1 B2]^T`` with
    ``g1 = 8 c20 B1 + 4 c11 B2``, ``g2 = 4 c11 B1 + 8 c02 B2`` (0.09 -> 0.06 s per tangent on
    the theta = 90 large-bending mesh, benchmarks/bench_fea_evaluation.py).
    """
    b1, b2, i1b, i2b = _invariant_gradients(det_f, tr_c, sym_inv_c, sym_c, in2_c)
    c = _constants(mat)
    w1, w2 = invariant_derivatives(c, i1b, i2b)
    ones = _unit_moduli(det_f)
    d2 = np.empty_like(out)
    _kernels.dq_tl_he_tan_mod_neohook(out, ones, det_f, tr_c, sym_inv_c)
    _kernels.dq_tl_he_tan_mod_mooney_rivlin(d2, ones, det_f, tr_c, sym_inv_c, sym_c, in2_c)
    out *= 2.0 * w1
    d2 *= 2.0 * w2
    out += d2
    c20, c11, c02 = c[..., 2], c[..., 3], c[..., 4]
    g = np.concatenate([8.0 * c20 * b1 + 4.0 * c11 * b2, 4.0 * c11 * b1 + 8.0 * c02 * b2],
                       axis=-1)
    np.matmul(g, np.concatenate([b1, b2], axis=-1).swapaxes(-1, -2), out=d2)
    out += d2
    return 0


class MooneyRivlin5TLTerm(HyperElasticTLBase):
    r"""Hyperelastic 5-parameter Mooney-Rivlin term (isochoric part), total Lagrangian.

    :Definition:

    .. math::
        \int_{\Omega} S_{ij}(\ul{u}) \delta E_{ij}(\ul{u};\ul{v})

    :Arguments:
        - material : :math:`c_{10}, c_{01}, c_{20}, c_{11}, c_{02}` (1 x 5, Pa)
        - virtual  : :math:`\ul{v}`
        - state    : :math:`\ul{u}`
    """

    name = MR5_TERM
    family_data_names = ["det_f", "tr_c", "sym_inv_c", "sym_c", "in2_c"]
    arg_shapes = {"material": "1, 5", "virtual": ("D", "state"), "state": "D"}

    stress_function = staticmethod(mr5_stress)
    tan_mod_function = staticmethod(mr5_tan_mod)


class MooneyRivlin5MixedTLTerm(HyperElasticTLBase):
    r"""5-parameter Mooney-Rivlin isochoric stress plus the hydrostatic pressure of the mixed
    u-p form, total Lagrangian ('weak' mode only).

    :Definition:

    .. math::
        \int_{\Omega} (S^{iso}_{ij}(\ul{u}) - p J C^{-1}_{ij}) \delta E_{ij}(\ul{u};\ul{v})

    :Arguments:
        - material : :math:`c_{10}, c_{01}, c_{20}, c_{11}, c_{02}` (1 x 5, Pa)
        - virtual  : :math:`\ul{v}`
        - state    : :math:`\ul{u}`
        - state_p  : :math:`p` (Pa)

    Like sfepy's TL terms, the tangent uses the stress cached by the last residual evaluation
    unless ``stress_cache`` was reset to None (`fea.problem.TLModel.tangent` resets it).
    """

    name = MR5_UP_TERM
    arg_types = ("material", "virtual", "state", "state_p")
    arg_shapes = {"material": "1, 5", "virtual": ("D", "state"), "state": "D", "state_p": 1}
    arg_geometry_types = {("state_p", None): {"facet_extra": "facet"}}
    family_data_names = MooneyRivlin5TLTerm.family_data_names

    def get_fargs(self, mat, virtual, state, state_p, mode=None, term_mode=None,
                  diff_var=None, **kwargs):
        if mode != "weak":
            raise ValueError(f"{self.name} supports the 'weak' mode only, got {mode!r}")
        vg_u, _ = self.get_mapping(state)
        fd = self.get_family_data(state, self.region, self.integral,
                                  self.geometry_types[state.name], self.arg_steps[state.name],
                                  self.arg_derivatives[state.name])
        if diff_var == state_p.name:
            vg_p, _ = self.get_mapping(state_p)
            return (_kernels.dw_tl_volume, fd.mtx_f, fd.sym_inv_c, fd.det_f, vg_p, vg_u, 1, -1)
        p_qp = self.get(state_p, "val")
        args = [getattr(fd, name) for name in self.family_data_names]
        if diff_var is None or self.stress_cache is None:
            stress = np.empty_like(fd.green_strain)
            mr5_stress(stress, mat, *args)
            s_p = np.empty_like(stress)
            _kernels.dq_tl_stress_bulk_pressure(s_p, p_qp, fd.det_f, fd.sym_inv_c)
            stress += s_p
            self.stress_cache = stress
        if diff_var is None:
            return (self.weak_function, self.stress_cache, np.zeros((1, 1, 1, 1)), fd.mtx_f,
                    fd.det_f, vg_u, 0, 0)
        shape = fd.green_strain.shape[:-1] + fd.green_strain.shape[-2:-1]
        tan_mod, t_p = np.empty(shape), np.empty(shape)
        mr5_tan_mod(tan_mod, mat, *args)
        _kernels.dq_tl_tan_mod_bulk_pressure_u(t_p, p_qp, fd.det_f, fd.sym_inv_c)
        tan_mod += t_p
        return (self.weak_function, self.stress_cache, tan_mod, fd.mtx_f, fd.det_f, vg_u, 1, 0)


def register_terms() -> str:
    """Register our terms in ``sfepy.terms.term_table`` (idempotent); returns the isochoric
    term's name (the mixed one is `MR5_UP_TERM`)."""
    for cls in (MooneyRivlin5TLTerm, MooneyRivlin5MixedTLTerm):
        if term_table.get(cls.name) is not cls:
            register_term(cls)
    return MR5_TERM


def sfepy_isochoric_terms(
    material: MooneyRivlin,
    integral: str = "i",
    region: str = "Omega",
    v: str = "v",
    u: str = "u",
    material_name: str = "solid",
) -> tuple[list[str], dict[str, NDArray]]:
    """sfepy term strings and material values for the isochoric part of ``material``.

    Registers the term. The volumetric part ``K/2 (J-1)^2`` is not included (use
    ``material.bulk_modulus_pa`` with ``dw_tl_bulk_penalty`` or the mixed u-p terms).

    Parameters
    ----------
    material : MooneyRivlin
    integral, region, v, u : str
        Names of the sfepy integral, region, virtual and state variables.
    material_name : str
        Name of the sfepy ``Material`` that will hold the returned values.

    Returns
    -------
    terms : list of str
        e.g. ``["dw_tl_he_mooney_rivlin5.i.Omega(solid.mr5, v, u)"]`` (to be summed in the
        equation, sign +).
    values : dict
        ``{"mr5": array (1, 5) of (c10, c01, c20, c11, c02) in Pa}`` for
        ``Material(material_name, values=...)``.
    """
    name = register_terms()
    term = f"{name}.{integral}.{region}({material_name}.mr5, {v}, {u})"
    return [term], {"mr5": material.constants_pa[None, :].copy()}
