"""Large bending: the ``large-bending`` design preset with the NinjaFlex 85A fit, 0 -> p_max.

``p_max`` is the preset's (`fea.presets.DESIGN_P_MAX_MPA`: 0.7 MPa), levels every ``--step``
MPa; ``--preset default`` times the default design (TPU_95A, 0.6 MPa) the same way, for a
ratio under the same load; ``--max-step`` sets ``SolverSettings.max_step_pa`` (MPa; default
the solver's 0.1) to time longer load increments side by side. One case per (theta, mesh),
each in its own process (one at a time: the machine is shared); ``--sizes 4,3:2`` is a 4 mm
mesh and a 3 mm one with 2 mm elements on the cavity walls (``MeshSettings.wall_size_mm``).
Records the wall time of the curve (mesh + solve, no cache), DOFs, Newton iterations, the tip
travel at p_max, the tip angles (``bend_deg``, ``twist_deg`` and the whole rotation angle of
the tip face), the smallest ``J`` over every element's quadrature points at every level, the
wall-stress limit of `fea.pressure_limit`, the solver's time split (``timings``: tangent
assembly, factorisation, residuals) and, per level, the tip travel and the cavity volume.
With two or more meshes at one angle it prints `fea.convergence`'s verdict on the series (the
change between the two finest; with three, the error estimate where the series is
asymptotic). A curve that stops early records the
pressure it reached and the angles and the tip travel there (``p_reached_mpa``,
``travel_at_p_reached_mm``).
Results are appended as JSON lines to ``--out``::

    .venv/bin/python benchmarks/bench_large_bending.py --thetas 90,35,145 --sizes 4 \\
        --out /tmp/large_bending.jsonl
    .venv/bin/python benchmarks/bench_large_bending.py --thetas 90 --sizes 6,4,3:2 \\
        --out /tmp/large_bending.jsonl
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def run_case(case: dict) -> dict:
    """Solve one curve in this process and return its measurements."""
    from fea import SolverSettings, presets, solve
    from fea.curve import curve_pressures_mpa
    from fea.pressure_limit import max_pressure_mpa
    from geometry import MeshSettings, design_preset, mesh_design

    design = design_preset(case["preset"], theta_deg=case["theta_deg"])
    material = getattr(presets, presets.DESIGN_MATERIALS[case["preset"]])
    mesh = MeshSettings(size_mm=case["size_mm"], wall_size_mm=case["wall_size_mm"])
    solver = SolverSettings(**({} if case.get("max_step_mpa") is None
                               else {"max_step_pa": case["max_step_mpa"] * 1e6}))
    pressures = curve_pressures_mpa(case["p_max_mpa"], case["step_mpa"])
    t0 = time.perf_counter()
    spa = mesh_design(design, mesh)
    res = solve(spa, material, pressures[1:] * 1e6, settings=solver)
    wall = time.perf_counter() - t0
    out = {**case, "converged": res.converged, "summary": res.summary(), "n_dofs": res.n_dofs,
           "wall_time_s": wall, "solve_s": res.wall_time_s,
           "newton_iterations": res.newton_iterations, "timings": res.timings,
           "p_limit_mpa": max_pressure_mpa(design, material)}
    if res.n_converged == 0:
        return out
    angles = res.tip_angles_deg(rest=True)
    travel_mm = (res.tip_m[-1] - res.reference_tip_m) * 1e3
    rotation = [float(np.degrees(np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1))))
                for r in _tip_rotations(res)]
    out.update({
        "p_reached_mpa": float(res.pressures_pa[res.n_converged - 1] / 1e6),
        "bend_deg": angles[:, 0].tolist(), "twist_deg": angles[:, 1].tolist(),
        "rotation_deg_at_pmax": rotation[-1],
        "min_J": float(res.min_jacobian().min()),
        "level_travel_mm": ((res.tip_m - res.reference_tip_m) * 1e3).tolist(),
        "cavity_volume_mm3": (res.cavity_volume_m3 * 1e9).tolist(),
    })
    if res.converged:  # the travel of a whole curve only, so meshes compare at one pressure
        out.update({"travel_mm": travel_mm.tolist(),
                    "travel_norm_mm": float(np.linalg.norm(travel_mm))})
    else:
        out["travel_at_p_reached_mm"] = travel_mm.tolist()
    return out


def _tip_rotations(res) -> np.ndarray:
    from fea.meshdata import mesh_data
    from fea.tip_orientation import tip_rotations

    data = mesh_data(res.mesh)
    return tip_rotations(data.points_m, data.facet_group("tip"),
                         res.displacement_m[:, data.input_vertex])


def _mesh_name(row: dict) -> str:
    wall = row["wall_size_mm"]
    return f"{row['size_mm']:g} mm" + ("" if wall is None else f" (walls {wall:g} mm)")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--preset", default="large-bending",
                    help="design preset (``default``: the reference, side by side)")
    ap.add_argument("--thetas", default="90,35,145")
    ap.add_argument("--sizes", default="4",
                    help="mesh sizes, mm, comma-separated; SIZE:WALL also sets wall_size_mm")
    ap.add_argument("--p-max", type=float, default=None,
                    help="MPa (default: the preset's, fea.presets.DESIGN_P_MAX_MPA)")
    ap.add_argument("--step", type=float, default=0.1, help="spacing of the levels, MPa")
    ap.add_argument("--max-step", type=float, default=None,
                    help="largest load increment, MPa (default: SolverSettings')")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--case", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.case:
        print(json.dumps(run_case(json.loads(args.case))))
        return 0
    from fea.presets import DESIGN_P_MAX_MPA

    p_max = DESIGN_P_MAX_MPA[args.preset] if args.p_max is None else args.p_max
    meshes = [(float(a), float(b[0]) if b else None)
              for a, *b in (s.split(":") for s in args.sizes.split(","))]
    rows = []
    for theta in (float(t) for t in args.thetas.split(",")):
        for size, wall_size in meshes:
            case = {"preset": args.preset, "theta_deg": theta, "size_mm": size,
                    "wall_size_mm": wall_size,
                    "p_max_mpa": p_max, "step_mpa": args.step, "max_step_mpa": args.max_step,
                    "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                    "load_before": Path("/proc/loadavg").read_text().split()[:3]}
            proc = subprocess.run([sys.executable, __file__, "--out", str(args.out), "--case",
                                   json.dumps(case)], capture_output=True, text=True)
            row = (json.loads(proc.stdout.strip().splitlines()[-1]) if proc.returncode == 0
                   else {**case, "error": proc.stderr[-2000:]})
            row["load_after"] = Path("/proc/loadavg").read_text().split()[:3]
            rows.append(row)
            with args.out.open("a") as fh:
                fh.write(json.dumps(row) + "\n")
            print(f"theta {theta:g} size {size:g} wall {wall_size}: "
                  f"{row.get('summary', row.get('error'))}; "
                  f"travel {row.get('travel_mm')}, bend {row.get('bend_deg', [None])[-1]}, "
                  f"twist {row.get('twist_deg', [None])[-1]}, min J {row.get('min_J')}",
                  flush=True)
    by_theta: dict[float, list[dict]] = {}
    for r in rows:
        if "travel_norm_mm" in r:
            by_theta.setdefault(r["theta_deg"], []).append(r)
    for theta, rs in by_theta.items():
        sizes = [min(r["size_mm"], r["wall_size_mm"] or r["size_mm"]) for r in rs]
        if len(rs) >= 2 and len(set(sizes)) == len(sizes):
            from fea.convergence import mesh_series
            from fea.curve import curve_pressures_mpa

            report = mesh_series(sizes, [r["level_travel_mm"] for r in rs])
            names = [_mesh_name(rs[i]) for i in np.argsort(sizes)[::-1]]  # coarse to fine
            print(f"theta {theta:g}: " + report.verdict(
                names, curve_pressures_mpa(p_max, args.step)[1:], 0.02))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
