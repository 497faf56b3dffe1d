"""``spatwin fea``: one SPA pressure ramp — tip curve (Parquet + CSV), VTU series, PNG.

``--blocked`` holds the tip face (``--hold``: all of it, or only some components) and writes
the blocked tip force against pressure instead (``blocked_force.parquet|csv|png``: fx, fy, fz
and the magnitude in N, the clamp reaction, the cavity pressure's resultant and the
equilibrium error). ``--gravity`` adds the self weight (density from the material file).
``--cad FILE`` solves a body read from a STEP/STL/MSH file instead of the parametric design
(`geometry.cad_import`; its mesh cache key is the file's content hash, the transform, the planes
and the mesh settings).
"""

from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path

from studies.commands._args import (
    add_design_arguments,
    add_material_argument,
    add_mesh_arguments,
    design_from_args,
    finite_float,
    mesh_from_args,
    positive_float,
    positive_int,
    theta_deg,
)
from studies.commands._cad_args import add_cad_arguments, cad_body_from_args

NAME = "fea"
HELP = "solve one actuator 0 -> p_max: tip curve (Parquet/CSV), ParaView VTU series, plot"

log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--theta", type=theta_deg, default=None,
                        help="chamber angle, deg (35..145; default: the design's, 90)")
    parser.add_argument("--pmax", type=positive_float, default=None,
                        help="highest pressure, MPa (default: the design preset's, "
                             "fea.presets.DESIGN_P_MAX_MPA: 0.6, 0.7 for large-bending; at "
                             "most where the walls leave the material's fitted range: 4.2 MPa "
                             "for the default design)")
    parser.add_argument("--steps", type=positive_int, default=12,
                        help="recorded pressure levels")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    add_material_argument(parser, default=None,
                          default_help="the design preset's (fea.presets.DESIGN_MATERIALS: "
                                       "TPU_95A, TPU_85A_NINJAFLEX for large-bending)")
    add_design_arguments(parser)
    add_cad_arguments(parser)
    add_mesh_arguments(parser, order_default=2)
    parser.add_argument("--linear-solver", choices=("pardiso", "superlu"), default="pardiso")
    parser.add_argument("--mesh-cache", type=Path, default=Path(".cache/meshes"))
    parser.add_argument("--no-vtu", action="store_true", help="skip the VTU series")
    parser.add_argument("--blocked", action="store_true",
                        help="hold the tip face and write the blocked tip force against "
                             "pressure (blocked_force.parquet|csv|png; no VTU series)")
    parser.add_argument("--hold", type=_hold, default="xyz",
                        help="with --blocked: the tip-face displacement components held at "
                             "zero (default xyz: all; z: a frictionless plate normal to z)")
    parser.add_argument("--hold-at", type=finite_float, default=0.0, metavar="MM",
                        help="with --blocked: move the held components by MM at rest first "
                             "(e.g. --hold z --hold-at -5: a plate 5 mm below the tip)")
    parser.add_argument("--gravity", nargs="?", type=_direction, const=(0.0, 0.0, -1.0),
                        default=None, metavar="X,Y,Z",
                        help="add the self weight along X,Y,Z (default -z); the density is "
                             "the material file's density_kg_m3")


def _hold(text: str) -> str:
    """Distinct letters of "xyz"."""
    if not text or set(text) - set("xyz") or len(set(text)) != len(text):
        raise argparse.ArgumentTypeError(
            f"expected distinct letters of xyz (e.g. xyz or z), got {text!r}")
    return text


def _direction(text: str) -> tuple[float, float, float]:
    """Three finite numbers X,Y,Z, not all zero."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(map(math.isfinite, values)) or not any(values):
        raise argparse.ArgumentTypeError(
            f"expected a direction X,Y,Z (three finite numbers, not all zero), got {text!r}")
    return values


def _body_force(args: argparse.Namespace, material_info: dict):
    """The self weight per unit volume (N/m^3) of ``--gravity``, or None."""
    from fea.gravity import body_force_n_m3
    from studies.errors import UsageError

    if args.gravity is None:
        return None
    density = material_info["density_kg_m3"]
    if density is None:
        raise UsageError(f"--gravity needs the material's density: --material "
                         f"{material_info['spec']} has none; give a material file with "
                         '"density_kg_m3" (TPU: about 1210)')
    return body_force_n_m3(density, args.gravity)


def _plot(curve, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    travel = curve.tip_mm - curve.tip_mm[0]
    for i, axis in enumerate("xyz"):
        rest = curve.tip_mm[0, i]
        ax1.plot(curve.pressures_mpa, travel[:, i], "o-", label=f"{axis} - {rest:.1f} mm")
    ax1.set(xlabel="pressure (MPa)", ylabel="tip displacement from rest (mm)",
            title=f"tip, theta = {curve.theta_deg:g} deg" if math.isfinite(curve.theta_deg)
            else "tip of the imported body")
    ax1.grid(True)
    ax1.legend()
    ax2.plot(curve.pressures_mpa, curve.cavity_volume_mm3 / 1e3, "o-", color="k")
    ax2.set(xlabel="pressure (MPa)", ylabel="cavity volume (cm^3)", title="cavity volume")
    ax2.grid(True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:

    import numpy as np

    from fea import SolverSettings, solve
    from fea.curve import curve_from_result, curve_pressures_mpa
    from fea.material_file import load_material
    from fea.pressure_limit import check_pressure
    from geometry import MeshSettings, mesh_design
    from geometry.estimate import check_mesh_size
    from studies.atomic import check_writable, output_set
    from studies.errors import SolverFailure

    check_writable(args.out, flag="--out", folder=True)
    check_writable(args.mesh_cache, flag="--mesh-cache", folder=True)
    args.pmax = p_max_mpa(args)
    material, material_info = load_material(material_spec(args))
    body_force = _body_force(args, material_info)
    body = cad_body_from_args(args)
    mesh = mesh_from_args(args, MeshSettings(order=args.order))  # the mesh's order: the solver's
    solver = SolverSettings(order=args.order, mixed=args.order == 2,
                            linear_solver=args.linear_solver)
    pressures = curve_pressures_mpa(args.pmax, args.pmax / args.steps)
    if body is None:
        design = design_from_args(args, theta=args.theta)
        check_pressure(args.pmax, design, material, flag="--pmax")
        check_mesh_size(design, mesh.size_mm, mesh.wall_size_mm, args.max_elements,
                        edge_size_mm=mesh.edge_size_mm)
        spa = mesh_design(design, mesh, cache_dir=args.mesh_cache)
    else:  # no parametric walls to bound --pmax by: the solver reports where it stops
        from geometry.cad_import import import_cad

        spa = import_cad(body, mesh, cache_dir=args.mesh_cache, max_elements=args.max_elements)
        design = spa.design
    what = f"theta = {design.theta_deg:g} deg" if body is None else f"body {body.path}"
    print(f"design {design.content_hash()[:12]}, {what}, material "
          f"{material_info['name']} ({material.content_hash()[:12]}): {spa.meta['n_tets']} "
          f"tetrahedra; solving {len(pressures) - 1} levels to {args.pmax:g} MPa")
    if args.blocked:
        return _run_blocked(args, spa, material, material_info, solver, pressures, body_force)
    try:
        result = solve(spa, material, pressures[1:] * 1e6, settings=solver,
                       body_force_n_m3=body_force)
    except RuntimeError as exc:  # the body cannot carry its own weight
        raise SolverFailure(str(exc)) from None
    print(result.summary())
    # all outputs as one set; a failed solve keeps the last good run's files and puts the
    # converged levels (to see where it failed) in vtu-failed/
    vtu = args.out / ("vtu" if result.converged else "vtu-failed")
    with output_set() as outs:
        if not args.no_vtu and result.n_converged:
            result.write_vtu_series(outs.folder(vtu))
            print(f"VTU series: {vtu / 'level.pvd'}")
        if result.converged:
            curve = curve_from_result(design, result, material, mesh, solver, spa.meta)
            curve.meta["material_source"] = _material_source(material_info)
            curve.meta["body_force_n_m3"] = _listed(body_force)
            curve.save(outs.file(args.out / "tip_curve.parquet"))
            curve.to_frame().to_csv(outs.file(args.out / "tip_curve.csv"), index=False,
                                    float_format="%.6f")
            _plot(curve, outs.file(args.out / "tip_curve.png"))
    if not result.converged:  # exit 1 in one line; the converged levels are in vtu-failed/
        raise SolverFailure(f"{what} did not reach {args.pmax:g} MPa: {result.failure}")
    travel = np.linalg.norm(curve.tip_mm[-1] - curve.tip_mm[0])
    print(f"tip travel at {args.pmax:g} MPa: {travel:.2f} mm "
          f"(x {curve.tip_mm[-1, 0]:.2f}, y {curve.tip_mm[-1, 1]:.2f}, "
          f"z {curve.tip_mm[-1, 2]:.2f} mm); wrote {args.out}/tip_curve.(parquet|csv|png)")
    return 0


def _material_source(material_info: dict) -> dict:
    return {k: material_info[k] for k in ("spec", "name", "source", "density_kg_m3")}


def _listed(body_force) -> list[float] | None:
    return None if body_force is None else [float(v) for v in body_force]


def _plot_blocked(blocked, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for i, axis in enumerate("xyz"):
        ax.plot(blocked.pressures_mpa, blocked.force_n[:, i], "o-", label=f"F{axis}")
    ax.plot(blocked.pressures_mpa, blocked.magnitude_n, "k--", label="|F|")
    ax.set(xlabel="pressure (MPa)", ylabel="blocked tip force (N)",
           title=f"blocked force, theta = {blocked.theta_deg:g} deg, tip held in "
                 f"{blocked.meta['hold']}")
    ax.grid(True)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def material_spec(args: argparse.Namespace) -> str:
    """``--material``, or the design preset's material (`fea.presets.DESIGN_MATERIALS`); a
    design file or CAD body takes the default design's."""
    from fea.presets import DESIGN_MATERIALS

    if args.material is not None:
        return args.material
    return DESIGN_MATERIALS.get(args.design, DESIGN_MATERIALS["default"])


def p_max_mpa(args: argparse.Namespace) -> float:
    """``--pmax`` (MPa), or the design preset's maximum pressure
    (`fea.presets.DESIGN_P_MAX_MPA`); a design file or CAD body takes the default design's."""
    from fea.presets import DESIGN_P_MAX_MPA

    if args.pmax is not None:
        return args.pmax
    return DESIGN_P_MAX_MPA.get(args.design, DESIGN_P_MAX_MPA["default"])


def _run_blocked(args, spa, material, material_info, solver, pressures, body_force) -> int:
    """``--blocked``: the tip face held, the blocked force written as a curve set."""
    from fea.blocked import blocked_force
    from studies.atomic import output_set
    from studies.errors import SolverFailure

    try:
        blocked = blocked_force(spa, material, pressures[1:] * 1e6, solver, hold=args.hold,
                                hold_at_mm=args.hold_at, body_force_n_m3=body_force)
    except RuntimeError as exc:  # one line, exit 1
        raise SolverFailure(str(exc)) from None
    blocked.meta["material_source"] = _material_source(material_info)
    stem = args.out / "blocked_force"
    with output_set() as outs:
        blocked.save(outs.file(stem.with_suffix(".parquet")))
        blocked.to_frame().to_csv(outs.file(stem.with_suffix(".csv")), index=False,
                                  float_format="%.6g")
        _plot_blocked(blocked, outs.file(stem.with_suffix(".png")))
    f = blocked.force_n[-1]
    where = f" moved {args.hold_at:g} mm" if args.hold_at else ""
    print(f"blocked tip force at {blocked.p_max_mpa:g} MPa (tip held in {args.hold}{where}): "
          f"{blocked.magnitude_n[-1]:.4g} N (x {f[0]:.4g}, y {f[1]:.4g}, z {f[2]:.4g} N); "
          f"equilibrium error {blocked.equilibrium_error_n.max():.2g} N; "
          f"{blocked.meta['stats']['wall_time_s']:.1f} s; wrote {stem}.(parquet|csv|png)")
    return 0
