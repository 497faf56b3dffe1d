"""Residual and tangent evaluation on the large-bending mesh: what session 7 changed, side by side.

Run: ``.venv/bin/python benchmarks/bench_fea_evaluation.py [--theta 90] [--repeat 3]``.
The ``large-bending`` preset on the default mesh (`MeshSettings()`), NinjaFlex 85A, the mixed
P2/P1 model at 0.3 MPa and a small random deformed state; all cases in this one process,
interleaved, best of ``--repeat`` (threads: whatever MKL picks, 2 on this machine).

1. residual and tangent with the reference mappings kept (`fea.problem.TLModel`: the saved
   mappings are the current ones) against sfepy's default, which rebuilt the mapping of the
   family data at every evaluation;
2. the material tangent `fea.terms.mr5_tan_mod` (in place, one temporary) against the
   straightforward formula (outer products, five temporaries), with their largest difference;
3. PARDISO on that tangent: numerical refactorisation and one solve with MKL's threads, and
   the first factorisation (ordering included);
4. the scatter positions of every term's element-matrix entries in the tangent (found once
   per model, on its first tangent: `fea.assembly._positions`, scipy's per-row element
   lookup) against one ``searchsorted`` of every entry's (row, column) key over the whole
   pattern's (before), with whether they are equal.

Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from bench_tangent import best_of, deformed_model


def _tan_mod_plain(out, mat, det_f, tr_c, sym_inv_c, sym_c, in2_c):
    """The material tangent as written before (the formula of `fea.terms`, term by term)."""
    from fea.material import invariant_derivatives
    from fea.terms import _constants, _invariant_gradients, _kernels, _unit_moduli

    b1, b2, i1b, i2b = _invariant_gradients(det_f, tr_c, sym_inv_c, sym_c, in2_c)
    c = _constants(mat)
    w1, w2 = invariant_derivatives(c, i1b, i2b)
    ones = _unit_moduli(det_f)
    d1, d2 = np.empty_like(out), np.empty_like(out)
    _kernels.dq_tl_he_tan_mod_neohook(d1, ones, det_f, tr_c, sym_inv_c)
    _kernels.dq_tl_he_tan_mod_mooney_rivlin(d2, ones, det_f, tr_c, sym_inv_c, sym_c, in2_c)
    b1t, b2t = np.swapaxes(b1, -1, -2), np.swapaxes(b2, -1, -2)
    c20, c11, c02 = c[..., 2], c[..., 3], c[..., 4]
    out[...] = (2.0 * (w1 * d1 + w2 * d2)
                + 4.0 * (2.0 * c20 * (b1 @ b1t) + c11 * (b1 @ b2t + b2 @ b1t)
                         + 2.0 * c02 * (b2 @ b2t)))


def _positions_searchsorted(mtx, rows, cols):
    """The scatter positions as `fea.assembly` found them before: one ``searchsorted`` of
    every entry's ``row * n + column`` key over the pattern's sorted keys."""
    n_r, n_c = rows.shape[1], cols.shape[1]
    r = np.broadcast_to(rows[:, :, None], (len(rows), n_r, n_c)).ravel().astype(np.int64)
    c = np.broadcast_to(cols[:, None, :], (len(cols), n_r, n_c)).ravel().astype(np.int64)
    active = (r >= 0) & (c >= 0)
    entry_rows = np.repeat(np.arange(mtx.shape[0], dtype=np.int64), np.diff(mtx.indptr))
    keys = entry_rows * mtx.shape[1] + mtx.indices
    out = np.full(r.shape, mtx.nnz, dtype=np.int64)
    out[active] = np.searchsorted(keys, r[active] * mtx.shape[1] + c[active])
    return out


def _term_connectivities(model) -> list:
    """(rows, columns) DOF arrays (cells, DOFs) of every matrix block the tangent scatters,
    captured from one tangent evaluation."""
    import fea.assembly as assembly

    seen, found = [], assembly._positions

    def capture(lookup, rows, cols):
        seen.append((rows.copy(), cols.copy()))
        return found(lookup, rows, cols)

    assembly._positions = capture
    try:
        model.evaluator.assemble = type(model.evaluator.assemble)()  # no positions cached
        model.tangent(model.zero_state())
    finally:
        assembly._positions = found
    return seen


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--theta", type=float, default=90.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    from fea import presets
    from fea.linsolvers import PardisoSolver
    from fea.terms import MR5_UP_TERM, mr5_tan_mod
    from geometry import design_preset

    model, x = deformed_model(design_preset("large-bending", theta_deg=args.theta),
                              presets.TPU_85A_NINJAFLEX)
    model.residual(x)
    fields = list(model.problem.fields.values())
    kept = [f.mappings0 for f in fields]

    def rebuilt(fn):
        def run():
            for f in fields:
                f.mappings0 = {}
            try:
                fn()
            finally:
                for f, m in zip(fields, kept, strict=True):
                    f.mappings0 = m
        return run

    rows = []
    for name, fn in (("residual", lambda: model.residual(x)),
                     ("tangent (assembled)", lambda: model.tangent(x))):
        base = best_of(rebuilt(fn), args.repeat)
        ours = best_of(fn, args.repeat)
        rows += [(name, "mapping rebuilt per call (sfepy default, before)", base, base),
                 (name, "reference mapping kept (now)", ours, base)]

    term = next(t for eq in model.problem.equations for t in eq.terms if t.name == MR5_UP_TERM)
    fd = term.get_family_data(term.get_args()[2], term.region, term.integral,
                              term.geometry_types["u"])
    mat = term.get_args()[0]
    fargs = [getattr(fd, n) for n in term.family_data_names]
    shape = fd.green_strain.shape[:-1] + fd.green_strain.shape[-2:-1]
    plain, ours = np.empty(shape), np.empty(shape)
    t_plain = best_of(lambda: _tan_mod_plain(plain, mat, *fargs), args.repeat)
    t_ours = best_of(lambda: mr5_tan_mod(ours, mat, *fargs), args.repeat)
    gap = float(np.abs(ours - plain).max() / np.abs(plain).max())
    rows += [("material tangent", "outer products (before)", t_plain, t_plain),
             (f"material tangent (max rel. difference {gap:.1e})", "in place (now)", t_ours,
              t_plain)]

    k = model.tangent(x).copy()
    b = np.random.default_rng(1).standard_normal(k.shape[0])
    solver = PardisoSolver()
    t0 = time.perf_counter()
    solver.factorize(k, model.row_signs)
    t_first = time.perf_counter() - t0
    t_f = best_of(lambda: solver.factorize(k, model.row_signs), args.repeat)
    t_s = best_of(lambda: solver.solve(b), args.repeat)
    solver.release()
    rows += [("PARDISO LDL^T", "first factorisation (ordering included)", t_first, t_first),
             ("PARDISO LDL^T", "refactorisation", t_f, t_first),
             ("PARDISO LDL^T", "one solve", t_s, t_first)]
    from fea.assembly import _position_lookup, _positions

    blocks = _term_connectivities(model)
    lookup = _position_lookup(k)
    t_keys = best_of(lambda: [_positions_searchsorted(k, r, c) for r, c in blocks], args.repeat)
    t_rows = best_of(lambda: [_positions(lookup, r, c) for r, c in blocks], args.repeat)
    same = all(np.array_equal(_positions_searchsorted(k, r, c), _positions(lookup, r, c))
               for r, c in blocks)
    rows += [("scatter positions", "one searchsorted over all keys (before)", t_keys, t_keys),
             (f"scatter positions ({len(blocks)} blocks, equal: {same})",
              "per-row lookup (now)", t_rows, t_keys)]
    print(f"theta = {args.theta:g} deg, large-bending, default mesh, {model.n_free} DOFs, "
          f"best of {args.repeat}\n")
    print("| step | variant | s | vs first row of its step |")
    print("|---|---|---|---|")
    for step, name, t, base in rows:
        print(f"| {step} | {name} | {t:.3f} | {t / base:.2f} |")


if __name__ == "__main__":
    main()
