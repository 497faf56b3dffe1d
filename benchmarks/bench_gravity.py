"""Self weight against Euler-Bernoulli: a 100 x 5 x 5 mm cantilever on a mesh series.

Run: ``.venv/bin/python benchmarks/bench_gravity.py``. Clamped at x = 0 (all components),
gravity -z, density 100 kg/m^3 (sag 0.75 % of the length), the verification material
(E = 3 mu, incompressible). Prints a Markdown table: the FEA tip sag against
``w = q L^4 / (8 E I)`` and the clamp's reaction against the weight, per mesh (a few seconds).
"""

from __future__ import annotations

import time

from fea import solve
from fea.gravity import STANDARD_GRAVITY_M_S2, body_force_n_m3
from fea.verification import VERIFICATION_MATERIAL, block_mesh

L_M, SIDE_M, DENSITY = 0.1, 0.005, 100.0
SHAPES = [(20, 1, 1), (20, 2, 2), (40, 2, 2), (40, 3, 3), (80, 4, 4)]


def main() -> None:
    q = DENSITY * STANDARD_GRAVITY_M_S2 * SIDE_M**2
    e_pa = 3.0 * VERIFICATION_MATERIAL.shear_modulus_pa
    w_m = q * L_M**4 / (8.0 * e_pa * SIDE_M**4 / 12.0)
    print(f"Euler-Bernoulli sag {w_m * 1e3:.4f} mm, weight {q * L_M * 1e3:.4f} mN\n")
    print("| cells (x, y, z) | DOFs | s | sag mm | sag / Euler-Bernoulli | "
          "clamp reaction / weight - 1 |")
    print("|---|---|---|---|---|---|")
    for shape in SHAPES:
        t0 = time.perf_counter()
        res = solve(block_mesh((L_M, SIDE_M, SIDE_M), shape), VERIFICATION_MATERIAL, [0.0],
                    pressure_on=None, fixed={"x0": "xyz"}, tip="x1", reactions=["x0"],
                    body_force_n_m3=body_force_n_m3(DENSITY))
        sag = SIDE_M / 2 - res.reference_tip_m[2]  # the rest state is the sagged one
        ratio = res.reactions_n["x0"][-1, 2] / (q * L_M) - 1.0
        print(f"| {shape} | {res.n_dofs:,} | {time.perf_counter() - t0:.1f} | "
              f"{sag * 1e3:.4f} | {sag / w_m:.4f} | {ratio:.1e} |")


if __name__ == "__main__":
    main()
