"""Coverage of the ensembles' 90 % intervals on bench truth at the unseen angles, per profile.

The shipped virtual bench (SYNTHETIC recordings, 4 printed angles, 36 train / 16 test
sequences), profile ``default`` and ``hard``. Every model family is wrapped in an
:class:`esn.Ensemble` of ``--members`` members over reservoir seeds and bootstrap resamples
of the training sequences, exactly as the study's ``ensemble`` option does
(:func:`studies.surrogates.train_entry`; the interval for a new print,
``calibration="new-group"``: a 5-fold CV by sequence's within-print error, the printed
angles' print spread against the calibrated dynamic FEA (:mod:`studies.print_spread`) with
Student's t, and the interpolation error that leaving out each interior printed angle (60,
120 deg) shows beyond those two, per unit of the gap geometry (theta - a)(b - theta)
between the printed angles around a test angle (:func:`esn.conformal.gap_geometry`), in
quadrature per axis, the camera noise of the data's
metadata removed; :mod:`esn.conformal`). It then predicts the 16 test pressure sequences at
the 19 angles never printed (40..140 every 5, not 60 or 120) and is scored against the
bench's noise-free truth there: the share of points inside the interval per axis (the
acceptance asks 85-95 %) and over the three axes' points together (pooled), the mean width,
and the mean's RMSE. Beside the kept interval, parts of it are scored from the same
ensemble: the k-fold term alone, the k-fold and print terms, and the kept rule as it was
before the gap geometry (its interpolation factor from the same interior folds, constant
over the angles); ``s + s0`` at
a test point is recovered from the kept half-width, ``sqrt((half^2 - b^2) / (q^2 + kappa^2
G))``.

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

``--data PROFILE=PATH`` scores a dataset written by ``spatwin bench --out`` (other printed
angles, more sequences) for that profile instead of the shipped one; every study angle it
has no recording at is then unseen.

Prints a Markdown section for benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import logging
import sys
import time
from pathlib import Path

import numpy as np
from bench_hybrid import REST_ZERO, rest_zero

from esn.conformal import gap_geometry, new_group_scale
from studies.bench_params import BENCH_PROFILES
from studies.calibration import rest_zeroed, significant_rest_zero
from studies.generalisation import THETAS_DEG, GeneralisationConfig
from studies.print_spread import input_angles_deg, print_spread
from studies.scoring import AXES, sequences_of
from studies.shipped import bench_curves
from studies.study_sources import bench_truth_data, load_experiment
from studies.surrogates import INTERVAL_LEVEL, ModelEntry, resolve_entry, train_entry

#: The study's calibration of an ensemble on the bench's four printed angles.
KEPT = "new-group"
#: The parts of the kept interval scored beside it (:func:`coverage_rows`).
PARTS = ("k-fold alone", "k-fold + print", "before: no gap geometry")
BAND = (0.85, 0.95)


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


def lstm_ensemble(members: int, noise_mm: float, seed: int, group_sd):
    from esn import Ensemble
    from esn.lstm import LSTMRegressor

    net = LSTMRegressor(protocol="A-free", hidden_sizes=(64,), epochs=30, batch_size=64,
                        learning_rate=3e-3, validation_fraction=0.2, seed=seed)
    return Ensemble(net, members=members, level=INTERVAL_LEVEL, calibration=KEPT, n_folds=5,
                    noise_sd=noise_mm, group_sd=group_sd, seed=seed)


def spread_width(ens, Xt, half: np.ndarray) -> np.ndarray:
    """``s + s0`` (n, 3) mm at the stacked test points, from the kept half-width (n, 3)."""
    theta = np.concatenate([np.full(len(x), input_angles_deg([x])[0]) for x in Xt])
    gap = gap_geometry(ens.group_labels_, theta)[:, None]
    factor2 = ens.scale_**2 + ens.interpolation_scale_**2 * gap
    return np.sqrt(np.clip(half**2 - ens.group_half_width_**2, 0.0, None) / factor2)


def coverage_rows(name: str, profile: str, ens, Xt, Yt, P, lo, hi, train_s: float
                  ) -> list[dict]:
    """Per axis: the kept interval's coverage and mean width, the mean's RMSE, the coverage of
    each of :data:`PARTS` from the same ensemble, the kept interval's terms (within-print
    factor, interpolation factor, print half-width b mm) and the pooled coverage over the
    three axes' points (the same in each row)."""
    y, p, lo, hi = (np.concatenate(a) for a in (Yt, P, lo, hi))
    half, err = (hi - lo) / 2.0, np.abs(y - p)
    cal, b = ens.calibration_, ens.group_half_width_
    width = spread_width(ens, Xt, half)  # s + s0
    q_w = np.asarray(cal["new_group"]["within_scale"])
    _, k_flat, _, _ = new_group_scale(
        ens.held_out_["k-fold"], dataclasses.replace(ens.held_out_["interior"], gap=None),
        floor=ens.spread_floor_, level=ens.level, noise_sd=ens.noise_sd,
        group_sd=ens.group_sd, n_groups=len(ens.group_labels_))
    parts = dict(zip(PARTS, (q_w * width, np.hypot(q_w * width, b),
                             np.hypot(np.hypot(q_w, k_flat) * width, b)), strict=True))
    inside = err <= half
    return [{"profile": profile, "model": name, "axis": a, "coverage": inside[:, i].mean(),
             "pooled": inside.mean(), "width_mm": 2.0 * half[:, i].mean(),
             "rmse_mm": np.sqrt((err[:, i] ** 2).mean()), "train_s": train_s,
             **{f"coverage {k}": (err[:, i] <= v[:, i]).mean() for k, v in parts.items()},
             "q_within": q_w[i], "q_interp": cal["new_group"]["interpolation_scale"][i],
             "b_mm": b[i]}
            for i, a in enumerate(AXES)]


def zeroed(kind: str | None, train, meta: dict):
    """``train`` with the rest-zero offset of ``kind`` subtracted, and the offset (3,) mm:
    ``"tested"`` the significant axes of the estimate, else :func:`bench_hybrid.rest_zero`."""
    if kind != "tested":
        return rest_zero(kind, train, meta)
    rz = significant_rest_zero(train, bench_curves(meta, meta["path"]))  # logs its test
    return rest_zeroed(train, rz.offset_mm), rz.offset_mm


def dump(folder: str, profile: str, name: str, ens, X, Xt, Yt, P, lo, hi) -> Path:
    """Write what any re-calibration of ``ens`` needs to ``folder/<profile>-<name>.npz``: the
    calibration's held-out residuals, spreads (mm), sequence indices and angles (deg) per
    scheme, and at the test points the truth minus the mean (mm), the mean (mm), ``s + s0``
    (mm), the sequence index and angle (deg); with the kept terms (``scale``, ``b_mm``,
    ``floor_mm``, ``noise_mm``, ``group_sd_mm``, ``n_groups``). For offline analysis only:
    the test truth must never feed a calibration."""
    y, p, lo, hi = (np.concatenate(a) for a in (Yt, P, lo, hi))
    half, b = (hi - lo) / 2.0, ens.group_half_width_
    theta = np.array(input_angles_deg(X))
    theta_t = np.array(input_angles_deg(Xt))
    seq_t = np.concatenate([np.full(len(x), i) for i, x in enumerate(Xt)])
    out = {"resid_test": y - p, "pred_test": p, "width_test": spread_width(ens, Xt, half),
           "seq_test": seq_t, "theta_test": theta_t[seq_t],
           "scale": ens.scale_, "kappa": ens.interpolation_scale_, "b_mm": b,
           "floor_mm": ens.spread_floor_,
           "noise_mm": np.broadcast_to(np.asarray(ens.noise_sd, float), b.shape),
           "group_sd_mm": np.broadcast_to(np.asarray(ens.group_sd, float), b.shape),
           "n_groups": len(set(np.round(theta, 6)))}
    for scheme, h in ens.held_out_.items():
        key = scheme.replace("-", "")
        out |= {f"resid_{key}": h.residual, f"spread_{key}": h.spread,
                f"seq_{key}": h.sequence, f"theta_{key}": theta[h.sequence]}
    path = Path(folder) / f"{profile}-{name}.npz"
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, **out)
    return path


def data_arg(text: str) -> tuple[str, str]:
    """``PROFILE=PATH`` of ``--data`` as (profile, path); argparse's one-line error if the
    profile is unknown or the file is missing."""
    profile, sep, path = text.partition("=")
    if not sep or profile not in BENCH_PROFILES:
        raise argparse.ArgumentTypeError(f"expected PROFILE=PATH with PROFILE one of "
                                         f"{', '.join(BENCH_PROFILES)}, got {text!r}")
    if not Path(path).is_file():
        raise argparse.ArgumentTypeError(f"no such dataset: {path}")
    return profile, path


def run_profile(profile: str, args) -> list[dict]:
    path = args.data.get(profile)
    cfg = (GeneralisationConfig(bench_profile=profile, progress=False) if path is None
           else GeneralisationConfig(experiment_path=path, progress=False))
    exp, meta = load_experiment(cfg)
    train, test = exp[exp["split"] == "train"], exp[exp["split"] == "test"]
    printed = set(train["theta_deg"].astype(float))
    unseen = tuple(t for t in THETAS_DEG if t not in printed)
    train, zero = zeroed(args.rest_zero, train, meta)
    X, Y, T, _ = sequences_of(train)
    truth = bench_truth_data(meta, test, unseen)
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
        rows += coverage_rows(e.name, profile, s.model, Xt, Yt, P, lo, hi, dt)
        if args.dump:
            dump(args.dump, profile, e.name, s.model, X, Xt, Yt, P, lo, hi)
        logging.info("%s %s: %s", profile, e.name, [f"{r['coverage']:.3f}" for r in rows[-3:]])
    if args.lstm_members:
        noise = float(meta.get("bench_params", {}).get("noise_mm", 0.0))
        t0 = time.perf_counter()
        prints = print_spread(X, Y, T)
        ens = lstm_ensemble(args.lstm_members, noise, args.seed, prints.sd_mm.tolist()).fit(
            X, Y, times=T, groups=input_angles_deg(X))
        dt = time.perf_counter() - t0
        P, lo, hi = ens.predict_interval(Xt, times=Tt, groups=input_angles_deg(Xt))
        rows += coverage_rows("LSTM-A-free", profile, ens, Xt, Yt, P, lo, hi, dt)
        if args.dump:
            dump(args.dump, profile, "LSTM-A-free", ens, X, Xt, Yt, P, lo, hi)
    for r in rows:
        r["zero_mm"] = zero
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--profiles", nargs="+", choices=tuple(BENCH_PROFILES),
                    default=["default", "hard"])
    ap.add_argument("--members", type=int, default=8)
    ap.add_argument("--lstm-members", type=int, default=4)
    ap.add_argument("--calibrated", action="store_true",
                    help="also the hybrids on the calibrated and the dynamic prior "
                         "(studies.hybrid_prior)")
    ap.add_argument("--models", nargs="+", default=None,
                    help="only these model names (default: all)")
    ap.add_argument("--lstm-only", action="store_true", help="only the LSTM ensemble")
    ap.add_argument("--seed", type=int, default=42)
    ap.add_argument("--dump", default=None, metavar="DIR",
                    help="write each ensemble's held-out and test residuals and spreads to "
                         "DIR/<profile>-<model>.npz (offline analysis; bench_uncertainty.dump)")
    ap.add_argument("--data", nargs="*", type=data_arg, default=[], metavar="PROFILE=PATH",
                    help="score a bench dataset of `spatwin bench --out` (e.g. other printed "
                         "angles) for PROFILE instead of the shipped one: every study angle "
                         "it has no recording at is unseen")
    ap.add_argument("--rest-zero", choices=(*REST_ZERO, "tested"), default=None,
                    help="subtract a rest-zero offset from the training recordings of every "
                         "model (bench_hybrid.rest_zero; tested: only its significant axes)")
    args = ap.parse_args()
    args.data = dict(args.data)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s",
                        stream=sys.stderr)
    start = datetime.datetime.now(datetime.UTC)
    rows = [r for p in args.profiles for r in run_profile(p, args)]
    print("## Ensemble intervals: coverage of bench truth at the unseen angles "
          "(issue 17; SYNTHETIC bench data)\n")
    print(f"{start:%Y-%m-%d %H:%M} UTC, `{' '.join(['python'] + sys.argv)}`; "
          f"{args.members} members (LSTM {args.lstm_members}), level {INTERVAL_LEVEL:g}.\n")
    for p in args.profiles:
        zero = next(r["zero_mm"] for r in rows if r["profile"] == p)
        print(f"- `{p}`: rest-zero ({args.rest_zero}) offset subtracted: "
              + ("none" if zero is None else " / ".join(f"{v:+.3f}" for v in zero) + " mm"))
    triples = [rows[i:i + 3] for i in range(0, len(rows), 3)]

    def axes(r, key, fmt):
        return " / ".join(f"{x[key]:{fmt}}" for x in r)

    print("\n| profile | model | coverage x / y / z | pooled | width x / y / z (mm) | "
          + " | ".join(f"coverage, {k}" for k in PARTS) + " | RMSE x / y / z (mm) | train (s) |")
    print("|---|---|---|---|---|" + "---|" * len(PARTS) + "---|---|")
    for r in triples:
        print(f"| {r[0]['profile']} | {r[0]['model']} | {axes(r, 'coverage', '.3f')} | "
              f"{r[0]['pooled']:.3f} | {axes(r, 'width_mm', '.2f')} | "
              + "".join(f"{axes(r, f'coverage {k}', '.3f')} | " for k in PARTS)
              + f"{axes(r, 'rmse_mm', '.3f')} | {r[0]['train_s']:.0f} |")
    print("\nTerms of the kept interval per axis x / y / z: within-print factor q_w, "
          "interpolation factor kappa (1/deg; both on s + s0, kappa times the square root "
          "of the gap geometry), print half-width b (mm):\n")
    print("| profile | model | q_w | kappa | b (mm) |\n|---|---|---|---|---|")
    for r in triples:
        print(f"| {r[0]['profile']} | {r[0]['model']} | {axes(r, 'q_within', '.2f')} | "
              f"{axes(r, 'q_interp', '.4f')} | {axes(r, 'b_mm', '.3f')} |")
    for p in args.profiles:
        sel = [r for r in triples if r[0]["profile"] == p]
        cells = sum(BAND[0] <= x["coverage"] <= BAND[1] for r in sel for x in r)
        pooled = sum(BAND[0] <= r[0]["pooled"] <= BAND[1] for r in sel)
        print(f"\n`{p}`: {cells} of {3 * len(sel)} family-axis cells and {pooled} of "
              f"{len(sel)} families (pooled over the three axes) in {BAND[0]:g}-{BAND[1]:g}.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
