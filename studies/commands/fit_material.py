"""``spatwin fit-material``: fit 5-parameter Mooney-Rivlin constants to uniaxial CSV curves.

Example (the command that produced ``fea/tpu_fits.json`` and ``docs/tpu_fit.png``)::

    spatwin fit-material fea/data/sainsmart-tpu-95a.csv fea/data/overture-tpu-95a.csv \\
        fea/data/ninjatek-ninjaflex-85a.csv --json fea/tpu_fits.json --plot docs/tpu_fit.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from studies.commands._args import finite_float, positive_float

NAME = "fit-material"
HELP = "fit Mooney-Rivlin constants to uniaxial tension CSVs (stretch, true_stress_mpa)"

_SOURCE = ("SoRoForge (MacCurdy Lab), repository MacCurdyLab/SoRoForge, folder "
           "'TPU Data/allData_n20/' (8 replicates averaged, 20 points), doi "
           "10.1089/3dp.2023.0010; columns read as true stress in MPa (an assumption, see "
           "fea/data/README.md)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of the subcommand."""
    parser.add_argument("csv", nargs="+", type=Path, help="CSV file(s) with stretch, "
                        "true_stress_mpa; the label is the file stem")
    parser.add_argument("--max-stretch", type=positive_float, default=2.0,
                        help="fit points up to this stretch (default 2.0)")
    parser.add_argument("--stable-range", type=positive_float, nargs=2, default=(0.7, 2.0),
                        metavar=("LO", "HI"), help="stretch range that must stay stable")
    parser.add_argument("--regularization", type=finite_float, default=1e-3,
                        help="ridge weight on c20, c11, c02 (default 1e-3)")
    parser.add_argument("--bulk-modulus-mpa", type=positive_float, default=None,
                        help="bulk modulus (default 100 x fitted shear modulus)")
    parser.add_argument("--json", type=Path, default=None, help="write the fit records here")
    parser.add_argument("--plot", type=Path, default=None, help="write a PNG of fit vs data")


def run(args: argparse.Namespace) -> int:
    """Fit every CSV, print a summary, write the JSON and PNG if asked."""
    from fea.errors import FitDataError
    from fea.fit import fit_mooney_rivlin, fit_record, plot_fit, read_uniaxial_csv
    from studies.atomic import check_writable, output_set

    if args.json is not None:
        check_writable(args.json, flag="--json", suffixes=(".json",))
    if args.plot is not None:
        check_writable(args.plot, flag="--plot", suffixes=(".png",))
    records, plotted = {}, {}
    for path in args.csv:
        lam, sig = read_uniaxial_csv(path)
        try:
            res = fit_mooney_rivlin(lam, sig, max_stretch=args.max_stretch,
                                    bulk_modulus=args.bulk_modulus_mpa,
                                    stable_range=tuple(args.stable_range),
                                    regularization=args.regularization)
        except FitDataError as exc:  # the data's fault: say which file
            raise FitDataError(f"{path}: {exc}") from None
        label = path.stem
        records[label] = fit_record(res, lam, sig, source=f"{path.name}: {_SOURCE}")
        plotted[label] = (res, lam, sig)
        c = records[label]["constants_mpa"]
        print(f"{label}: c10={c['c10']:.6g} c01={c['c01']:.6g} c20={c['c20']:.6g} "
              f"c11={c['c11']:.6g} c02={c['c02']:.6g} K={c['bulk_modulus']:.6g} MPa; "
              f"mu0={records[label]['shear_modulus_mpa']:.4g} MPa; rmse={res.rmse_mpa:.3g} MPa "
              f"max rel err={res.max_rel_error:.3g} on {res.n_points} points in "
              f"[{res.stretch_range[0]:.3f}, {res.stretch_range[1]:.3f}]")
    with output_set() as outs:  # the JSON and the PNG together, or neither
        if args.json is not None:
            outs.file(args.json).write_text(json.dumps(records, indent=2) + "\n")
        if args.plot is not None:
            plot_fit(plotted, outs.file(args.plot))
    for path in (args.json, args.plot):
        if path is not None:
            print(f"wrote {path}")
    return 0
