"""STEP round trip: the parametric design against the same design written to STEP and imported.

    .venv/bin/python benchmarks/bench_cad_roundtrip.py [--sizes 6,4] [--theta 90] [--pmax 0.6]

For each mesh size the design is meshed by `geometry.mesh_design` and, after
`geometry.cad.build_solid` + ``gmsh.write("design.step")``, by `geometry.cad_import.import_cad`
with the same `MeshSettings` (default order 2, mixed u-p solver); both are solved along
0 -> p_max in 12 levels (as ``spatwin fea``). Printed: tetrahedra, mesh and solve time of each,
the largest tip-position difference over the levels in % of the parametric tip travel.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import gmsh
import numpy as np

from fea import SolverSettings, solve
from fea.curve import curve_pressures_mpa
from fea.presets import TPU_95A
from geometry import MeshSettings, SPADesign, mesh_design
from geometry.cad import build_solid
from geometry.cad_import import CADBody, import_cad


def write_step(design: SPADesign, path: Path) -> None:
    gmsh.initialize(readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("design")
        build_solid(design)
        gmsh.write(str(path))
    finally:
        gmsh.finalize()


def tip_curve(spa, pressures_mpa) -> tuple[np.ndarray, float]:
    result = solve(spa, TPU_95A, pressures_mpa[1:] * 1e6, settings=SolverSettings())
    if not result.converged:
        raise RuntimeError(result.summary())
    return np.vstack([result.reference_tip_m, result.tip_m]) * 1e3, result.wall_time_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="6,4", help="mesh sizes, mm")
    parser.add_argument("--theta", type=float, default=90.0)
    parser.add_argument("--pmax", type=float, default=0.6)
    args = parser.parse_args()
    design = SPADesign(theta_deg=args.theta)
    pressures = curve_pressures_mpa(args.pmax, args.pmax / 12)
    with tempfile.TemporaryDirectory() as tmp:
        step = Path(tmp) / "design.step"
        write_step(design, step)
        body = CADBody.from_file(step)
        print(f"theta = {args.theta:g} deg, 0 -> {args.pmax:g} MPa in 12 levels, TPU_95A, P2 "
              "mixed")
        print("| mesh size (mm) | tets param / STEP | mesh s param / STEP | solve s param / "
              "STEP | tip travel (mm) | max tip difference (% of travel) |")
        print("|---|---|---|---|---|---|")
        for size in (float(s) for s in args.sizes.split(",")):
            settings = MeshSettings(size_mm=size)
            t0 = time.perf_counter()
            param = mesh_design(design, settings)
            t1 = time.perf_counter()
            cad = import_cad(body, settings)
            t2 = time.perf_counter()
            tip_p, solve_p = tip_curve(param, pressures)
            tip_c, solve_c = tip_curve(cad, pressures)
            travel = float(np.linalg.norm(tip_p[-1] - tip_p[0]))
            diff = float(np.linalg.norm(tip_c - tip_p, axis=1).max()) / travel * 100
            print(f"| {size:g} | {param.meta['n_tets']} / {cad.meta['n_tets']} | "
                  f"{t1 - t0:.1f} / {t2 - t1:.1f} | {solve_p:.1f} / {solve_c:.1f} | "
                  f"{travel:.2f} | {diff:.3f} |", flush=True)


if __name__ == "__main__":
    main()
