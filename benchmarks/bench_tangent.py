"""One Newton tangent on the SPA, piece by piece, ours against the sfepy/PARDISO baseline.

Run: ``.venv/bin/python benchmarks/bench_tangent.py [--theta 35] [--repeat 3]``.
Default mesh (`MeshSettings()`), default mixed P2/P1 model at 0.3 MPa, a small random deformed
state. Cases are interleaved, best of ``--repeat``, all in this one process (threads: whatever
MKL/OpenBLAS pick; set ``MKL_NUM_THREADS=1`` for one core). Compared side by side:

1. element matrices of the displacement block: our fused ``dw_tl_he_mooney_rivlin5_up`` against
   ``dw_tl_he_mooney_rivlin5`` + sfepy's ``dw_tl_bulk_pressure`` (two kernels);
2. the whole tangent: assembled by `fea.assembly.CsrScatter` against sfepy's ``assemble_to``;
3. PARDISO on that tangent: LU with PARDISO's default controls (the solver before this
   change), LU with ours (no iterative refinement unless pivots are perturbed), and LDL^T of
   the sign-symmetrised matrix (`fea.linsolvers.PardisoSolver`, the default now) -
   numerical refactorisation (phase 22) and one solve, with the relative residual.

Prints a Markdown table with ratios to the baseline of each group.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def best_of(fn, repeat: int) -> float:
    """Least wall time (s) of ``repeat`` calls of ``fn()``."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def deformed_model(design, material):
    """The mixed P2/P1 model of ``design`` on the default mesh (`MeshSettings()`) at 0.3 MPa
    and a small random deformed state: (`fea.problem.TLModel`, state)."""
    from fea import SolverSettings
    from fea.meshdata import mesh_data
    from fea.problem import TLModel
    from fea.verification import random_state
    from geometry import MeshSettings, mesh_design

    spa = mesh_design(design, MeshSettings(), cache_dir=".cache/meshes")
    model = TLModel(mesh_data(spa), material, "cavity", {"clamp": "xyz"}, {}, SolverSettings())
    model.set_load(0.3e6)
    return model, random_state(model, 3e-6, 1e5)


def _pardiso_default_lu(k):
    """LU as `fea.linsolvers` did before: pypardiso with PARDISO's default controls."""
    from pypardiso import PyPardisoSolver

    ps = PyPardisoSolver(mtype=11)
    ps._check_A(k)
    ps.set_phase(12)
    ps._call_pardiso(k, np.zeros((k.shape[0], 1)))

    def refactor():
        ps.set_phase(22)
        ps._call_pardiso(k, np.zeros((k.shape[0], 1)))

    def solve(b):
        ps.set_phase(33)
        return np.asarray(ps._call_pardiso(k, np.asfortranarray(b))).ravel()

    return refactor, solve, lambda: ps.free_memory(everything=True)


def _ours(k, signs):
    from fea.linsolvers import PardisoSolver

    solver = PardisoSolver()
    solver.factorize(k, signs)
    return (lambda: solver.factorize(k, signs)), solver.solve, solver.release, solver.mtype


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--theta", type=float, default=35.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()

    from fea.presets import TPU_95A
    from geometry import SPADesign

    model, x = deformed_model(SPADesign(theta_deg=args.theta), TPU_95A)
    rows = []
    model.residual(x)
    hook = model.evaluator.assemble
    t_ours = best_of(lambda: model.tangent(x), args.repeat)
    model.evaluator.assemble = None
    t_sfepy = best_of(lambda: model.tangent(x), args.repeat)
    model.evaluator.assemble = hook
    rows += [("tangent", "sfepy assemble_to (baseline)", t_sfepy, t_sfepy),
             ("tangent", "CsrScatter (ours)", t_ours, t_sfepy)]

    k = model.tangent(x).copy()
    b = np.random.default_rng(1).standard_normal(k.shape[0])
    cases = [("LU, PARDISO default controls (baseline)", _pardiso_default_lu(k)),
             ("LU, our controls", _ours(k, None)[:3]),
             ("LDL^T of diag(s) K (ours, default)", _ours(k, model.row_signs)[:3])]
    base_f = base_s = None
    for name, (refactor, solve, release) in cases:
        t_f = best_of(refactor, args.repeat)
        t_s = best_of(lambda solve=solve: solve(b), args.repeat)
        res = np.linalg.norm(k @ solve(b) - b) / np.linalg.norm(b)
        release()
        base_f, base_s = base_f or t_f, base_s or t_s
        rows += [("refactorise", name, t_f, base_f), (f"solve (rel. residual {res:.1e})", name,
                                                       t_s, base_s)]

    rows = _element_rows(model, args.repeat) + rows  # last: rewires the variables
    print(f"theta = {args.theta:g} deg, default mesh, {model.n_free} DOFs, best of "
          f"{args.repeat}\n")
    print("| step | variant | s | vs baseline |")
    print("|---|---|---|---|")
    for step, name, t, base in rows:
        print(f"| {step} | {name} | {t:.3f} | {t / base:.2f} |")


def _element_rows(model, repeat: int):
    """Element tangents of the displacement block: fused term against the two sfepy terms."""
    from sfepy.terms import Term

    ours = next(t for eq in model.problem.equations for t in eq.terms
                if t.name == "dw_tl_he_mooney_rivlin5_up")
    kw = {"integral": ours.integral, "region": ours.region,
          "solid": ours.get_materials(join=True)[0],
          **{v.name: v for v in ours.get_variables()}}
    parts = [Term.new("dw_tl_he_mooney_rivlin5(solid.mr5, v, u)", **kw),
             Term.new("dw_tl_bulk_pressure(v, u, p)", **kw)]
    for t in parts:
        t.setup()

    for t in parts:  # standalone set-up, untimed
        t.evaluate(mode="weak", diff_var="u")

    def fused():
        ours.stress_cache = None
        ours.evaluate(mode="weak", diff_var="u", standalone=False)

    def two():
        for t in parts:
            t.stress_cache = None
            t.evaluate(mode="weak", diff_var="u", standalone=False)

    t_two, t_fused = best_of(two, repeat), best_of(fused, repeat)
    return [("u-u element matrices", "mr5 + dw_tl_bulk_pressure (baseline)", t_two, t_two),
            ("u-u element matrices", "fused mr5_up (ours)", t_fused, t_two)]


if __name__ == "__main__":
    main()
