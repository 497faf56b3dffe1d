"""``spatwin sequences``: write a seeded table of irregular pressure-step sequences."""

from __future__ import annotations

import argparse
from pathlib import Path

from studies.commands._args import positive_float, positive_int

NAME = "sequences"
HELP = "write seeded irregular pressure-step sequences (default 52 sequences, 1128 steps)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, required=True, help="output .parquet or .csv")
    parser.add_argument("--n-sequences", type=positive_int, default=52)
    parser.add_argument("--n-steps", type=positive_int, default=1128, help="steps in all")
    parser.add_argument("--p-min", type=positive_float, default=0.1, help="lowest pressure, MPa")
    parser.add_argument("--p-max", type=positive_float, default=0.6,
                        help="highest pressure, MPa")
    parser.add_argument("--p-step", type=positive_float, default=0.05, help="pressure grid, MPa")
    parser.add_argument("--hold", type=positive_float, nargs=2, default=(1.0, 12.0),
                        metavar=("MIN_S", "MAX_S"), help="hold-time range, s (log-uniform)")
    parser.add_argument("--seed", type=int, default=0)


def run(args: argparse.Namespace) -> int:
    from studies.atomic import check_writable
    from studies.sequences import generate_sequences, write_sequences

    check_writable(args.out, flag="--out", suffixes=(".parquet", ".csv"))
    options = dict(n_sequences=args.n_sequences, n_steps=args.n_steps, p_min_mpa=args.p_min,
                   p_max_mpa=args.p_max, p_step_mpa=args.p_step,
                   hold_range_s=tuple(args.hold), seed=args.seed)
    seqs = generate_sequences(**options)
    write_sequences(seqs, args.out, {"generator": "studies.sequences.generate_sequences",
                                     "options": options, "seed": args.seed})
    print(f"wrote {len(seqs)} steps in {seqs['sequence_id'].nunique()} sequences to {args.out}")
    return 0
