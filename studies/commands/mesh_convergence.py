"""``spatwin mesh-convergence``: is the mesh fine enough? One curve on a series of meshes.

Solves the same actuator 0 -> p_max on each mesh of ``--meshes`` (``SIZE``, ``SIZE:WALL`` or
``SIZE:WALL:EDGE`` in mm, as ``--mesh-size`` / ``--wall-size`` / ``--edge-size`` of ``spatwin
fea``), coarse to fine, and reports how much the tip travel changes from mesh to mesh at
every pressure level and, with three or more meshes in the asymptotic range, each mesh's
estimated error against the extrapolated limit (`fea.convergence`). The element size the
analysis uses is the smallest nominal one of a mesh (the wall or edge size where given: what
a series refines).

Every curve is cached by content hash (`fea.curve.response_curve`, ``--cache-dir``): an
interrupted study resumes where it stopped, and a mesh already solved by ``spatwin
fea-dataset`` or ``calibrate`` with the same settings is not solved again. Writes
``convergence.json`` (settings, hashes, versions, every mesh's curve, the estimate),
``convergence.csv`` (one row per mesh and level) and ``convergence.png``.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

from studies.commands._args import (
    DEFAULT_MAX_ELEMENTS,
    add_design_arguments,
    add_material_argument,
    positive_float,
    positive_int,
    theta_deg,
)
from studies.commands._cad_args import add_cad_arguments, cad_body_from_args

NAME = "mesh-convergence"
HELP = ("solve one actuator on a series of meshes: the change of the tip curve from mesh to "
        "mesh and each mesh's estimated error (JSON, CSV, PNG)")

log = logging.getLogger(__name__)

#: The default series: the default 4 mm mesh, then its cavity walls at 2.83 and 2 mm.
DEFAULT_SERIES = "4,4:2.83,4:2"


Mesh = tuple[float, float | None, float | None]  # (size, wall, edge) mm


def mesh_list(text: str) -> list[Mesh]:
    """Meshes ``SIZE[:WALL[:EDGE]],...`` (mm, > 0): two or more, of distinct element sizes."""
    meshes = []
    for item in text.split(","):
        parts = item.strip().split(":")
        try:
            values = [positive_float(v) for v in parts]
        except argparse.ArgumentTypeError:
            values = []
        if len(values) not in (1, 2, 3) or len(parts) != len(values):
            raise argparse.ArgumentTypeError(
                f"expected meshes SIZE[:WALL[:EDGE]] in mm separated by commas (e.g. 8,5.66,4 "
                f"or 4,4:2.83,4:2 or 4:2:1,4:2:0.7), got {item.strip()!r} in {text!r}")
        values += [None] * (3 - len(values))
        meshes.append(tuple(values))
    if len(meshes) < 2:
        raise argparse.ArgumentTypeError(f"a series needs at least two meshes, got {text!r}")
    sizes = [_element_size(m) for m in meshes]
    if len(set(sizes)) != len(sizes):
        raise argparse.ArgumentTypeError(
            f"two meshes of {text!r} have the same element size (the smallest of SIZE, WALL "
            "and EDGE): give each mesh a different one")
    return meshes


def _element_size(mesh: Mesh) -> float:
    return min(v for v in mesh if v is not None)


def _label(mesh: Mesh) -> str:
    return ":".join(f"{v:g}" for v in mesh if v is not None)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from studies.curve_sweep import DEFAULT_CACHE_DIR

    parser.add_argument("--meshes", type=mesh_list, default=DEFAULT_SERIES,
                        metavar="SIZE[:WALL[:EDGE]],...",
                        help="the series, mm: element size, optionally with the cavity walls' "
                             "and the cavity edges' (e.g. 8,5.66,4); three or more to judge "
                             f"convergence (default {DEFAULT_SERIES}: the default mesh and its "
                             "walls refined twice by sqrt 2, where a thin-walled actuator's "
                             "error sits; at slanted angles the chambers' sharp corners need "
                             "an edge series, e.g. 4:2:1.41,4:2:1,4:2:0.7)")
    parser.add_argument("--theta", type=theta_deg, default=None,
                        help="chamber angle, deg (35..145; default: the design's, 90)")
    parser.add_argument("--pmax", type=positive_float, default=None,
                        help="highest pressure, MPa (default: the design preset's)")
    parser.add_argument("--steps", type=positive_int, default=7,
                        help="pressure levels compared, evenly spaced to --pmax (default 7)")
    parser.add_argument("--tolerance", type=positive_float, default=2.0, metavar="PERCENT",
                        help="error a mesh may have to count as converged (default 2 %%)")
    parser.add_argument("--order", type=int, choices=(1, 2), default=2,
                        help="element order (2: mixed u-p, the default; 1: pure displacement)")
    parser.add_argument("--max-elements", type=positive_int, default=DEFAULT_MAX_ELEMENTS,
                        help="refuse meshes estimated above this many tetrahedra (default "
                             f"{DEFAULT_MAX_ELEMENTS})")
    parser.add_argument("--cache-dir", type=Path, default=DEFAULT_CACHE_DIR,
                        help=f"curve and mesh cache (default {DEFAULT_CACHE_DIR})")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    add_material_argument(parser, default=None, default_help="the design preset's")
    add_design_arguments(parser)
    add_cad_arguments(parser)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from fea import SolverSettings
    from fea.convergence import mesh_series
    from fea.curve import curve_key, curve_pressures_mpa, response_curve
    from fea.errors import MemoryBudgetError
    from fea.material_file import load_material
    from fea.pressure_limit import check_pressure
    from geometry import MeshSettings
    from geometry.cad_import import import_cad
    from geometry.estimate import check_mesh_size
    from studies.atomic import check_writable, output_set
    from studies.commands._args import design_from_args
    from studies.commands.fea import material_spec, p_max_mpa
    from studies.errors import SolverFailure, UsageError

    check_writable(args.out, flag="--out", folder=True)
    check_writable(args.cache_dir, flag="--cache-dir", folder=True)
    p_max = p_max_mpa(args)
    material, material_info = load_material(material_spec(args))
    body = cad_body_from_args(args)
    meshes = sorted(args.meshes, key=_element_size, reverse=True)  # coarse to fine
    settings = [MeshSettings(size_mm=s, wall_size_mm=w, edge_size_mm=e, order=args.order)
                for s, w, e in meshes]
    mesh_cache = args.cache_dir / "meshes"  # where `response_curve` looks for them
    if body is None:
        subject = design_from_args(args, theta=args.theta)
        check_pressure(p_max, subject, material, flag="--pmax")
        what = f"theta = {subject.theta_deg:g} deg"
        for m in settings:  # every mesh checked before the first is solved
            check_mesh_size(subject, m.size_mm, m.wall_size_mm, args.max_elements,
                            edge_size_mm=m.edge_size_mm)
    elif body.kind == "msh":
        raise UsageError(f"--cad {body.path}: a .msh keeps its own elements, so it cannot be "
                         "meshed at the sizes of --meshes; give the STEP or STL it came from")
    else:  # meshed now, all of them: a mesh too large is refused before any solve
        subject, what = body, f"body {body.path}"
        for m in settings:
            import_cad(body, m, cache_dir=mesh_cache, max_elements=args.max_elements)
    solver = SolverSettings(order=args.order, mixed=args.order == 2)
    step = p_max / args.steps
    labels = [_label(m) for m in meshes]
    print(f"{what} ({subject.content_hash()[:12]}), material "
          f"{material_info['name']}: {len(meshes)} meshes ({', '.join(labels)} mm), "
          f"{args.steps} levels to {p_max:g} MPa; curves cached in {args.cache_dir}")
    curves, times, cached = [], [], []
    resume = f" (the meshes before it are cached in {args.cache_dir}: a re-run resumes there)"
    from tqdm.auto import tqdm

    for label, mesh in tqdm(list(zip(labels, settings, strict=True)), desc="meshes",
                            unit="mesh", disable=args.no_progress or None, file=sys.stderr):
        key = curve_key(subject, material, mesh, solver, curve_pressures_mpa(p_max, step))
        cached.append((args.cache_dir / f"{key}.parquet").exists())
        t0 = time.perf_counter()
        try:
            curve = response_curve(subject, material, p_max, mesh, solver, args.cache_dir,
                                   step_mpa=step)
        except MemoryBudgetError as exc:
            raise MemoryBudgetError(f"mesh {label}: {exc}{resume}") from None
        except RuntimeError as exc:
            raise SolverFailure(f"mesh {label}: {exc}{resume}") from None
        times.append(time.perf_counter() - t0)
        curves.append(curve)
        log.info("mesh %s: %d DOFs, %.0f s", label, curve.meta["stats"]["n_dofs"], times[-1])
    pressures = curves[0].pressures_mpa[1:]
    travel = np.stack([c.tip_mm[1:] - c.tip_mm[0] for c in curves])
    report = mesh_series([_element_size(m) for m in meshes], travel)
    verdict = report.verdict(labels, pressures, args.tolerance / 100)
    with output_set() as outs:
        _write_json(outs.file(args.out / "convergence.json"), args, subject, material,
                    material_info, solver, labels, curves, times, cached, report, verdict)
        _frame(labels, curves, report).to_csv(outs.file(args.out / "convergence.csv"),
                                              index=False, float_format="%.6g")
        _plot(outs.file(args.out / "convergence.png"), labels, curves, report,
              args.tolerance, what)
    for label, c, t, hit in zip(labels, curves, times, cached, strict=True):
        d = c.tip_mm[-1] - c.tip_mm[0]
        when = (f"cached (solved in {c.meta['stats']['wall_time_s']:.1f} s)" if hit
                else f"{t:.1f} s")
        print(f"  mesh {label:>9} mm: {c.meta['stats']['n_dofs']:>8,} DOFs, {when}; tip "
              f"travel at {p_max:g} MPa ({d[0]:.3f}, {d[1]:.3f}, {d[2]:.3f}) mm")
    print(verdict)
    print(f"wrote {args.out}/convergence.(json|csv|png)")
    return 0


def _frame(labels, curves, report):
    """One row per mesh and level: travel, angles, change from the previous mesh, error."""
    import numpy as np
    import pandas as pd

    rows = []
    for i, (label, c) in enumerate(zip(labels, curves, strict=True)):
        travel = c.tip_mm[1:] - c.tip_mm[0]
        for j, p in enumerate(c.pressures_mpa[1:]):
            rows.append({
                "mesh": label, "element_size_mm": report.size_mm[i],
                "n_dofs": c.meta["stats"]["n_dofs"], "pressure_mpa": p,
                "dx_mm": travel[j, 0], "dy_mm": travel[j, 1], "dz_mm": travel[j, 2],
                "bend_deg": np.nan if c.bend_deg is None else c.bend_deg[j + 1],
                "twist_deg": np.nan if c.twist_deg is None else c.twist_deg[j + 1],
                "change_from_previous": np.nan if i == 0 else report.change[i - 1, j],
                "estimated_error": np.nan if report.error is None else report.error[i, j]})
    return pd.DataFrame(rows)


def _write_json(path, args, subject, material, material_info, solver, labels, curves, times,
                cached, report, verdict) -> None:
    import dataclasses
    import json

    record = {
        "command": "spatwin " + " ".join(sys.argv[1:]),
        "what": "one FEA tip curve on a series of meshes (simulated, not measured)",
        "design": dataclasses.asdict(subject), "design_hash": subject.content_hash(),
        "material": material.to_dict(), "material_hash": material.content_hash(),
        "material_source": {k: material_info[k] for k in ("spec", "name", "source")},
        "solver": solver.to_dict(), "tolerance": args.tolerance / 100,
        "meshes": [{"label": label, "settings": c.meta["mesh"], "curve_key": c.meta["key"],
                    "n_dofs": c.meta["stats"]["n_dofs"],
                    "n_tets": c.meta["mesh_meta"].get("n_tets"),
                    "solve_wall_time_s": c.meta["stats"]["wall_time_s"],
                    "this_run_s": t, "from_cache": hit, "pressures_mpa": c.pressures_mpa.tolist(),
                    "tip_mm": c.tip_mm.tolist(),
                    "bend_deg": None if c.bend_deg is None else c.bend_deg.tolist(),
                    "twist_deg": None if c.twist_deg is None else c.twist_deg.tolist()}
                   for label, c, t, hit in zip(labels, curves, times, cached, strict=True)],
        "convergence": report.to_dict(), "verdict": verdict,
        "versions": curves[-1].meta["versions"],
    }
    Path(path).write_text(json.dumps(record, indent=1, default=str))


def _plot(path, labels, curves, report, tolerance_pct, what) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(14, 4))
    for label, c in zip(labels, curves, strict=True):
        ax1.plot(c.pressures_mpa, np.linalg.norm(c.tip_mm - c.tip_mm[0], axis=1), "o-",
                 label=f"{label} mm ({c.meta['stats']['n_dofs']:,} DOFs)")
    ax1.set(xlabel="pressure (MPa)", ylabel="tip travel |d| (mm)",
            title=f"FEA tip travel, {what}")
    ax1.legend(fontsize=8)
    p = curves[0].pressures_mpa[1:]
    for i, row in enumerate(report.change):
        ax2.plot(p, 100 * row, "o-", label=f"{labels[i]} -> {labels[i + 1]}")
    ax2.axhline(tolerance_pct, color="k", ls="--", lw=1, label=f"{tolerance_pct:g} %")
    ax2.set(xlabel="pressure (MPa)", ylabel="change of tip travel (% of the finest's)",
            title="change from mesh to mesh")
    ax2.legend(fontsize=8)
    if report.asymptotic:
        value, title = report.error, "estimated error (Richardson)"
    elif report.drifting:
        value, title = report.spread, "DRIFTING: no error estimate;\ndistance to the finer meshes"
    else:
        value, title = report.spread, "distance to the finer meshes" + (
            "\n(scatter about the limit)" if report.state is not None else "")
    n = len(labels) if report.asymptotic else len(labels) - 1
    ax3.bar(labels[:n], 100 * value[:n].max(axis=1), color="0.6")
    ax3.axhline(tolerance_pct, color="k", ls="--", lw=1, label=f"{tolerance_pct:g} %")
    ax3.set(title=title, xlabel="mesh (SIZE[:WALL[:EDGE]] mm)",
            ylabel="largest over the levels (%)")
    ax3.legend(fontsize=8)
    for ax in (ax1, ax2, ax3):
        ax.grid(True, alpha=0.4)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
