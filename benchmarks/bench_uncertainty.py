"""Coverage of the ensembles' 90 % intervals on bench truth at the unseen angles, per profile.

The shipped virtual bench (SYNTHETIC recordings, 4 printed angles, 36 train / 16 test
sequences), profile ``default`` and ``hard``. Every model family is wrapped in an
:class:`esn.Ensemble` of ``--members`` members over reservoir seeds and bootstrap resamples
of the training sequences, exactly as the study's ``ensemble`` option does
(:func:`studies.surrogates.train_entry`; interval calibrated on the training recordings by
the larger conformal factor of a 5-fold CV by sequence and of leaving out each interior
printed angle (60, 120 deg), per axis, the camera noise of the data's metadata removed;
:mod:`esn.conformal`). It then predicts the 16 test pressure sequences at the 19 angles never
printed (40..140 every 5, not 60 or 120) and is scored against the bench's noise-free truth
there: the share of points inside the interval per axis (the acceptance asks 85-95 %), the
mean width, and the mean's RMSE. Beside the kept interval, the same ensemble's interval with
each scheme's factor alone (k-fold by sequence, interior angles) is scored too: the
calibration's ``schemes`` hold both factors, and ``s + s0`` at a test point is the kept
half-width over the kept factor.

Budgets are the quick study's (``studies/configs/quick.toml``). The LSTM (protocol A-free,
64 units, 30 epochs) is wrapped directly by :class:`esn.Ensemble` (the study's ``lstm``
entries take no ensemble) with ``--lstm-members`` members.

    .venv/bin/python benchmarks/bench_uncertainty.py --profiles default hard

``--rest-zero estimate|oracle`` (issue 17's experiment) subtracts the tracker zero error
estimated from the training recordings (:func:`studies.calibration.rest_zero_offset`), or the
bench's own camera bias at rest, from the training recordings of every model before training
(``bench_hybrid.rest_zero``); ``--rest-zero tested`` subtracts the estimate only on the axes
where it is significant against the spread of the per-angle offsets
(:func:`studies.calibration.significant_rest_zero`: on the default bench nothing, on the hard
one x and z). Without it the training recordings are used as they are.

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

from esn.conformal import SCHEMES
from studies.bench_params import PRINTED_THETAS_DEG
from studies.calibration import rest_zeroed, significant_rest_zero
from studies.generalisation import THETAS_DEG, GeneralisationConfig
from studies.scoring import AXES, sequences_of
from studies.shipped import bench_curves
from studies.study_sources import bench_truth_data, load_experiment
from studies.surrogates import INTERVAL_LEVEL, ModelEntry, resolve_entry, train_entry

UNSEEN = tuple(t for t in THETAS_DEG if t not in PRINTED_THETAS_DEG)
#: The study's calibration of an ensemble on the bench's four printed angles.
KEPT = "k-fold+interior"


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
        out.append(ModelEntry("Hybrid-dynamic", "hybrid", (("prior", "dynamic"),
                                                           ("mode", "residual"),
                                                           ("n_folds", 3)), ens))
    return out


def lstm_ensemble(members: int, noise_mm: float, seed: int):
    from esn import Ensemble
    from esn.lstm import LSTMRegressor

    net = LSTMRegressor(protocol="A-free", hidden_sizes=(64,), epochs=30, batch_size=64,
                        learning_rate=3e-3, validation_fraction=0.2, seed=seed)
    return Ensemble(net, members=members, level=INTERVAL_LEVEL, calibration=KEPT, n_folds=5,
                    noise_sd=noise_mm, seed=seed)


def coverage_rows(name: str, profile: str, ens, Yt, P, lo, hi, train_s: float) -> list[dict]:
    """Per axis: the kept interval's coverage and mean width, the mean's RMSE, the coverage of
    the same ensemble's interval with each scheme's factor alone, and (with both schemes) the
    interior over the k-fold factor of the normalised and of the absolute score."""
    y, p, lo, hi = (np.concatenate(a) for a in (Yt, P, lo, hi))
    half, err = (hi - lo) / 2.0, np.abs(y - p)
    schemes = ens.calibration_["schemes"]
    by_scheme = {k: err <= half * np.asarray(v["scale"]) / ens.scale_
                 for k, v in schemes.items()}
    ratio = {}
    if {"k-fold", "interior"} <= set(schemes):
        ratio = {f"ratio {key}": np.asarray(schemes["interior"][key])
                 / np.asarray(schemes["k-fold"][key]) for key in ("scale", "absolute_scale")}
    return [{"profile": profile, "model": name, "axis": a, "coverage": (err <= half)[:, i].mean(),
             "width_mm": 2.0 * half[:, i].mean(), "rmse_mm": np.sqrt((err[:, i] ** 2).mean()),
             "train_s": train_s, **{f"coverage {k}": v[:, i].mean() for k, v in by_scheme.items()},
             **{k: v[i] for k, v in ratio.items()}}
            for i, a in enumerate(AXES)]


def zeroed(kind: str | None, train, meta: dict):
    """``train`` with the rest-zero offset of ``kind`` subtracted, and the offset (3,) mm:
    ``"tested"`` the significant axes of the estimate, else :func:`bench_hybrid.rest_zero`."""
    if kind != "tested":
        return rest_zero(kind, train, meta)
    rz = significant_rest_zero(train, bench_curves(meta, meta["path"]))  # logs its test
    return rest_zeroed(train, rz.offset_mm), rz.offset_mm


def run_profile(profile: str, args) -> list[dict]:
    cfg = GeneralisationConfig(bench_profile=profile, progress=False)
    exp, meta = load_experiment(cfg)
    train, test = exp[exp["split"] == "train"], exp[exp["split"] == "test"]
    train, zero = zeroed(args.rest_zero, train, meta)
    X, Y, T, _ = sequences_of(train)
    truth = bench_truth_data(meta, test, UNSEEN)
    Xt, Yt, Tt, _ = sequences_of(truth)
    rows = []
    for e in [] if args.lstm_only else entries(args.members, args.calibrated):
        if args.models and e.name not in args.models:
            continue
        e = resolve_entry(e, meta)
        t0 = time.perf_counter()
        (s,) = train_entry(e, X, Y, T, seed=args.seed)
        dt = time.perf_counter() - t0
        P, lo, hi = s.predict_interval(Xt, Tt, Yt)
        rows += coverage_rows(e.name, profile, s.model, Yt, P, lo, hi, dt)
        logging.info("%s %s: %s", profile, e.name, [f"{r['coverage']:.3f}" for r in rows[-3:]])
    if args.lstm_members:
        noise = float(meta.get("bench_params", {}).get("noise_mm", 0.0))
        t0 = time.perf_counter()
        ens = lstm_ensemble(args.lstm_members, noise, args.seed).fit(
            X, Y, times=T, groups=[x[0, 1] for x in X])
        dt = time.perf_counter() - t0
        P, lo, hi = ens.predict_interval(Xt, times=Tt)
        rows += coverage_rows("LSTM-A-free", profile, ens, Yt, P, lo, hi, dt)
    for r in rows:
        r["zero_mm"] = zero
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--profiles", nargs="+", default=["default", "hard"])
    ap.add_argument("--members", type=int, default=8)
    ap.add_argument("--lstm-members", type=int, default=4)
    ap.add_argument("--calibrated", action="store_true",
                    help="also the hybrids on the calibrated and the dynamic prior "
                         "(studies.hybrid_prior)")
    ap.add_argument("--models", nargs="+", default=None,
                    help="only these model names (default: all)")
    ap.add_argument("--lstm-only", action="store_true", help="only the LSTM ensemble")
    ap.add_argument("--seed", type=int, default=42)
    ap.add_argument("--rest-zero", choices=(*REST_ZERO, "tested"), default=None,
                    help="subtract a rest-zero offset from the training recordings of every "
                         "model (bench_hybrid.rest_zero; tested: only its significant axes)")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s",
                        stream=sys.stderr)
    start = datetime.datetime.now(datetime.UTC)
    rows = [r for p in args.profiles for r in run_profile(p, args)]
    print("## Ensemble intervals: coverage of bench truth at the 19 unseen angles (issue 17)\n")
    print(f"{start:%Y-%m-%d %H:%M} UTC, `{' '.join(['python'] + sys.argv)}`; "
          f"{args.members} members (LSTM {args.lstm_members}), level {INTERVAL_LEVEL:g}.\n")
    for p in args.profiles:
        zero = next(r["zero_mm"] for r in rows if r["profile"] == p)
        print(f"- `{p}`: rest-zero ({args.rest_zero}) offset subtracted: "
              + ("none" if zero is None else " / ".join(f"{v:+.3f}" for v in zero) + " mm"))
    alone = [k for k in SCHEMES if f"coverage {k}" in rows[0]]
    print("\n| profile | model | coverage x / y / z | width x / y / z (mm) | "
          + " | ".join(f"coverage, {k} factor alone" for k in alone)
          + " | RMSE x / y / z (mm) | train (s) |")
    print("|---|---|---|---|" + "---|" * len(alone) + "---|---|")
    for i in range(0, len(rows), 3):
        r = rows[i:i + 3]
        print(f"| {r[0]['profile']} | {r[0]['model']} | "
              + " / ".join(f"{x['coverage']:.3f}" for x in r) + " | "
              + " / ".join(f"{x['width_mm']:.2f}" for x in r) + " | "
              + "".join(" / ".join(f"{x.get(f'coverage {k}', np.nan):.3f}" for x in r) + " | "
                        for k in alone)
              + " / ".join(f"{x['rmse_mm']:.3f}" for x in r) + f" | {r[0]['train_s']:.0f} |")
    print("\nInterior over k-fold factor per axis x / y / z (how far each score's calibration "
          "moves from seen to unseen angles; nearer 1 carries better):\n")
    print("| profile | model | normalised score | absolute score |\n|---|---|---|---|")
    for i in range(0, len(rows), 3):
        r = rows[i:i + 3]
        if "ratio scale" in r[0]:
            print(f"| {r[0]['profile']} | {r[0]['model']} | "
                  + " / ".join(f"{x['ratio scale']:.2f}" for x in r) + " | "
                  + " / ".join(f"{x['ratio absolute_scale']:.2f}" for x in r) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
