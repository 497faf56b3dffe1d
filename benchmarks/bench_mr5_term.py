"""Cost of our 5-parameter Mooney-Rivlin term against sfepy's built-in hyperelastic terms.

Run: ``.venv/bin/python benchmarks/bench_mr5_term.py [--cells 10 10 10] [--repeat 5]``.
A unit block of Kuhn tetrahedra (6 per grid cell) with P2 displacement, order-2 quadrature
(4 points), a random displacement (3 % of the grid spacing). Per case: element residual and
element tangent (``Term.evaluate(mode="weak")``, no global sparse assembly), with the family data
(F, C, invariants) already cached, as in a Newton iteration where all terms share it. Cases are
interleaved in one run; best of ``--repeat``; wall and process CPU time, 1 thread.
Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from fea.material import MooneyRivlin  # noqa: E402
from fea.terms import register_terms, sfepy_isochoric_terms  # noqa: E402
from fea.verification import block_mesh  # noqa: E402

CASES = {
    "ours, 5 constants (1 term)": ["dw_tl_he_mooney_rivlin5(solid.mr5, v, u)"],
    "ours, c20=c11=c02=0 (1 term)": ["dw_tl_he_mooney_rivlin5(solid.mr2, v, u)"],
    "built-in neohook + mooney_rivlin (2 terms)": ["dw_tl_he_neohook(solid.mu, v, u)",
                                                   "dw_tl_he_mooney_rivlin(solid.kappa, v, u)"],
    "built-in neohook only (1 term)": ["dw_tl_he_neohook(solid.mu, v, u)"],
}


def _setup(cells: tuple[int, int, int]):
    from sfepy.base.base import Struct
    from sfepy.discrete import FieldVariable, Integral, Material
    from sfepy.discrete.fem import FEDomain, Field, Mesh
    from sfepy.terms import Term

    mm = block_mesh((1.0, 1.0, 1.0), cells)
    tets = mm.cells_dict["tetra"].astype(np.int32)
    mesh = Mesh.from_data("block", mm.points, None, [tets], [np.zeros(len(tets), np.int32)],
                          ["3_4"])
    omega = FEDomain("block", mesh).create_region("Omega", "all")
    field = Field.from_args("u", np.float64, "vector", omega, approx_order=2)
    u = FieldVariable("u", "unknown", field)
    v = FieldVariable("v", "test", field, primary_var_name="u")
    rng = np.random.default_rng(0)
    u.set_data(0.03 / max(cells) * rng.standard_normal(field.n_nod * 3))
    register_terms()
    mat = MooneyRivlin.from_mpa(c10=1.5, c01=0.5, c20=0.3, c11=-0.1, c02=0.05)
    _, vals5 = sfepy_isochoric_terms(mat)
    _, vals2 = sfepy_isochoric_terms(MooneyRivlin.from_mpa(c10=1.5, c01=0.5))
    solid = Material("solid", values={"mr5": vals5["mr5"], "mr2": vals2["mr5"],
                                      "mu": np.array([[3.0e6]]), "kappa": np.array([[1.0e6]])})
    integral = Integral("i", order=2)
    terms = {}
    for name, exprs in CASES.items():
        terms[name] = [Term.new(e, integral, omega, solid=solid, v=v, u=u) for e in exprs]
        for t in terms[name]:
            t.setup()
    solid.time_update(None, [Struct(terms=[t for ts in terms.values() for t in ts])])
    return terms, field.n_nod * 3, len(tets)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, nargs=3, default=(10, 10, 10))
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    terms, n_dof, n_el = _setup(tuple(args.cells))
    for ts in terms.values():  # warm-up: family data cache, imports
        for t in ts:
            t.evaluate(mode="weak")
    best = {(n, k): np.inf for n in terms for k in ("res", "tan")}
    cpu = dict(best)
    for _ in range(args.repeat):
        for name, ts in terms.items():
            for kind, kwargs in (("res", {}), ("tan", {"diff_var": "u"})):
                t0, c0 = time.perf_counter(), time.process_time()
                for t in ts:
                    t.evaluate(mode="weak", **kwargs)
                best[name, kind] = min(best[name, kind], time.perf_counter() - t0)
                cpu[name, kind] = min(cpu[name, kind], time.process_time() - c0)
    ref = cpu["built-in neohook + mooney_rivlin (2 terms)", "tan"]
    print(f"{n_el} P2 tets, {n_dof} DOFs, 4 quadrature points; {platform.processor() or ''} "
          f"load {os.getloadavg()[0]:.1f}")
    print("| case | residual wall s | residual CPU s | tangent wall s | tangent CPU s | "
          "tangent CPU / built-in pair |")
    print("|---|---|---|---|---|---|")
    for name in terms:
        print(f"| {name} | {best[name, 'res']:.3f} | {cpu[name, 'res']:.3f} | "
              f"{best[name, 'tan']:.3f} | {cpu[name, 'tan']:.3f} | "
              f"{cpu[name, 'tan'] / ref:.2f} |")


if __name__ == "__main__":
    main()
