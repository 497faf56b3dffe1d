"""Where a curve's Newton iterations and tangents go: one load path, increment by increment.

Run: ``.venv/bin/python benchmarks/bench_fea_march.py --theta 35 [--size 4] [--wall 2]
[--set max_step_pa=0.1e6 ...] [--const _REFRESH_RATIO=0.5 ...] [--out FILE.jsonl]``.

Solves the ``large-bending`` preset (NinjaFlex 85A, levels every 0.1 MPa to p_max) in this
process with `fea.solve`, and records for every Newton call of `fea.newton.march` (through
wrappers set up here; the solver code is not changed): the load it ran to, the pressure step,
whether it started from the predictor or was a retry from the last state, iterations, tangent
refreshes (assembly + factorisation), residual evaluations, converged or the cause, wall time.
``--set`` overrides `SolverSettings` fields; ``--const`` overrides the module constants of
`fea.newton` (Broyden memory, refresh ratio, ...) for side-by-side trials. The mesh comes
from the mesh cache (``.cache/meshes``), so its time is not in the curve's.

Prints one line per Newton call, a per-level summary and the totals; appends a JSON line.
"""

from __future__ import annotations

import argparse
import ast
import json
import time
from pathlib import Path

import numpy as np


def _instrument(records: list[dict]):
    """Wrap `fea.newton.newton` and `Jacobian.refresh` to log every Newton call."""
    import fea.newton as fn

    inner = fn.newton
    refresh = fn.Jacobian.refresh
    state = {"refreshes": 0, "predictor_refreshes": 0, "in_newton": False}

    def counted_refresh(self, x):
        state["refreshes" if state["in_newton"] else "predictor_refreshes"] += 1
        return refresh(self, x)

    def logged_newton(model, x0, ref, settings, jac, **kwargs):
        before = (state["refreshes"], model.timings["residuals"], time.perf_counter())
        state["in_newton"] = True
        try:
            out = inner(model, x0, ref, settings, jac, **kwargs)
        finally:
            state["in_newton"] = False
        records.append({
            "p_mpa": model._pressure / 1e6, "iterations": out.iterations,
            "refreshes": state["refreshes"] - before[0],
            "residuals": model.timings["residuals"] - before[1],
            "converged": out.converged, "cause": out.cause, "residual": out.residual,
            "s": time.perf_counter() - before[2]})
        return out

    fn.newton = logged_newton
    fn.Jacobian.refresh = counted_refresh
    return state


def _value(text: str):
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--preset", default="large-bending")
    ap.add_argument("--theta", type=float, default=35.0)
    ap.add_argument("--size", type=float, default=4.0, help="mesh size, mm")
    ap.add_argument("--wall", type=float, default=None, help="cavity-wall size, mm")
    ap.add_argument("--step", type=float, default=0.1, help="spacing of the levels, MPa")
    ap.add_argument("--p-max", type=float, default=None, help="MPa (default: the preset's)")
    ap.add_argument("--set", nargs="*", default=[], help="SolverSettings field=value")
    ap.add_argument("--const", nargs="*", default=[], help="fea.newton constant=value")
    ap.add_argument("--quiet", action="store_true", help="no per-call lines")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)

    import fea.newton as fn
    from fea import SolverSettings, presets, solve
    from fea.curve import curve_pressures_mpa
    from geometry import MeshSettings, design_preset, mesh_design

    for item in args.const:
        name, val = item.split("=", 1)
        if not hasattr(fn, name):
            raise SystemExit(f"fea.newton has no {name}")
        setattr(fn, name, _value(val))
    overrides = {k: _value(v) for k, v in (s.split("=", 1) for s in args.set)}
    settings = SolverSettings(**overrides)
    design = design_preset(args.preset, theta_deg=args.theta)
    material = getattr(presets, presets.DESIGN_MATERIALS[args.preset])
    p_max = presets.DESIGN_P_MAX_MPA[args.preset] if args.p_max is None else args.p_max
    pressures = curve_pressures_mpa(p_max, args.step)[1:] * 1e6
    load_before = Path("/proc/loadavg").read_text().split()[:3]
    spa = mesh_design(design, MeshSettings(size_mm=args.size, wall_size_mm=args.wall),
                      cache_dir=".cache/meshes")
    records: list[dict] = []
    counts = _instrument(records)
    t0 = time.perf_counter()
    res = solve(spa, material, pressures, settings=settings)
    wall = time.perf_counter() - t0
    load_after = Path("/proc/loadavg").read_text().split()[:3]
    if not args.quiet:
        print("p_mpa  its refr res conv  s  cause")
        for r in records:
            print(f"{r['p_mpa']:.4f} {r['iterations']:3d} {r['refreshes']:3d} {r['residuals']:3d}"
                  f" {r['converged']!s:5} {r['s']:6.1f} {r['cause']}")
    levels = []
    for st in res.status:
        levels.append({"p_mpa": st.pressure_pa / 1e6, "its": st.newton_iterations,
                       "increments": st.increments, "s": st.wall_time_s,
                       "converged": st.converged})
        print(f"level {st.pressure_pa / 1e6:.2f} MPa: {st.increments} increments, "
              f"{st.newton_iterations} its, {st.wall_time_s:.1f} s, converged {st.converged}")
    failed = sum(not r["converged"] for r in records)
    tips = (res.tip_m - res.reference_tip_m) * 1e3
    angles = res.tip_angles_deg(rest=True) if res.n_converged else np.zeros((0, 2))
    row = {
        "preset": args.preset, "theta_deg": args.theta, "size_mm": args.size,
        "wall_size_mm": args.wall, "settings": overrides, "consts": args.const,
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "load_before": load_before, "load_after": load_after, "n_dofs": res.n_dofs,
        "converged": res.converged, "solve_s": wall, "newton_iterations": res.newton_iterations,
        "newton_calls": len(records), "failed_calls": failed,
        "newton_refreshes": counts["refreshes"], "predictor_refreshes":
        counts["predictor_refreshes"], "timings": res.timings, "levels": levels,
        "level_travel_mm": tips.tolist(), "bend_deg": angles[:, 0].tolist(),
        "twist_deg": angles[:, 1].tolist(),
        "min_J": float(res.min_jacobian().min()) if res.n_converged else None,
        "calls": records}
    t = res.timings
    print(f"theta {args.theta:g}, {res.n_dofs} DOFs, {overrides} {args.const}: "
          f"{wall:.1f} s solve, converged {res.converged}, {res.newton_iterations} its in "
          f"{len(records)} Newton calls ({failed} failed), tangents {t['tangents']} "
          f"({t['tangent_s']:.1f} s + factorise {t.get('factorize_s', 0):.1f} s), residuals "
          f"{t['residuals']} ({t['residual_s']:.1f} s), solves {t.get('solve_s', 0):.1f} s; "
          f"load {load_before} -> {load_after}")
    if res.n_converged:
        print(f"tip travel at {res.pressures_pa[res.n_converged - 1] / 1e6:g} MPa: "
              f"{np.round(tips[-1], 3).tolist()} mm, bend {angles[-1, 0]:.2f}, "
              f"twist {angles[-1, 1]:.2f} deg, min J {row['min_J']:.3f}")
    if args.out:
        with args.out.open("a") as fh:
            fh.write(json.dumps(row) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
