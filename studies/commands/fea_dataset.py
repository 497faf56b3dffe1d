"""``spatwin fea-dataset``: the FEA dataset over angles (cached per angle, resumable)."""

from __future__ import annotations

import argparse
import contextlib
from pathlib import Path

from studies.commands._args import (
    DEFAULT_MAX_ELEMENTS,
    add_design_arguments,
    add_material_argument,
    add_mesh_arguments,
    angle_list,
    dask_address,
    design_from_args,
    mesh_from_args,
    positive_float,
    positive_int,
)

NAME = "fea-dataset"
HELP = "FEA dataset over angles: a cached response curve per angle, every sequence evaluated"

#: Seconds to wait for a Dask scheduler to answer before giving up.
DASK_CONNECT_TIMEOUT_S = 5.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--thetas", type=angle_list, default="35:145:5",
                        help="angles, deg: start:stop:step (stop included) or a comma list, "
                             "each once, in 35..145")
    parser.add_argument("--sequences", type=Path, default=None,
                        help="sequence table (.parquet/.csv, see `spatwin sequences`); "
                             "default: the generator's defaults (52 sequences, seed 0)")
    parser.add_argument("--out", type=Path, required=True, help="output .parquet or .csv")
    parser.add_argument("--workers", type=positive_int, default=1,
                        help="local worker processes (1: run in this process)")
    parser.add_argument("--dask", metavar="ADDR", type=dask_address, default=None,
                        help="send each angle to this Dask scheduler, e.g. tcp://host:8786")
    add_mesh_arguments(parser, wall=False)
    parser.add_argument("--p-max", type=positive_float, default=0.6,
                        help="top of each curve, MPa")
    parser.add_argument("--cache-dir", type=Path, default=None,
                        help="per-angle curve cache (default .cache/fea-curves)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    add_material_argument(parser)
    add_design_arguments(parser)


def fea_settings(args: argparse.Namespace, mesh=None, solver=None, *, design=None):
    """``(mesh, solver)``: ``mesh`` and ``solver`` (default: `geometry.MeshSettings()` and
    `fea.SolverSettings()`) with ``--mesh-size``, ``--wall-size`` and ``--order`` applied
    (order 2 is mixed u-p, order 1 pure displacement).

    Raises `geometry.errors.MeshTooLargeError` if the mesh of ``design`` (default
    `geometry.SPADesign()`) would have more than ``--max-elements`` tetrahedra (the body
    volume barely changes with theta)."""
    import dataclasses

    from fea import SolverSettings
    from geometry import MeshSettings, SPADesign
    from geometry.estimate import check_mesh_size

    mesh = MeshSettings() if mesh is None else mesh
    solver = SolverSettings() if solver is None else solver
    mesh = mesh_from_args(args, mesh)
    if args.order is not None:
        mesh = dataclasses.replace(mesh, order=args.order)
        solver = dataclasses.replace(solver, order=args.order, mixed=args.order == 2)
    max_elements = getattr(args, "max_elements", DEFAULT_MAX_ELEMENTS)
    design = SPADesign() if design is None else design
    check_mesh_size(design, mesh.size_mm, mesh.wall_size_mm, max_elements,
                    edge_size_mm=mesh.edge_size_mm)
    return mesh, solver


@contextlib.contextmanager
def executor_for(workers: int, dask: str | None):
    """The executor of ``--workers``/``--dask`` (None for one local worker), closed after.

    A scheduler that does not answer within `DASK_CONNECT_TIMEOUT_S` is an ``OSError``."""
    if dask:
        from distributed import Client

        try:
            client = Client(dask, timeout=DASK_CONNECT_TIMEOUT_S)
        except OSError as exc:
            raise OSError(
                f"--dask {dask}: no Dask scheduler answered within {DASK_CONNECT_TIMEOUT_S:g} s "
                f"({exc}); start one (`dask scheduler`) or leave out --dask") from None
        with client:
            yield client.get_executor(pure=False)
    elif workers > 1:
        from studies.pool import local_pool

        with local_pool(workers) as ex:
            yield ex
    elif workers == 1:
        yield None
    else:
        raise ValueError(f"--workers must be >= 1, got {workers}")


def run(args: argparse.Namespace) -> int:
    from fea.material_file import load_material
    from fea.pressure_limit import check_pressure
    from studies.atomic import check_writable
    from studies.errors import SolverFailure
    from studies.sequences import generate_sequences, read_sequences
    from studies.sweep import DEFAULT_CACHE_DIR, fea_dataset

    cache_dir = args.cache_dir or DEFAULT_CACHE_DIR
    check_writable(args.out, flag="--out", suffixes=(".parquet", ".csv"))
    check_writable(cache_dir, flag="--cache-dir", folder=True)
    thetas = args.thetas
    material, _ = load_material(args.material)
    design = design_from_args(args)
    for theta in thetas:  # the design is feasible, and p_max in range, at every angle
        check_pressure(args.p_max, design_from_args(args, theta=theta), material,
                       flag="--p-max")
    seqs = read_sequences(args.sequences) if args.sequences else generate_sequences()
    mesh, solver = fea_settings(args, design=design)
    with executor_for(args.workers, args.dask) as executor:
        result = fea_dataset(thetas, seqs, design=design, material=material, mesh=mesh,
                             solver=solver, p_max_mpa=args.p_max,
                             cache_dir=cache_dir, executor=executor, out=args.out,
                             progress=not args.no_progress)
    done = len(result.meta["thetas_done_deg"])
    print(f"{done}/{len(thetas)} angles done ({len(result.computed)} computed, "
          f"{len(result.cached)} from the cache) in {result.wall_time_s:.1f} s; "
          + (f"{len(result.data)} rows written to {args.out}" if result.written else
             "nothing written"))
    for failure in result.failures:
        print(f"  FAILED theta {failure['theta_deg']:g} deg: {failure['reason']}")
    for failure in result.cache_failures:
        print(f"  not cached: theta {failure['theta_deg']:g} deg ({failure['reason']}); the "
              "dataset has it, a rerun will compute it again")
    if result.written is None:
        raise SolverFailure(f"none of the {len(thetas)} angles finished; {args.out} was not "
                            "written (an existing file is left as it was)")
    return 1 if result.failures else 0
