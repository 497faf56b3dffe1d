"""``spatwin tune``: optuna search of the ESN hyperparameters on a dataset, resumable."""

from __future__ import annotations

import argparse
from pathlib import Path

from studies.commands._args import finite_float, positive_int

NAME = "tune"
HELP = ("tune ESN hyperparameters (optuna, k-fold CV by sequence, per axis, SPA-study "
        "rounds); the study lives in --storage and resumes")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data", type=Path, required=True,
                        help="dataset (.parquet or .csv, the tidy schema)")
    parser.add_argument("--split", default="train",
                        help="rows of this 'split' value are used if the column exists "
                             "(default train; 'all' uses every row)")
    parser.add_argument("--storage", default="sqlite:///esn-tuning.sqlite3",
                        help="optuna RDB URL shared by all workers (default SQLite file); "
                             "'memory' for none")
    parser.add_argument("--study-name", default="esn", help="per axis: NAME-axisK")
    parser.add_argument("--trials", type=positive_int, default=20,
                        help="optimiser trials per round")
    parser.add_argument("--rounds", type=positive_int, default=5, help="most rounds")
    parser.add_argument("--min-improvement", type=finite_float, default=0.01,
                        help="stop when a round improves by less than this fraction")
    parser.add_argument("--folds", type=positive_int, default=5, help="k-fold CV by sequence")
    parser.add_argument("--sampler", choices=("tpe", "gp"), default="tpe")
    parser.add_argument("--metric", choices=("rmse", "nrmse"), default="rmse")
    parser.add_argument("--size-range", type=positive_int, nargs=2, default=(10, 2500),
                        metavar=("LO", "HI"), help="reservoir sizes searched (log scale)")
    parser.add_argument("--joint", action="store_true",
                        help="one model for x, y, z instead of one per axis")
    parser.add_argument("--seed", type=int, default=0, help="sampler and fold seed")
    parser.add_argument("--out", type=Path, default=None,
                        help="save the refitted best model here (.npz)")
    parser.add_argument("--no-progress", action="store_true")


def run(args: argparse.Namespace) -> int:
    from esn import SearchSpace, save_model, tune
    from studies.atomic import check_writable
    from studies.generalisation import POSITION, sequences_of
    from studies.schema import read_dataset

    if args.out is not None:
        check_writable(args.out, flag="--out", suffixes=(".npz",))
    if args.storage.startswith("sqlite:///"):
        check_writable(args.storage.removeprefix("sqlite:///"), flag="--storage")
    df, _ = read_dataset(args.data)
    if args.split != "all" and "split" in df.columns:
        df = df[df["split"] == args.split]
        if df.empty:
            raise ValueError(f"{args.data}: no rows with split == {args.split!r}")
    X, Y, _, _ = sequences_of(df, POSITION)
    res = tune(
        X, Y, space=SearchSpace(n_reservoir=tuple(args.size_range)), per_axis=not args.joint,
        n_trials_per_round=args.trials, max_rounds=args.rounds,
        min_improvement=args.min_improvement, n_folds=args.folds, cv_seed=args.seed,
        metric=args.metric, sampler=args.sampler, seed=args.seed,
        storage=None if args.storage == "memory" else args.storage,
        study_name=args.study_name, progress=not args.no_progress,
    )
    unit = " mm" if args.metric == "rmse" else ""
    print(f"{len(X)} sequences, {sum(len(x) for x in X)} steps from {args.data}")
    for name, start, best, params in zip(res.study_names, res.start_value, res.best_value,
                                         res.best_params, strict=True):
        shown = ", ".join(f"{k}={v:.4g}" for k, v in params.items())
        print(f"{name}: CV {args.metric} {start:.4g} -> {best:.4g}{unit}; {shown}")
    if args.out is not None:
        save_model(res.model, args.out)
        print(f"model: {args.out}")
    return 0
