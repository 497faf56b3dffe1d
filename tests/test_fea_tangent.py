"""The tangent behind Newton: our fused u-p term, our scatter assembly, its symmetry up to row
signs (what the LDL^T solver relies on) and its consistency with the residual."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from fea import SolverSettings
from fea.assembly import _position_lookup, _positions
from fea.linsolvers import PardisoSolver, SuperLUSolver
from fea.meshdata import mesh_data
from fea.presets import TPU_95A
from fea.problem import TLModel
from fea.verification import random_state
from geometry import MeshSettings, SPADesign, mesh_design

COARSE_P2 = MeshSettings(size_mm=10.0, wall_size_mm=10.0)


def _rel(a, b) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


@pytest.fixture(scope="module")
def spa(tmp_path_factory):
    return mesh_design(SPADesign(theta_deg=60.0), COARSE_P2,
                       cache_dir=tmp_path_factory.mktemp("meshes"))


def _loaded(spa):
    """Mixed P2/P1 model of a coarse θ = 60° SPA at 0.2 MPa, and a deformed state."""
    model = TLModel(mesh_data(spa), TPU_95A, "cavity", {"clamp": "xyz"}, {}, SolverSettings())
    model.set_load(0.2e6)
    return model, random_state(model, 2e-5, 1e5, seed=3)


@pytest.fixture(scope="module")
def loaded(spa):
    return _loaded(spa)


def test_fused_term_equals_mr5_plus_sfepy_bulk_pressure(spa):
    from sfepy.terms import Term

    model, x = _loaded(spa)  # its own: standalone term evaluation rewires the variables
    ours = next(t for eq in model.problem.equations for t in eq.terms
                if t.name == "dw_tl_he_mooney_rivlin5_up")
    model.residual(x)  # puts x into the variables
    kw = {"integral": ours.integral, "region": ours.region}
    args = {"solid": ours.get_materials(join=True)[0], **{v.name: v for v in ours.get_variables()}}
    parts = [Term.new("dw_tl_he_mooney_rivlin5(solid.mr5, v, u)", **kw, **args),
             Term.new("dw_tl_bulk_pressure(v, u, p)", **kw, **args)]
    for t in parts:
        t.setup()
    for diff_var in (None, "u", "p"):
        ours.stress_cache = None
        mine = ours.evaluate(mode="weak", diff_var=diff_var)[0]
        theirs = sum(t.evaluate(mode="weak", diff_var=diff_var)[0] for t in parts
                     if diff_var != "p" or t.name == "dw_tl_bulk_pressure")
        assert _rel(mine, theirs) < 1e-12, diff_var


def test_scatter_positions_index_each_entry_and_discard_constrained_ones():
    rng = np.random.default_rng(0)
    rows = rng.integers(0, 40, (25, 4))  # 25 "cells" coupling 4 rows with 3 columns each
    cols = rng.integers(0, 40, (25, 3))
    r, c = np.repeat(rows, 3, axis=1).ravel(), np.tile(cols, (1, 4)).ravel()
    extra = rng.integers(0, 40, (2, 200))  # entries no cell couples
    pattern = sp.csr_matrix((np.ones(len(r) + 200), (np.r_[r, extra[0]], np.r_[c, extra[1]])),
                            shape=(40, 40))
    pattern.sort_indices()
    index = {(i, j): k for k, (i, j) in enumerate(zip(*pattern.nonzero(), strict=True))}
    rows[3, 1], cols[7, 2] = -1, -5  # constrained DOFs
    pos = _positions(_position_lookup(pattern), rows, cols).reshape(25, 4, 3)
    for e, i, j in np.ndindex(pos.shape):
        free = rows[e, i] >= 0 and cols[e, j] >= 0
        assert pos[e, i, j] == (index[rows[e, i], cols[e, j]] if free else pattern.nnz)
    missing = next((i, j) for i in range(40) for j in range(40) if (i, j) not in index)
    with pytest.raises(RuntimeError, match="outside the tangent's sparsity pattern"):
        _positions(_position_lookup(pattern), np.array([[missing[0]]]), np.array([[missing[1]]]))


def test_scatter_assembly_equals_sfepy_assembly(loaded):
    model, x = loaded
    ours = model.tangent(x).copy()  # sfepy refills one matrix
    hook = model.evaluator.assemble
    try:
        model.evaluator.assemble = None
        theirs = model.tangent(x)
    finally:
        model.evaluator.assemble = hook
    assert ours.shape == theirs.shape and ours.nnz == theirs.nnz
    assert abs(ours - theirs).max() <= 1e-13 * abs(theirs).max()


def test_tangent_is_symmetric_after_the_row_signs(loaded):
    """Material, geometric and follower-pressure stiffness (the loaded surface ends on the
    clamp) are symmetric; the pressure rows are minus the transpose of the pressure columns."""
    model, x = loaded
    k = sp.diags(model.row_signs) @ model.tangent(x)
    assert abs(k - k.T).max() <= 1e-12 * abs(k).max()
    assert np.any(model.row_signs < 0)


def test_tangent_is_the_derivative_of_the_residual(loaded):
    model, x = loaded
    d = np.random.default_rng(4).standard_normal(model.n_free) * np.abs(x)
    h = 1e-3
    fd = (model.residual(x + h * d) - model.residual(x - h * d)) / (2 * h)
    kd = model.tangent(x) @ d
    assert np.linalg.norm(kd - fd) <= 1e-5 * np.linalg.norm(fd)


def test_tangent_does_not_depend_on_where_the_last_residual_was(loaded):
    """sfepy's TL terms cache the stress of the last residual; the tangent must not use it."""
    model, x = loaded
    model.residual(x)
    at_x = model.tangent(x).copy()  # sfepy refills one matrix
    model.residual(1.5 * x)
    after_elsewhere = model.tangent(x)
    assert abs(at_x - after_elsewhere).max() == 0.0


def _saddle(n_u=40, n_p=8, seed=0):
    """[[A, -B^T], [B, M]], symmetric after negating the last n_p rows and scaled like the u-p
    tangent (stiffness ~1e6 N/m, coupling ~1e-6 m^2, M ~1e-18 m^3/Pa); a solution with
    displacements ~1e-3 m and pressures ~1e5 Pa, and its right-hand side."""
    rng = np.random.default_rng(seed)
    a = sp.random(n_u, n_u, density=0.2, random_state=seed)
    a = (a @ a.T + sp.eye(n_u) * n_u) * 1e6
    b = (sp.random(n_p, n_u, density=0.3, random_state=seed + 1) + sp.eye(n_p, n_u)) * 1e-6
    m = sp.eye(n_p) * 1e-18
    k = sp.bmat([[a, -b.T], [b, m]], format="csr")
    signs = np.r_[np.ones(n_u), -np.ones(n_p)]
    x = np.r_[1e-3 * rng.standard_normal(n_u), 1e5 * rng.standard_normal(n_p)]
    return k, signs, x, k @ x


def _assert_solves(x, x_true, n_u=40):
    for block in (slice(0, n_u), slice(n_u, None)):
        assert np.abs(x[block] - x_true[block]).max() <= 1e-8 * np.abs(x_true[block]).max()


def test_pardiso_uses_ldlt_when_symmetric_up_to_signs_and_lu_otherwise():
    k, signs, x_true, b = _saddle()
    solver = PardisoSolver()
    solver.factorize(k, signs)
    assert solver.mtype == -2
    _assert_solves(solver.solve(b), x_true)
    solver.factorize(k * 1.5, signs)  # same pattern: numerical refactorisation only
    _assert_solves(solver.solve(b), x_true / 1.5)

    unsigned = PardisoSolver()  # without the signs the coupling blocks are antisymmetric
    unsigned.factorize(k)
    assert unsigned.mtype == 11
    _assert_solves(unsigned.solve(b), x_true)
    unsigned.release()

    skew = k + sp.csr_matrix(([0.3e6], ([0], [5])), shape=k.shape)
    solver.factorize(skew, signs)
    assert solver.mtype == 11
    x_skew = solver.solve(b)
    lu = SuperLUSolver()
    lu.factorize(skew, signs)
    _assert_solves(x_skew, lu.solve(b))
    solver.release()


def test_available_memory_is_read_from_the_kernel():
    from fea.linsolvers import _available_kb

    kb = _available_kb()
    assert kb is None or kb > 0


def test_pardiso_refuses_factors_larger_than_the_available_memory(monkeypatch):
    import fea.linsolvers
    from fea.errors import MemoryBudgetError

    k, signs, x, b = _saddle()
    monkeypatch.setattr(fea.linsolvers, "_available_kb", lambda: 0)
    solver = PardisoSolver()
    with pytest.raises(MemoryBudgetError, match=r"factors need [\d.]+ GB \(48 unknowns"):
        solver.factorize(k, signs)
    monkeypatch.setattr(fea.linsolvers, "_available_kb", lambda: None)  # not known: no check
    solver.factorize(k, signs)
    _assert_solves(solver.solve(b), x)
    solver.release()
