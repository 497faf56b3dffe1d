"""``spatwin geometry``: mesh one actuator design (or a body from ``--cad FILE``) and write
STL/VTU/MSH and a PNG."""

from __future__ import annotations

import argparse
import math

from geometry import (
    MeshSettings,
    cad_body_volume_mm3,
    cad_cavity_volume_mm3,
    mesh_design,
)
from geometry.estimate import check_mesh_size
from geometry.export import output_paths, write_all
from studies.commands._args import (
    add_design_arguments,
    add_mesh_arguments,
    design_from_args,
    mesh_from_args,
    theta_deg,
)
from studies.commands._cad_args import add_cad_arguments, cad_body_from_args

NAME = "geometry"
HELP = ("Mesh an SPA design (theta in degrees) or a body from --cad FILE (STEP/STL/MSH) and "
        "write STL (mm), VTU/MSH (m) and a PNG.")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``spatwin geometry`` (lengths in mm, angles in degrees)."""
    parser.add_argument("--theta", type=theta_deg, default=None,
                        help="chamber angle, deg (35..145; default: the design's, 90)")
    add_design_arguments(parser)
    add_cad_arguments(parser)
    add_mesh_arguments(parser, order_default=2)
    parser.add_argument("--seed", type=int, default=0, help="gmsh random seed (0)")
    parser.add_argument("--cache-dir", default=None, help="mesh cache folder (default: none)")
    parser.add_argument(
        "--out", default="out/spa", help="output prefix: writes OUT.stl/.vtu/.msh/.png (out/spa)"
    )


def run(args: argparse.Namespace) -> int:
    """Mesh, write the files, print volumes and counts; returns 0."""
    from studies.atomic import check_writable

    for path in output_paths(args.out).values():
        check_writable(path, flag="--out")
    if args.cache_dir is not None:
        check_writable(args.cache_dir, flag="--cache-dir", folder=True)
    settings = mesh_from_args(args, MeshSettings(order=args.order, seed=args.seed))
    body = cad_body_from_args(args)
    if body is not None:
        return _run_cad(args, body, settings)
    design = design_from_args(args, theta=args.theta)
    check_mesh_size(design, settings.size_mm, settings.wall_size_mm, args.max_elements,
                    edge_size_mm=settings.edge_size_mm)
    spa = mesh_design(design, settings, cache_dir=args.cache_dir)
    paths = _write(spa, args.out)
    print(f"design {design.content_hash()[:12]}  theta {design.theta_deg:g} deg")
    print(
        f"body volume   {spa.body_volume_mm3():10.1f} mm^3 (CAD {cad_body_volume_mm3(design):.1f})"
    )
    print(
        f"cavity volume {spa.cavity_volume_mm3():10.1f} mm^3 "
        f"(CAD {cad_cavity_volume_mm3(design):.1f})"
    )
    _print_mesh(spa, paths)
    return 0


def _run_cad(args: argparse.Namespace, body, settings: MeshSettings) -> int:
    """``--cad``: import, tag and mesh the file's body, write and print as for a design."""
    from geometry.cad_import import import_cad

    spa = import_cad(body, settings, cache_dir=args.cache_dir, max_elements=args.max_elements)
    paths = _write(spa, args.out)
    shift = ", ".join(f"{v:g}" for v in spa.meta["frame_shift_mm"])
    print(f"body {body.path} ({body.kind}, sha256 {body.sha256[:12]}), key "
          f"{body.content_hash()[:12]}; moved by -({shift}) mm into the clamp-face frame")
    print(f"body volume   {spa.body_volume_mm3():10.1f} mm^3")
    print(f"cavity volume {spa.cavity_volume_mm3():10.1f} mm^3")
    tip = ", ".join(f"{v:.2f}" for v in spa.tip_centroid_m() * 1e3)
    print(f"tip marker (centroid of the tip face) at ({tip}) mm")
    _print_mesh(spa, paths)
    return 0


def _write(spa, out) -> dict:
    from studies.atomic import output_set

    with output_set() as outs:  # all four files or none
        return write_all(spa, out, stage=outs.file)


def _print_mesh(spa, paths: dict) -> None:
    meta = spa.meta
    verb = "read" if meta.get("cad_kind") == "msh" else "meshed"
    how = "from cache" if meta["cache_hit"] else f"{verb} in {meta['mesh_time_s']:.1f} s"
    quality = (f"min SICN {meta['min_sicn']:.3f}" if math.isfinite(meta["min_sicn"])
               else "min SICN not computed (mesh read as it is)")
    print(
        f"nodes {meta['n_nodes']}  tets {meta['n_tets']} ({spa.mesh.cells[0].type})  "
        f"facets {meta['n_facets']}  {quality}  {how}"
    )
    for name in spa.facet_names:
        print(f"  {name:7s} {len(spa.facets(name))} facets")
    for kind, path in paths.items():
        print(f"wrote {kind}: {path}")
