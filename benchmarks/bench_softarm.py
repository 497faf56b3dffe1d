"""Real recordings: ARX anchor, windowed linear, best ESN and the selector's winner on a soft arm.

Reads the 13 trials of a pneumatic soft arm (Bruder et al., IEEE T-RO 37, 2021; 3 chamber
pressures u1..u3 -> end-effector x_cm, y_cm at 12 Hz) from ``../shared/ref/real-softarm/``.
That is third-party reference data: it is read from there and never copied into the project;
without it the benchmark says so and exits.

Protocol (the deployment metric): every model runs free after a warm-up on the first 10
measured outputs of a trial and is scored (RMSE, cm, mean of x and y) on the rest.

1. :func:`esn.select_model` picks the ARX lags and the ESN hyperparameters by 5-fold CV over
   the trials, within ``--budget-s`` of ESN search on ``--workers`` processes.
2. Every model is then scored side by side by leave-one-trial-out CV (13 folds, refitted per
   fold with its hyperparameters fixed). The hyperparameters were chosen on the same 13
   trials (ARX lags and ESN alike), so the leave-one-out numbers of the selected models are
   slightly optimistic. ``--holdout 5,9,13`` adds a check that selects on the other trials
   only and scores on the listed ones. (The trials come in groups by the chambers driven:
   1 all three, 2-5 u1+u2, 6-9 u1+u3, 10-13 u2+u3; holding out a whole group, e.g. 10-13,
   asks for an extrapolation to an unseen chamber pair.)

    .venv/bin/python benchmarks/bench_softarm.py --holdout 5,9,13  # 600 s budget, 2 workers
    .venv/bin/python benchmarks/bench_softarm.py --quick          # 120 s budget, N <= 300

Prints a Markdown report (a section of benchmarks/RESULTS.md).
"""

from __future__ import annotations

import argparse
import datetime
import logging
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from esn import (
    ARX,
    ESN,
    SelectionSpace,
    Standardized,
    WindowedLinear,
    cross_validate,
    rmse,
    select_model,
)
from esn.warmstart import after_warmup, warmup_of

DATA = Path(__file__).resolve().parents[2] / "shared" / "ref" / "real-softarm"
INPUTS, OUTPUTS = ["u1", "u2", "u3"], ["x_cm", "y_cm"]
WARMUP = 10


def load_trials(folder: Path) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Inputs (T, 3) and outputs (T, 2) cm of each ``trial*.csv``, in file order."""
    X, Y = [], []
    for path in sorted(folder.glob("trial*.csv")):
        frame = pd.read_csv(path)
        X.append(frame[INPUTS].to_numpy(float))
        Y.append(frame[OUTPUTS].to_numpy(float))
    return X, Y


def holdout_rmse(model, X, Y, train, test) -> float:
    """Mean over x, y of the free-run RMSE (cm) on the ``test`` trials after fitting ``train``."""
    fitted = model.fit([X[i] for i in train], [Y[i] for i in train])
    y_test = [Y[i] for i in test]
    pred = fitted.predict([X[i] for i in test], warmup=warmup_of(y_test, WARMUP))
    return float(np.mean(rmse(after_warmup(y_test, WARMUP), after_warmup(pred, WARMUP))))


def esn_of(params: dict) -> Standardized:
    return Standardized(ESN(**params))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--budget-s", type=float, default=600.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--quick", action="store_true",
                    help="120 s budget and reservoirs of at most 300 units")
    ap.add_argument("--holdout", type=lambda v: [int(k) for k in v.split(",")], default=None,
                    help="trial numbers (1-based, e.g. 5,9,13) to hold out of a second "
                         "selection and score it on")
    ap.add_argument("--data", type=Path, default=DATA)
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s",
                        stream=sys.stderr)
    if not sorted(args.data.glob("trial*.csv")):
        print(f"skipped: no trial*.csv in {args.data} (the soft-arm reference recordings are "
              "not part of the project; see the module docstring)")
        return 0
    X, Y = load_trials(args.data)
    budget = 120.0 if args.quick else args.budget_s
    space = SelectionSpace(n_reservoir=(50, 300)) if args.quick else SelectionSpace()

    with tempfile.TemporaryDirectory() as tmp:
        storage = f"sqlite:///{Path(tmp) / 'select.db'}"
        t0 = time.perf_counter()
        sel = select_model(X, Y, warmup=WARMUP, n_folds=5, budget_s=budget,
                           n_workers=args.workers, storage=storage, space=space)
        select_s = time.perf_counter() - t0
        held = None
        if args.holdout:
            test = [k - 1 for k in args.holdout]
            train = [i for i in range(len(X)) if i not in test]
            sub = select_model([X[i] for i in train], [Y[i] for i in train], warmup=WARMUP,
                               n_folds=5, budget_s=budget, n_workers=args.workers,
                               storage=storage, study_name="holdout", space=space)
            a = sub.families["arx"].params
            held = {
                "ARX": holdout_rmse(ARX(**a), X, Y, train, test),
                "ESN": holdout_rmse(esn_of(sub.families["esn"].params), X, Y, train, test),
                "arx_lags": (a["na"], a["nb"]),
            }

    arx = sel.families["arx"].params
    esn = sel.families["esn"].params
    rows = {
        f"ARX anchor (lags by CV: na={arx['na']}, nb={arx['nb']})": ARX(**arx),
        "ARX na=8, nb=8 (the issue's delay model)": ARX(na=8, nb=8),
        "WindowedLinear(window=20)": WindowedLinear(window=20),
        "best ESN (selector)": esn_of(esn),
    }
    scores, times = {}, {}
    for name, model in rows.items():
        t = time.perf_counter()
        cv = cross_validate(model, X, Y, n_folds=len(X), seed=0, warmup=WARMUP)
        scores[name], times[name] = cv.rmse.mean(axis=0), time.perf_counter() - t
        logging.info("%s: LOO RMSE %s cm in %.1f s", name, scores[name].round(4), times[name])
    anchor = next(iter(rows))
    winner = anchor if sel.winner == "arx" else "best ESN (selector)"

    ref = scores[anchor].mean()
    print(f"## Real soft arm: ARX anchor vs ESN selection ({datetime.date.today()})\n")
    flags = (" --quick" if args.quick else "") + (
        f" --holdout {','.join(map(str, args.holdout))}" if args.holdout else "")
    print(f"Command: `.venv/bin/python benchmarks/bench_softarm.py{flags}` (budget "
          f"{budget:.0f} s, {args.workers} workers); {platform.node()}, "
          f"{platform.processor() or platform.machine()}; "
          "machine SHARED with other jobs (timings under load).\n")
    print(f"Data: {len(X)} trials x {len(X[0])} samples from {args.data} (read, not copied). "
          f"Free run after a {WARMUP}-sample warm-up; leave-one-trial-out CV, RMSE in cm "
          "(mean of x and y).\n")
    print("| model | RMSE x | RMSE y | mean | vs ARX anchor | CV time (s) |")
    print("|---|---|---|---|---|---|")
    for name in rows:
        s = scores[name]
        tag = " **(winner)**" if name == winner else ""
        print(f"| {name}{tag} | {s[0]:.4f} | {s[1]:.4f} | {s.mean():.4f} | "
              f"{100 * (s.mean() / ref - 1):+.1f} % | {times[name]:.1f} |")
    fam = sel.families
    print(f"\nSelector: {select_s:.0f} s wall (budget {budget:.0f} s for the ESN search), "
          f"{fam['esn'].n_trials} ESN trials ({fam['esn'].n_pruned} pruned), "
          f"{fam['arx'].n_trials} ARX lag pairs; 5-fold CV: ARX {fam['arx'].cv_rmse:.4f}, "
          f"ESN {fam['esn'].cv_rmse:.4f} cm; winner **{sel.winner}**.")
    shown = {k: (float(f"{v:.4g}") if isinstance(v, float) else v) for k, v in esn.items()}
    print(f"Best ESN (on standardised inputs/outputs): `{shown}`.")
    best_esn = scores["best ESN (selector)"].mean()
    win = scores[winner].mean()
    print(f"\nAcceptance: winner {100 * (1 - win / ref):.1f} % lower RMSE than the ARX anchor "
          f"(target >= 25 %): {'MET' if win <= 0.75 * ref else 'NOT MET'}; best ESN "
          f"{100 * (1 - best_esn / ref):.1f} % lower (target >= 15 %): "
          f"{'MET' if best_esn <= 0.85 * ref else 'NOT MET'}; selection within the budget: "
          f"{'MET' if select_s <= budget * 1.1 else f'NOT MET ({select_s:.0f} s)'}.")
    if held is not None:
        print(f"\nHold-out check (a second selection, 5-fold CV on the other trials, scored on "
              f"trials {args.holdout}): ARX (lags {held['arx_lags']}) {held['ARX']:.4f} cm, "
              f"best ESN {held['ESN']:.4f} cm ({100 * (held['ESN'] / held['ARX'] - 1):+.1f} % "
              "vs ARX).")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
