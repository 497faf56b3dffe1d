"""``spatwin import``: tracking CSV recordings into the tidy table (source = experiment)."""

from __future__ import annotations

import argparse
from pathlib import Path

from studies.commands._args import finite_float

NAME = "import"
HELP = "import tracking CSV files (time, pressure, tip x y z) as an experiment dataset"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", type=Path, nargs="+", help="CSV files")
    parser.add_argument("--out", type=Path, required=True, help="output .parquet or .csv")
    parser.add_argument("--theta", type=finite_float, action="append", default=None,
                        help="angle, deg: once for all files or once per file, in order "
                             "(omit when the files have a theta column)")
    parser.add_argument("--length-unit", choices=("mm", "m"), default=None)
    parser.add_argument("--pressure-unit", choices=("MPa", "kPa", "bar"), default=None)
    parser.add_argument("--time-unit", choices=("s", "ms"), default=None)
    parser.add_argument("--map", action="append", default=[], metavar="QUANTITY=HEADER",
                        help="column mapping, e.g. --map time=t_cam --map x='X pos' "
                             "(quantities: time pressure x y z sequence theta)")
    parser.add_argument("--design-id", default=None, help="id of the printed design")


def _mapping(items: list[str]) -> dict[str, str]:
    from studies.errors import UsageError

    mapping = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip() or not value.strip():
            raise UsageError(f"--map needs QUANTITY=HEADER, got {item!r}")
        mapping[key.strip()] = value.strip()
    return mapping


def run(args: argparse.Namespace) -> int:
    from studies.atomic import check_writable
    from studies.importer import import_csv

    check_writable(args.out, flag="--out", suffixes=(".parquet", ".csv"))
    df, meta = import_csv(args.files, theta_deg=args.theta, length_unit=args.length_unit,
                          pressure_unit=args.pressure_unit, time_unit=args.time_unit,
                          columns=_mapping(args.map), design_id=args.design_id, out=args.out)
    print(f"imported {meta['n_steps']} steps in {meta['n_sequences']} sequences from "
          f"{len(args.files)} file(s) to {args.out}")
    return 0
