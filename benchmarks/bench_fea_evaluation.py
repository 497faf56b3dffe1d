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
   the first factorisation (ordering included).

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
    print(f"theta = {args.theta:g} deg, large-bending, default mesh, {model.n_free} DOFs, "
          f"best of {args.repeat}\n")
    print("| step | variant | s | vs first row of its step |")
    print("|---|---|---|---|")
    for step, name, t, base in rows:
        print(f"| {step} | {name} | {t:.3f} | {t / base:.2f} |")


if __name__ == "__main__":
    main()
