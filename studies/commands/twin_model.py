"""``spatwin twin-model``: fit the hold-aware hybrid the live twin runs, and save it.

The model is :class:`twin.settling.SettlingHybrid`: the FEA response curves read at the
command and at two play-operator (hysteresis) pressures, beside an ESN's features, mapped by
one ridge readout to the tip the actuator heads for, which two first-order stages (settling
and creep) follow over each step's hold. It is fitted on tidy recordings (``--data``: their
``split=train`` rows with ``--split train``); the holds are the table's ``hold_s`` column, else
the time to the next step. ``--curves`` is the FEA curves table of the actuator (default: the
one a bench dataset names, else the shipped ``studies/data/bench_curves.parquet``). The folder
it writes is what ``spatwin twin --model FOLDER`` loads::

    spatwin twin-model --data studies/data/bench.parquet --split train --out models/settling
    spatwin twin --theta 60 --model models/settling --train studies/data/bench.parquet \\
        --replay run.parquet
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from studies.commands._args import finite_float, positive_int

NAME = "twin-model"
HELP = ("fit the twin's hold-aware hybrid (FEA prior + ESN, lagged over each hold) on "
        "recordings and save it for `spatwin twin --model`")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of the subcommand."""
    parser.add_argument("--data", type=Path, required=True,
                        help="recordings: tidy dataset (.parquet or .csv)")
    parser.add_argument("--out", type=Path, required=True,
                        help="model folder to write (replaced whole)")
    parser.add_argument("--split", default=None, metavar="NAME",
                        help="use only the rows whose split column is NAME (e.g. train)")
    parser.add_argument("--curves", type=Path, default=None,
                        help="FEA curves table of the actuator (default: the one the dataset "
                             "names, else studies/data/bench_curves.parquet)")
    parser.add_argument("--n-reservoir", type=positive_int, default=300,
                        help="reservoir size of the ESN (default 300)")
    parser.add_argument("--ridge", type=finite_float, default=0.1,
                        help="ridge penalty of the readout (default 0.1)")
    parser.add_argument("--seed", type=int, default=42, help="reservoir seed (default 42)")


def run(args: argparse.Namespace) -> int:
    """Fit the model, write the folder (with ``fit.json``: data, hash, settings), print a line."""
    import hashlib

    from fea.surface import AngleInterpolatedCurves
    from studies.atomic import check_writable, output_set
    from studies.bench_faults import with_holds
    from studies.commands._recordings import curves_path, rows_of_split
    from studies.hybrid_prior import with_holds as holds_from_times
    from studies.schema import read_dataset
    from studies.scoring import sequences_of
    from studies.shipped import read_curves_table
    from twin.settling import SettlingHybrid, default_learner

    check_writable(args.out, flag="--out", folder=True)
    df, meta = read_dataset(args.data)
    df = rows_of_split(df, args.split, args.data)
    curves_file = curves_path(args.curves, meta, args.data)
    X, Y, T, _ = sequences_of(df)
    X = with_holds(df, X) if "hold_s" in df.columns else holds_from_times(X, T)
    learner = default_learner(args.n_reservoir, ridge=args.ridge, seed=args.seed)
    prior = AngleInterpolatedCurves(read_curves_table(curves_file))
    model = SettlingHybrid(learner, prior=prior).fit(X, Y)
    synthetic = bool(meta.get("synthetic", False))
    record = {"data_file": str(args.data), "split": args.split,
              "data_sha256": hashlib.sha256(args.data.read_bytes()).hexdigest(),
              "data_synthetic": synthetic, "curves_file": str(curves_file),
              "n_sequences": len(X), "n_reservoir": args.n_reservoir, "ridge": args.ridge,
              "seed": args.seed}
    with output_set() as outs:
        folder = model.save(outs.folder(args.out))
        (folder / "fit.json").write_text(json.dumps(record, indent=2) + "\n")
    print(f"fitted a SettlingHybrid on {len(X)} sequences at "
          f"{', '.join(f'{t:g}' for t in sorted(df['theta_deg'].unique()))} deg"
          f"{' (SYNTHETIC data)' if synthetic else ''}; wrote {args.out}")
    return 0
