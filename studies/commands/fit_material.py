"""``spatwin fit-material``: fit 5-parameter Mooney-Rivlin constants to test CSV curves.

Each CSV holds ``stretch``, ``true_stress_mpa`` and optionally ``mode`` (``uniaxial``,
``equibiaxial`` or ``planar``; default uniaxial); all rows of a file are fitted jointly (see
`fea.fit`). The JSON (``--json``) holds one material record per file, named by the file stem:
give it to any FEA command as ``--material fits.json:NAME`` (format: `fea.material_file`).

Example (the command that produced ``fea/tpu_fits.json`` and ``docs/tpu_fit.png``)::

    spatwin fit-material fea/data/sainsmart-tpu-95a.csv fea/data/overture-tpu-95a.csv \\
        fea/data/ninjatek-ninjaflex-85a.csv --json fea/tpu_fits.json --plot docs/tpu_fit.png \\
        --source "SoRoForge (MacCurdy Lab), TPU Data/allData_n20, doi 10.1089/3dp.2023.0010"

The stress column of those files is read as true stress in MPa, an assumption (see
``fea/data/README.md``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from studies.commands._args import finite_float, positive_float

NAME = "fit-material"
HELP = ("fit Mooney-Rivlin constants to test CSVs (stretch, true_stress_mpa, optional mode: "
        "uniaxial/equibiaxial/planar)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of the subcommand."""
    parser.add_argument("csv", nargs="+", type=Path, help="CSV file(s) with stretch, "
                        "true_stress_mpa and optionally mode; the label is the file stem")
    parser.add_argument("--max-stretch", type=positive_float, default=2.0,
                        help="fit points up to this stretch (default 2.0)")
    parser.add_argument("--stable-range", type=positive_float, nargs=2, default=(0.7, 2.0),
                        metavar=("LO", "HI"), help="stretch range that must stay stable")
    parser.add_argument("--regularization", type=finite_float, default=1e-3,
                        help="ridge weight on c20, c11, c02 (default 1e-3)")
    parser.add_argument("--bulk-modulus-mpa", type=positive_float, default=None,
                        help="bulk modulus (default 100 x fitted shear modulus)")
    parser.add_argument("--source", default=None,
                        help="where the data come from, recorded beside each file's name")
    parser.add_argument("--json", type=Path, default=None,
                        help="write the fit records here (a material file for --material)")
    parser.add_argument("--plot", type=Path, default=None, help="write a PNG of fit vs data")


def run(args: argparse.Namespace) -> int:
    """Fit every CSV, print a summary, write the JSON and PNG if asked."""
    from fea.errors import FitDataError
    from fea.fit import fit_mooney_rivlin, fit_record, plot_fit, read_test_csv
    from fea.material import STABLE_SEARCH_RANGE
    from studies.atomic import check_writable, output_set

    if args.json is not None:
        check_writable(args.json, flag="--json", suffixes=(".json",))
    if args.plot is not None:
        check_writable(args.plot, flag="--plot", suffixes=(".png",))
    records, plotted = {}, {}
    for path in args.csv:
        lam, sig, modes = read_test_csv(path)
        try:
            res = fit_mooney_rivlin(lam, sig, modes=modes, max_stretch=args.max_stretch,
                                    bulk_modulus=args.bulk_modulus_mpa,
                                    stable_range=tuple(args.stable_range),
                                    regularization=args.regularization)
        except FitDataError as exc:  # the data's fault: say which file
            raise FitDataError(f"{path}: {exc}") from None
        label = path.stem
        source = path.name if args.source is None else f"{path.name}: {args.source}"
        records[label] = fit_record(res, lam, sig, source=source, modes=modes)
        plotted[label] = (res, lam, sig, modes)
        r = records[label]
        lo, hi = res.drucker_range
        at_ends = lo <= STABLE_SEARCH_RANGE[0] or hi >= STABLE_SEARCH_RANGE[1]
        searched = " (at least: an end of the searched {:g}..{:g})".format(*STABLE_SEARCH_RANGE)
        print(f"{label}: c10={r['c10_mpa']:.6g} c01={r['c01_mpa']:.6g} c20={r['c20_mpa']:.6g} "
              f"c11={r['c11_mpa']:.6g} c02={r['c02_mpa']:.6g} K={r['bulk_modulus_mpa']:.6g} "
              f"MPa; mu0={r['shear_modulus_mpa']:.4g} MPa; rmse={res.rmse_mpa:.3g} MPa "
              f"max rel err={res.max_rel_error:.3g} on {res.n_points} points "
              f"({', '.join(f'{n} {m}' for m, n in res.points_per_mode.items())}) in "
              f"[{res.stretch_range[0]:.3f}, {res.stretch_range[1]:.3f}]; Drucker-stable "
              f"on all three paths for stretch in [{lo:.3g}, {hi:.3g}]"
              + (searched if at_ends else ""))
    with output_set() as outs:  # the JSON and the PNG together, or neither
        if args.json is not None:
            outs.file(args.json).write_text(json.dumps(records, indent=2) + "\n")
        if args.plot is not None:
            plot_fit(plotted, outs.file(args.plot))
    for path in (args.json, args.plot):
        if path is not None:
            print(f"wrote {path}")
    if args.json is not None:
        print(f"use it as --material {args.json}:NAME, NAME one of {', '.join(records)}")
    return 0
