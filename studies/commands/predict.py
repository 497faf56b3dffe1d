"""``spatwin predict``: run a fitted model on new recordings, free after a warm-up."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "predict"
HELP = "predict recordings with a fitted model (spatwin fit), free-running after a warm-up"


def _names(text: str) -> list[str]:
    return [n.strip() for n in text.split(",") if n.strip()]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", type=Path, required=True, help=".npz from spatwin fit")
    parser.add_argument("--data", nargs="+", required=True,
                        help="CSV/Parquet files or glob patterns ('trials/*.csv')")
    parser.add_argument("--warmup", type=int, default=10,
                        help="measured samples fed in before the free run (default 10)")
    parser.add_argument("--out", type=Path, required=True, help="predictions .csv or .parquet")
    parser.add_argument("--inputs", type=_names, help="input columns (default: the model's)")
    parser.add_argument("--outputs", type=_names,
                        help="measured output columns (default: the model's, when present)")
    parser.add_argument("--time", help="time column (default: the model's)")
    parser.add_argument("--group", help="column splitting a file into trials")


def run(args: argparse.Namespace) -> int:
    from esn.io import load_model, model_info
    from studies.atomic import atomic_path, check_writable
    from studies.channel_models import predict_trials, prediction_table, score_trials
    from studies.channels import ChannelDataError, read_trials

    check_writable(args.out, flag="--out", suffixes=(".csv", ".parquet"))
    info = model_info(args.model)
    inputs = args.inputs or info.get("inputs")
    if not inputs:
        raise ChannelDataError(f"{args.model} does not say its input columns; give --inputs")
    outputs = args.outputs or info.get("outputs")
    time = args.time or info.get("time")
    model = load_model(args.model)
    read = dict(inputs=inputs, time=time, group=args.group)
    try:
        trials = read_trials(args.data, outputs=outputs, **read)
    except ChannelDataError as exc:
        if args.outputs or not outputs or "no output column" not in str(exc):
            raise
        trials = read_trials(args.data, outputs=None, **read)  # new data, nothing measured
    have_outputs = trials[0].outputs is not None
    outputs = outputs or [f"y{k}" for k in range(model.n_outputs_)]
    preds = predict_trials(model, trials, warmup=args.warmup)
    table = prediction_table(trials, preds, inputs=inputs, outputs=outputs, time=time,
                             warmup=args.warmup)
    with atomic_path(args.out) as tmp:
        if args.out.suffix.lower() == ".parquet":
            table.to_parquet(tmp, index=False)
        else:
            table.to_csv(tmp, index=False)
    print(f"wrote {len(table)} predicted samples of {len(trials)} trial(s) to {args.out}")
    if have_outputs:
        scores = score_trials(trials, preds, outputs, warmup=args.warmup)
        print(f"free-run RMSE after a {args.warmup}-sample warm-up (units of the outputs):")
        print(scores.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    return 0
