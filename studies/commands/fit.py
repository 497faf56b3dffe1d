"""``spatwin fit``: choose and fit a model of any recorded channels by cross-validation."""

from __future__ import annotations

import argparse
import hashlib
from pathlib import Path

from studies.commands._args import positive_float, positive_int

NAME = "fit"
HELP = ("choose and fit a model (ARX, ESN, LSTM) of recorded channels by CV over whole trials, "
        "scored free-running after a warm-up")


def _names(text: str) -> list[str]:
    return [n.strip() for n in text.split(",") if n.strip()]


def _where(text: str) -> tuple[str, str]:
    column, sep, value = text.partition("=")
    if not sep or not column:
        raise argparse.ArgumentTypeError(f"expected COLUMN=VALUE, got {text!r}")
    return column.strip(), value.strip()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data", nargs="+", required=True,
                        help="CSV/Parquet files or glob patterns ('trials/*.csv')")
    parser.add_argument("--inputs", type=_names, required=True, help="input columns, u1,u2,u3")
    parser.add_argument("--outputs", type=_names, required=True, help="output columns, x_cm,y_cm")
    parser.add_argument("--time", help="time column (checked to increase within a trial)")
    parser.add_argument("--group", help="column splitting a file into trials")
    parser.add_argument("--where", type=_where, help="keep rows with COLUMN=VALUE (split=train)")
    parser.add_argument("--out", type=Path, required=True, help="the winning model, .npz")
    parser.add_argument("--warmup", type=int, default=10,
                        help="measured samples fed in before the scored free run (default 10)")
    parser.add_argument("--families", type=_names, default=["arx", "esn"],
                        help="model families to choose among (default arx,esn)")
    parser.add_argument("--budget", type=positive_float, default=600.0,
                        help="wall-clock budget of the ESN search, s (default 600)")
    parser.add_argument("--trials", type=positive_int, default=None,
                        help="at most this many ESN trials (default: as many as the budget)")
    parser.add_argument("--folds", type=positive_int, default=5,
                        help="CV folds over whole trials (default 5)")
    parser.add_argument("--workers", type=positive_int, default=1,
                        help="parallel trial processes sharing one optuna storage")
    parser.add_argument("--storage", help="optuna storage URL shared by the workers (default: a "
                                          "fresh SQLite file beside --out when --workers > 1; "
                                          "postgresql+psycopg://... for several machines)")
    parser.add_argument("--study-name", help="optuna study to create or resume in --storage "
                                             "(default: a fresh one per run)")
    parser.add_argument("--seed", type=int, default=0, help="seed of folds, sampler, reservoirs")


def data_digest(paths: list[Path]) -> str:
    """SHA-256 over the bytes of the data files, in order (hex, first 16 characters)."""
    h = hashlib.sha256()
    for path in paths:
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def selection_table(result) -> str:
    """The best model of each family and the winner, as a Markdown table."""
    lines = ["| family | CV RMSE (free run after warm-up) | models scored | pruned | best "
             "parameters |", "|---|---|---|---|---|"]
    for name, fam in result.families.items():
        mark = " **winner**" if name == result.winner else ""
        params = ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}"
                           for k, v in fam.params.items())
        lines.append(f"| {name}{mark} | {fam.cv_rmse:.4g} | {fam.n_trials} | {fam.n_pruned} | "
                     f"{params} |")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    import time

    from esn.io import save_model
    from esn.select import FAMILIES, select_model
    from studies.atomic import check_writable
    from studies.channels import ChannelDataError, expand_paths, read_trials

    check_writable(args.out, flag="--out", suffixes=(".npz",))
    if not args.verbose:
        import optuna

        optuna.logging.set_verbosity(optuna.logging.WARNING)  # one line per trial otherwise
    unknown = sorted(set(args.families) - set(FAMILIES))
    if unknown:
        raise ChannelDataError(f"--families: unknown {', '.join(unknown)}; choose among "
                               f"{', '.join(FAMILIES)}")
    if args.warmup < 0:
        raise ChannelDataError(f"--warmup must be >= 0, got {args.warmup}")
    paths = expand_paths(args.data)
    trials = read_trials(paths, inputs=args.inputs, outputs=args.outputs, time=args.time,
                         group=args.group, where=args.where)
    if len(trials) < max(2, args.folds):
        raise ChannelDataError(f"{len(trials)} trial(s) for {args.folds} CV folds over whole "
                               "trials; give more trials (--group splits a file) or fewer --folds")
    digest = data_digest(paths)
    storage = args.storage
    if storage is None and args.workers > 1:
        storage = f"sqlite:///{args.out.with_name(args.out.stem + '.optuna.db')}"
    study_name = args.study_name or f"fit-{digest}-{time.strftime('%Y%m%dT%H%M%S')}"
    result = select_model(
        [t.inputs for t in trials], [t.outputs for t in trials], families=args.families,
        warmup=args.warmup, n_folds=args.folds, cv_seed=args.seed, budget_s=args.budget,
        n_trials=args.trials, n_workers=args.workers, storage=storage, study_name=study_name,
        seed=args.seed,
    )
    info = {
        "inputs": args.inputs, "outputs": args.outputs, "time": args.time, "group": args.group,
        "where": list(args.where) if args.where else None, "warmup": args.warmup,
        "data": [str(p) for p in paths], "data_sha256": digest, "n_trials": len(trials),
        "seed": args.seed, "winner": result.winner, "elapsed_s": round(result.elapsed_s, 1),
        "budget_s": args.budget, "n_folds": args.folds, "storage": storage,
        "study_name": study_name,
        "families": {k: {"cv_rmse": f.cv_rmse, "params": f.params, "n_trials": f.n_trials,
                         "n_pruned": f.n_pruned} for k, f in result.families.items()},
    }
    save_model(result.model, args.out, info=info)
    print(f"{len(trials)} trials, {args.folds}-fold CV over whole trials, free run after a "
          f"{args.warmup}-sample warm-up; RMSE in the outputs' units "
          f"({', '.join(args.outputs)}); {result.elapsed_s:.0f} s of a {args.budget:.0f} s "
          "budget")
    print(selection_table(result))
    print(f"wrote the winner ({result.winner}) to {args.out}")
    return 0
