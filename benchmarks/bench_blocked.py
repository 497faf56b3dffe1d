"""Blocked tip force at one angle on a default and finer meshes: equilibrium and convergence.

Run: ``.venv/bin/python benchmarks/bench_blocked.py [--theta 90] [--wall-sizes 4,3]
[--holds xyz]``. For each wall element size (mm; 4 = the default mesh, `geometry.MeshSettings()`)
and each held set of tip components, one blocked-force solve 0 -> 0.6 MPa (default P2-P1 mixed
solver); prints a Markdown table: DOFs, wall time, the force at 0.6 MPa, the equilibrium
error ``|R_tip + R_clamp + P|`` against the force (the cavity resultant ``P`` integrated apart
from the solver), and the force's difference to the finest mesh's. Then, for the cost ratio,
the free tip curve (`fea.solve`, tip not held) on the first mesh. The meshes run one after
another in one process, so load from other jobs hits them alike.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from fea import TPU_95A, SolverSettings, solve  # noqa: E402
from fea.blocked import blocked_force  # noqa: E402
from fea.curve import curve_pressures_mpa  # noqa: E402
from geometry import MeshSettings, SPADesign, mesh_design  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--theta", type=float, default=90.0)
    parser.add_argument("--wall-sizes", default="4,3", help="wall element sizes, mm")
    parser.add_argument("--holds", default="xyz", help="comma list of held tip components")
    parser.add_argument("--pmax", type=float, default=0.6)
    args = parser.parse_args()
    design = SPADesign(theta_deg=args.theta)
    pressures = curve_pressures_mpa(args.pmax, 0.05)[1:] * 1e6
    rows = []
    for hold in args.holds.split(","):
        for wall in (float(w) for w in args.wall_sizes.split(",")):
            spa = mesh_design(design, MeshSettings(wall_size_mm=wall), cache_dir=".cache/meshes")
            t0 = time.perf_counter()
            bf = blocked_force(spa, TPU_95A, pressures, SolverSettings(), hold=hold)
            wall_s = time.perf_counter() - t0
            rows.append((hold, wall, bf, wall_s))
            print(f"hold {hold}, wall {wall:g} mm: {bf.force_n[-1]} N in {wall_s:.1f} s",
                  flush=True)
    first = float(args.wall_sizes.split(",")[0])
    spa = mesh_design(design, MeshSettings(wall_size_mm=first), cache_dir=".cache/meshes")
    t0 = time.perf_counter()
    free = solve(spa, TPU_95A, pressures, settings=SolverSettings())
    free_s = time.perf_counter() - t0
    print(f"\ntheta = {args.theta:g} deg, TPU_95A, force at {args.pmax:g} MPa\n")
    print("| tip held | wall elements (mm) | DOFs | wall s | Newton its | force (x, y, z) N | "
          "force N | equilibrium error / force | vs finest |")
    print("|---|---|---|---|---|---|---|---|---|")
    for hold in args.holds.split(","):
        mine = [r for r in rows if r[0] == hold]
        finest = min(mine, key=lambda r: r[1])[2]
        ref = finest.force_n[-1]
        for _, wall, bf, wall_s in mine:
            f = bf.force_n[-1]
            stats = bf.meta["stats"]
            rel = np.linalg.norm(f - ref) / np.linalg.norm(ref)
            print(f"| {hold} | {wall:g} | {stats['n_dofs']:,} | {wall_s:.1f} | "
                  f"{stats['newton_iterations']} | ({f[0]:.3f}, {f[1]:.3f}, {f[2]:.3f}) | "
                  f"{np.linalg.norm(f):.3f} | "
                  f"{bf.equilibrium_error_n[-1] / bf.magnitude_n[-1]:.1e} | {100 * rel:.2f} % |")

    first_blocked = next(r for r in rows if r[1] == first)
    print(f"\nfree tip curve on the {first:g} mm wall mesh: {free_s:.1f} s, "
          f"{free.newton_iterations} Newton its ({free.summary()}); blocked "
          f"(hold {first_blocked[0]}) / free wall time: {first_blocked[3] / free_s:.2f}")


if __name__ == "__main__":
    main()
