"""``spatwin calibrate``: the material that makes the FEA match recordings at the printed angles.

Reads tidy recordings (``--data``: Parquet or CSV), takes their settled samples, and fits the
material (:func:`studies.calibration.calibrate`) against the nominal FEA response curves:
``--curves`` (a curves table), else the one a bench dataset names beside it, else the shipped
``studies/data/bench_curves.parquet``. ``--params scale`` (the default) costs no FEA solve;
``--params scale,nonlinear`` solves at the printed angles (cached). Writes a material file
(``--out``, the format of :mod:`fea.material_file`, with the calibration's residual, cost and
the data file's SHA-256) that every command taking ``--material`` reads.

Example (the shipped bench, synthetic)::

    spatwin calibrate --data studies/data/bench.parquet --split train --out material.json
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

from studies.commands._args import finite_float, positive_int

NAME = "calibrate"
HELP = ("calibrate the FEA material to recordings at the printed angles (settled tip "
        "positions; writes a material file)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of the subcommand."""
    parser.add_argument("--data", type=Path, required=True,
                        help="recordings: tidy dataset (.parquet or .csv) at the printed angles")
    parser.add_argument("--out", type=Path, required=True, help="material file (.json)")
    parser.add_argument("--curves", type=Path, default=None,
                        help="nominal FEA curves table (default: the one the dataset names, "
                             "else studies/data/bench_curves.parquet)")
    parser.add_argument("--material", default="TPU_95A", metavar="NAME|FILE[:NAME]",
                        help="the material the curves were solved with, the warm start (a "
                             "preset of fea.presets or a material file; default TPU_95A)")
    parser.add_argument("--params", default="scale", choices=("scale", "scale,nonlinear"),
                        help="scale: every constant and K times s (no FEA solve); "
                             "scale,nonlinear: also the second-order constants' ratio (FEA "
                             "solves at the printed angles and, for the result, all angles)")
    parser.add_argument("--split", default=None, metavar="NAME",
                        help="use only the rows whose split column is NAME (e.g. train)")
    parser.add_argument("--min-hold", type=finite_float, default=2.0,
                        help="shortest hold whose last sample counts as settled, s (default 2)")
    parser.add_argument("--no-offsets", action="store_true",
                        help="do not fit a tip offset per printed angle")
    parser.add_argument("--cache-dir", type=Path, default=None,
                        help="FEA curve cache for --params scale,nonlinear "
                             "(default .cache/fea-curves)")
    parser.add_argument("--workers", type=positive_int, default=1,
                        help="local FEA worker processes (scale,nonlinear)")
    parser.add_argument("--no-progress", action="store_true")


def run(args: argparse.Namespace) -> int:
    """Calibrate, print the constants, residual and cost, write the material file."""
    from fea.material_file import load_material
    from studies.atomic import atomic_write_text, check_writable
    from studies.calibration import calibrate
    from studies.commands._recordings import curves_path, rows_of_split
    from studies.commands.fea_dataset import executor_for
    from studies.schema import read_dataset
    from studies.shipped import read_curves_table

    check_writable(args.out, flag="--out", suffixes=(".json",))
    base, _ = load_material(args.material)
    df, meta = read_dataset(args.data)
    df = rows_of_split(df, args.split, args.data)
    curves_file = curves_path(args.curves, meta, args.data)
    curves = read_curves_table(curves_file)
    params = tuple(args.params.split(","))
    with executor_for(args.workers, None) as executor:
        cal = calibrate(df, curves, base, params, min_hold_s=args.min_hold,
                        fit_offsets=not args.no_offsets, cache_dir=args.cache_dir,
                        executor=executor, progress=not args.no_progress)
    record = cal.record(
        data_file=str(args.data), data_sha256=hashlib.sha256(args.data.read_bytes()).hexdigest(),
        data_synthetic=bool(meta.get("synthetic", False)), split=args.split,
        curves_file=str(curves_file), base_material=args.material, min_hold_s=args.min_hold)
    atomic_write_text(args.out, json.dumps(record, indent=2) + "\n")
    c = {k: record[k] for k in ("c10_mpa", "c01_mpa", "c20_mpa", "c11_mpa", "c02_mpa",
                                "bulk_modulus_mpa")}
    res, nom = cal.residual_mm, cal.nominal_residual_mm
    print(f"calibrated {args.params} on {cal.n_rows} settled samples at "
          f"{', '.join(f'{t:g}' for t in cal.offsets_mm)} deg"
          f"{' (synthetic data)' if meta.get('synthetic') else ''}: scale {cal.scale:.4f}, "
          f"second-order ratio {cal.ratio:.4f}")
    print("  " + " ".join(f"{k.removesuffix('_mpa')}={v:.6g}" for k, v in c.items()) + " MPa")
    print(f"  residual x/y/z/3d {res['x']:.3f} / {res['y']:.3f} / {res['z']:.3f} / "
          f"{res['3d']:.3f} mm (nominal {nom['x']:.3f} / {nom['y']:.3f} / {nom['z']:.3f} / "
          f"{nom['3d']:.3f} mm); cost {cal.n_solves} FEA solves")
    print(f"wrote {args.out}")
    return 0
