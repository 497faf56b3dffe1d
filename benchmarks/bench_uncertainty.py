"""Coverage of the ensembles' 90 % intervals on bench truth at the unseen angles, per profile.

The shipped virtual bench (SYNTHETIC recordings, 4 printed angles, 36 train / 16 test
sequences), profile ``default`` and ``hard``. Every model family is wrapped in an
:class:`esn.Ensemble` of ``--members`` members over reservoir seeds and bootstrap resamples
of the training sequences, exactly as the study's ``ensemble`` option does
(:func:`studies.surrogates.train_entry`; interval calibrated by 5-fold CV by sequence on the
training recordings, the camera noise of the data's metadata removed). It then predicts the 16
test pressure sequences at the 19 angles never printed (40..140 every 5, not 60 or 120) and is
scored against the bench's noise-free truth there: the share of points inside the interval
per axis (the acceptance asks 85-95 %), the mean width, and the mean's RMSE.

Budgets are the quick study's (``studies/configs/quick.toml``). The LSTM (protocol A-free,
64 units, 30 epochs) is wrapped directly by :class:`esn.Ensemble` (the study's ``lstm``
entries take no ensemble) with ``--lstm-members`` members.

    .venv/bin/python benchmarks/bench_uncertainty.py --profiles default hard

``--rest-zero estimate|oracle`` (issue 17's experiment) subtracts the tracker zero error
estimated from the training recordings (:func:`studies.calibration.rest_zero_offset`), or the
bench's own camera bias at rest, from the training recordings of every model before training
(``bench_hybrid.rest_zero``); without it the numbers are the ones of before.

Prints a Markdown section for benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import datetime
import logging
import sys
import time

import numpy as np
from bench_hybrid import REST_ZERO, rest_zero

from studies.bench_params import PRINTED_THETAS_DEG
from studies.generalisation import THETAS_DEG, GeneralisationConfig
from studies.scoring import AXES, sequences_of
from studies.study_sources import bench_truth_data, load_experiment
from studies.surrogates import INTERVAL_LEVEL, ModelEntry, resolve_entry, train_entry

UNSEEN = tuple(t for t in THETAS_DEG if t not in PRINTED_THETAS_DEG)


def entries(members: int, calibrated: bool) -> list[ModelEntry]:
    """The study's model kinds at the quick budgets, each as an ensemble."""
    ens = {"members": members, "bootstrap": True}
    out = [
        ModelEntry("ESN-fixed", "esn", (("sizes", (100, 300)), ("n_folds", 3)), ens),
        ModelEntry("ESN-table1", "esn-table1", (), ens),
        ModelEntry("Linear-window", "windowed-linear", (("window", 20),), ens),
        ModelEntry("ARX", "arx", (("lags", (1, 2, 3, 4, 6, 8)), ("n_folds", 3)), ens),
        ModelEntry("Hybrid-nominal", "hybrid", (("prior", "nominal"), ("n_folds", 3)), ens),
    ]
    if calibrated:
        out.append(ModelEntry("Hybrid-calibrated", "hybrid",
                              (("prior", "calibrated"), ("n_folds", 3)), ens))
    return out


def lstm_ensemble(members: int, noise_mm: float, seed: int):
    from esn import Ensemble
    from esn.lstm import LSTMRegressor

    net = LSTMRegressor(protocol="A-free", hidden_sizes=(64,), epochs=30, batch_size=64,
                        learning_rate=3e-3, validation_fraction=0.2, seed=seed)
    return Ensemble(net, members=members, level=INTERVAL_LEVEL, n_folds=5, noise_sd=noise_mm,
                    seed=seed)


def coverage_rows(name: str, profile: str, Yt, P, lo, hi, train_s: float) -> list[dict]:
    y, p, lo, hi = (np.concatenate(a) for a in (Yt, P, lo, hi))
    inside = (lo <= y) & (y <= hi)
    return [{"profile": profile, "model": name, "axis": a, "coverage": inside[:, i].mean(),
             "width_mm": (hi - lo)[:, i].mean(), "rmse_mm": np.sqrt(((p - y)[:, i] ** 2).mean()),
             "train_s": train_s} for i, a in enumerate(AXES)]


def run_profile(profile: str, args) -> list[dict]:
    cfg = GeneralisationConfig(bench_profile=profile, progress=False)
    exp, meta = load_experiment(cfg)
    train, test = exp[exp["split"] == "train"], exp[exp["split"] == "test"]
    train, _ = rest_zero(args.rest_zero, train, meta)
    X, Y, T, _ = sequences_of(train)
    truth = bench_truth_data(meta, test, UNSEEN)
    Xt, Yt, Tt, _ = sequences_of(truth)
    rows = []
    for e in [] if args.lstm_only else entries(args.members, args.calibrated):
        e = resolve_entry(e, meta)
        t0 = time.perf_counter()
        (s,) = train_entry(e, X, Y, T, seed=args.seed)
        dt = time.perf_counter() - t0
        P, lo, hi = s.predict_interval(Xt, Tt, Yt)
        rows += coverage_rows(e.name, profile, Yt, P, lo, hi, dt)
        logging.info("%s %s: %s", profile, e.name, [f"{r['coverage']:.3f}" for r in rows[-3:]])
    if args.lstm_members:
        noise = float(meta.get("bench_params", {}).get("noise_mm", 0.0))
        t0 = time.perf_counter()
        ens = lstm_ensemble(args.lstm_members, noise, args.seed).fit(
            X, Y, times=T, groups=[x[0, 1] for x in X])
        dt = time.perf_counter() - t0
        P, lo, hi = ens.predict_interval(Xt, times=Tt)
        rows += coverage_rows("LSTM-A-free", profile, Yt, P, lo, hi, dt)
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--profiles", nargs="+", default=["default", "hard"])
    ap.add_argument("--members", type=int, default=8)
    ap.add_argument("--lstm-members", type=int, default=4)
    ap.add_argument("--calibrated", action="store_true",
                    help="also the hybrid on the calibrated prior (studies.calibration)")
    ap.add_argument("--lstm-only", action="store_true", help="only the LSTM ensemble")
    ap.add_argument("--seed", type=int, default=42)
    ap.add_argument("--rest-zero", choices=REST_ZERO, default=None,
                    help="subtract a rest-zero offset from the training recordings of every "
                         "model (bench_hybrid.rest_zero)")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s",
                        stream=sys.stderr)
    start = datetime.datetime.now(datetime.UTC)
    rows = [r for p in args.profiles for r in run_profile(p, args)]
    print("## Ensemble intervals: coverage of bench truth at the 19 unseen angles (issue 17)\n")
    print(f"{start:%Y-%m-%d %H:%M} UTC, `{' '.join(['python'] + sys.argv)}`; "
          f"{args.members} members (LSTM {args.lstm_members}), level {INTERVAL_LEVEL:g}.\n")
    print("| profile | model | coverage x / y / z | width x / y / z (mm) | RMSE x / y / z (mm) "
          "| train (s) |")
    print("|---|---|---|---|---|---|")
    for i in range(0, len(rows), 3):
        r = rows[i:i + 3]
        print(f"| {r[0]['profile']} | {r[0]['model']} | "
              + " / ".join(f"{x['coverage']:.3f}" for x in r) + " | "
              + " / ".join(f"{x['width_mm']:.2f}" for x in r) + " | "
              + " / ".join(f"{x['rmse_mm']:.3f}" for x in r) + f" | {r[0]['train_s']:.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
