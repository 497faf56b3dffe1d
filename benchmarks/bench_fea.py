"""FEA benchmark: one response curve 0 -> p_max per case, each in its own process.

Records wall time, peak memory (max RSS of the case's process), DOFs, Newton iterations,
tangent factorisations, the time split (residuals, tangents, factorisations, solves) and the tip
at p_max. Cases:

- ``--curves 35,90,145``: the default mesh and solver at those angles;
- ``--solvers pardiso,superlu``: the linear solvers on one angle;
- ``--sizes 6,4.5,3``: mesh sizes (mm, walls too) at one angle, with a Richardson estimate of
  the tip travel at p_max from the three finest;
- ``--wall-sizes 4,2,1.5``: element sizes on the cavity walls (mm) with the default size
  elsewhere, at one angle, with the same Richardson estimate over the wall size;
- ``--linear``: pure-displacement linear tets (P1) on the default mesh at one angle, to
  compare with the (default) quadratic ones.

Results are appended as JSON lines to ``--out`` as each case finishes (so a long run can be
stopped and still reported). Example::

    .venv/bin/python benchmarks/bench_fea.py --curves 35,90 --out benchmarks/fea_runs.jsonl
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path


def run_case(case: dict) -> dict:
    """Solve one curve in this process and return its measurements."""
    from fea import SolverSettings, presets, solve
    from fea.curve import curve_pressures_mpa
    from geometry import MeshSettings, SPADesign, mesh_design

    design = SPADesign(theta_deg=case["theta_deg"])
    mesh = MeshSettings(**case.get("mesh", {}))
    solver = SolverSettings(**case.get("solver", {}))
    material = getattr(presets, case.get("material", "TPU_95A"))
    pressures = curve_pressures_mpa(case.get("p_max_mpa", 0.6), case.get("step_mpa", 0.05))
    spa = mesh_design(design, mesh, cache_dir=case.get("mesh_cache"))
    t0 = time.perf_counter()
    res = solve(spa, material, pressures[1:] * 1e6, settings=solver)
    wall = time.perf_counter() - t0
    travel = (res.tip_m - res.reference_tip_m) * 1e3
    return {
        **case,
        "converged": res.converged, "summary": res.summary(), "n_dofs": res.n_dofs,
        "n_tets": spa.meta["n_tets"], "wall_time_s": wall,
        "newton_iterations": res.newton_iterations,
        "peak_rss_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6,
        "timings": res.timings,
        "pressures_mpa": pressures[1:res.n_converged + 1].tolist(),
        "tip_mm": (res.tip_m * 1e3).tolist(), "travel_mm": travel.tolist(),
        "cavity_volume_mm3": (res.cavity_volume_m3 * 1e9).tolist(),
    }


def _spawn(case: dict) -> dict:
    out = subprocess.run([sys.executable, __file__, "--case", json.dumps(case)],
                         capture_output=True, text=True, check=False)
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
    if out.returncode != 0 or not lines:
        return {**case, "error": out.stderr[-2000:]}
    return json.loads(lines[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", help=argparse.SUPPRESS)
    parser.add_argument("--curves", default="", help="angles, deg, comma list")
    parser.add_argument("--solvers", default="", help="linear solvers, comma list")
    parser.add_argument("--sizes", default="", help="mesh sizes, mm, comma list")
    parser.add_argument("--wall-sizes", default="", help="cavity-wall element sizes, mm")
    parser.add_argument("--linear", action="store_true", help="P1 pure displacement case")
    parser.add_argument("--theta", type=float, default=90.0,
                        help="angle of --solvers/--sizes/--wall-sizes")
    parser.add_argument("--material", default="TPU_95A")
    parser.add_argument("--mesh-cache", default=".cache/meshes")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/fea_runs.jsonl"))
    args = parser.parse_args(argv)
    if args.case:
        print(json.dumps(run_case(json.loads(args.case))))
        return 0
    base = {"material": args.material, "mesh_cache": args.mesh_cache}
    cases = [{**base, "theta_deg": float(t)} for t in filter(None, args.curves.split(","))]
    cases += [{**base, "theta_deg": args.theta, "solver": {"linear_solver": s}}
              for s in filter(None, args.solvers.split(","))]
    cases += [{**base, "theta_deg": args.theta,
               "mesh": {"size_mm": float(h), "wall_size_mm": float(h)}}
              for h in filter(None, args.sizes.split(","))]
    cases += [{**base, "theta_deg": args.theta, "mesh": {"wall_size_mm": float(h)}}
              for h in filter(None, args.wall_sizes.split(","))]
    if args.linear:
        cases.append({**base, "theta_deg": args.theta, "mesh": {"order": 1},
                      "solver": {"order": 1, "mixed": False}})
    args.out.parent.mkdir(parents=True, exist_ok=True)
    results = []
    for case in cases:
        result = _spawn(case)
        results.append(result)
        with args.out.open("a") as fh:
            fh.write(json.dumps(result) + "\n")
        print(json.dumps({k: result.get(k) for k in
                          ("theta_deg", "mesh", "solver", "n_dofs", "wall_time_s",
                           "newton_iterations", "peak_rss_gb", "summary", "error")}),
              flush=True)
    for field in ("size_mm", "wall_size_mm"):
        series = [r for r in results
                  if r.get("converged") and next(iter(r.get("mesh", {})), None) == field]
        if len(series) >= 3:
            from fea.convergence import mesh_series

            report = mesh_series([r["mesh"][field] for r in series], [r["travel_mm"]
                                                                        for r in series])
            print(json.dumps({f"mesh_series_over_{field}": report.to_dict()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
