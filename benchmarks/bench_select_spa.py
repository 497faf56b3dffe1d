"""The model selector on the shipped virtual-bench data against the study's ESNs.

Inputs ``[pressure_mpa, theta_rad]``, outputs tip ``x, y, z`` (mm), the shipped bench's train
split (36 sequences of 4 printed angles; SYNTHETIC data from the project's own FEA-based
virtual bench). :func:`esn.select_model` searches ESNs (families ``esn``: the sequences start
at rest, as the study scores them, so there is no warm-up and no ARX) by 4-fold CV over the
train sequences. The winner and the study's saved ESNs (``--study-models``, the ``models``
folder of ``spatwin study generalisation --quick --out DIR``) are then scored the same way:
free run from rest on the 16 test sequences, against the bench's noisy camera recording
(``bench``) and its noise-free truth (``bench-truth``).

    .venv/bin/spatwin study generalisation --quick --out /tmp/gen
    .venv/bin/python benchmarks/bench_select_spa.py --study-models /tmp/gen/models

Prints a Markdown section for benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import datetime
import logging
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from esn import SelectionSpace, load_model, rmse, select_model
from studies.scoring import sequences_of
from studies.shipped import bench_dataset_path

TRUTH = ["x_true_mm", "y_true_mm", "z_true_mm"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--study-models", type=Path, required=True)
    ap.add_argument("--budget-s", type=float, default=300.0)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s",
                        stream=sys.stderr)
    df = pd.read_parquet(bench_dataset_path())
    train, test = df[df["split"] == "train"], df[df["split"] == "test"]
    X, Y, _, _ = sequences_of(train)
    X_test, Y_test, _, _ = sequences_of(test)
    _, Y_truth, _, _ = sequences_of(test, TRUTH)

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        sel = select_model(X, Y, families=("esn",), warmup=0, n_folds=4,
                           budget_s=args.budget_s, n_workers=args.workers,
                           storage=f"sqlite:///{Path(tmp) / 'select.db'}",
                           space=SelectionSpace(n_reservoir=(20, 1000)))
        select_s = time.perf_counter() - t0
    models = {"selector winner (joint ESN)": sel.model}
    for name in ("ESN-fixed", "ESN-tuned"):
        path = args.study_models / f"{name}.npz"
        if path.is_file():
            models[f"study {name}"] = load_model(path)

    print(f"## Model selector on the shipped bench data ({datetime.date.today()})\n")
    print(f"Command: `.venv/bin/python benchmarks/bench_select_spa.py --study-models "
          f"{args.study_models}` (budget {args.budget_s:.0f} s, {args.workers} workers); "
          "machine SHARED with other jobs. Data: studies/data/bench.parquet (SYNTHETIC virtual "
          f"bench), {len(X)} train / {len(X_test)} test sequences; free run from rest; RMSE "
          "(mm) x / y / z on the test split.\n")
    print("| model | bench recording (synthetic, noisy) | bench-truth |")
    print("|---|---|---|")
    for name, model in models.items():
        pred = model.predict(X_test)
        e, t = rmse(Y_test, pred), rmse(Y_truth, pred)
        print(f"| {name} | {' / '.join(f'{v:.3f}' for v in e)} | "
              f"{' / '.join(f'{v:.3f}' for v in t)} |")
    fam = sel.families["esn"]
    shown = {k: (float(f"{v:.4g}") if isinstance(v, float) else v) for k, v in fam.params.items()}
    print(f"\nSelector: {select_s:.0f} s, {fam.n_trials} trials ({fam.n_pruned} pruned), 4-fold "
          f"CV RMSE {fam.cv_rmse:.3f} mm (mean of x, y, z); `{shown}`.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
