"""The hybrid (FEA prior + ESN) against the pure ESNs at the 19 unseen angles, per profile.

The shipped virtual bench (SYNTHETIC recordings, 4 printed angles, 36 train / 16 test
sequences), profiles ``hard`` (the acceptance) and ``default``. Every model is trained on the
train split (:func:`studies.surrogates.train_entry`, as the study does), predicts the 16 test
pressure sequences at the 19 angles never printed (35..145 every 5, not 35, 60, 120, 145) from
rest, and is scored against the bench's noise-free truth there, pooled (RMSE per axis, mm).

Pure ESNs: the fixed-parameter ESN (size by 3-fold CV from ``--sizes``), the per-axis ESN tuned
by optuna (``--trials`` x ``--rounds`` on 3 folds) and the source study's Table 1 ESN. Hybrids:
prior nominal and calibrated (stiffness scale fitted to the training recordings, no FEA
solve), each in mode residual, input and auto (the mode with the lower CV RMSE on the training
sequences, the one the study keeps); learner the fixed-parameter ESN, size from 100 / 300 by
the same CV. The ratio is the hybrid's RMSE over the best pure ESN's on that axis (the
acceptance asks <= 0.70 on every axis on the hard profile).

Prior ``dynamic`` (``--priors``): the calibrated dynamic FEA response
(:func:`studies.hybrid_prior.dynamic_prior`: scale, pressure warp, play hysteresis, two-stage
relaxation with rate-dependent settling, Mullins softening; fitted on the training
recordings, a tip offset per printed angle); the hybrid then takes each step's hold (from the
step times; a sequence's last hold is the median of the others) and learns and predicts in
the frame the calibration found (the recordings minus the printed angles' mean offset: the
camera's zero error); ``dynamic-unzeroed`` learns in the recordings' frame. Its forms are the
ones the bench makes its data with: on the bench the figures measure identifiability from four
printed angles and transfer across angles, not the forms' adequacy for a real actuator.
``--angle-cv`` adds the dynamic residual hybrid whose ESN ridge and size are chosen by leaving
each interior printed angle out (training recordings only), with that CV's table.

Two references that are not models bound what any model can reach: the bench's own truth for
the AVERAGE print (no per-print stiffness or offset draw) in the true frame, and the same seen
through the bench's biased camera, i.e. a perfect model of what the recordings' expectation
is. On the hard profile an unseen angle is a new print (its own stiffness and offset) and the
recordings are in the biased camera's frame while the truth is not: neither is learnable from
the recordings.

    .venv/bin/python benchmarks/bench_hybrid.py --profiles hard default
    .venv/bin/python benchmarks/bench_hybrid.py --profiles hard --priors calibrated dynamic \
        --modes residual auto --angle-cv

``--rest-zero estimate`` (issue 17's experiment) subtracts the tracker zero error estimated
from the training recordings (:func:`studies.calibration.rest_zero_offset`: the recorded rest
minus the FEA rest, averaged over the printed angles) from the training recordings before
EVERY model is trained, and adds a reference: the average print seen by the camera, minus that
offset. ``--rest-zero oracle`` subtracts the bench's own camera bias at the FEA rest tip
instead (known only on a bench: what a perfect zeroing would give). Without the flag the
numbers are the ones of before.

Prints a Markdown section for benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import datetime
import logging
import sys
import time

import numpy as np

from studies.bench_params import PRINTED_THETAS_DEG
from studies.calibration import rest_zero_offset, rest_zeroed
from studies.generalisation import THETAS_DEG, GeneralisationConfig
from studies.scoring import sequences_of
from studies.shipped import bench_curves
from studies.study_sources import bench_truth_data, load_experiment
from studies.surrogates import ModelEntry, train_entry
from twin.hybrid import prior_sequences_mm

UNSEEN = tuple(t for t in THETAS_DEG if t not in PRINTED_THETAS_DEG)
#: The ``--rest-zero`` choices (see :func:`rest_zero`).
REST_ZERO = ("estimate", "oracle")
#: The dynamic prior of the first dynamic hybrid scored on its own (no learner; its fit's
#: time is the hybrid's).
DYNAMIC_ALONE = "calibrated FEA + dynamics (the dynamic prior alone)"
#: Ridges of the residual ESN that ``--angle-cv`` chooses from.
ANGLE_CV_RIDGES = (0.1, 1.0, 10.0, 100.0, 1000.0)


def entries(args) -> tuple[list[ModelEntry], list[ModelEntry]]:
    pure = [
        ModelEntry("ESN-fixed", "esn", (("sizes", tuple(args.sizes)), ("n_folds", 3))),
        ModelEntry("ESN-tuned", "esn-tuned", (("trials", args.trials), ("rounds", args.rounds),
                                              ("n_folds", 3))),
        ModelEntry("ESN-table1", "esn-table1"),
    ]
    hybrids = [ModelEntry(f"Hybrid-{prior}-{mode}", "hybrid",
                          (("prior", prior), ("mode", mode), ("n_folds", 3)))
               for prior in args.priors for mode in args.modes]
    return pure, hybrids


def angle_cv(X, Y, T, sizes, ridges, seed: int) -> tuple[tuple[float, int], list[str]]:
    """The residual ESN's (ridge, size) of the dynamic hybrid chosen by leaving each interior
    printed angle out in turn (the training recordings only: 60 and 120 deg of the bench's
    four), and the Markdown table of every candidate's held-out RMSE x / y / z (mm, against
    the held-out recordings minus the calibration's recording offset: the prediction is in
    the true frame). The dynamic prior is fitted once on all the training sequences."""
    from esn import ESN
    from studies.hybrid_prior import dynamic_prior, with_holds
    from studies.surrogates import READOUT
    from twin.hybrid import HybridModel

    prior, _ = dynamic_prior(X, Y, T)
    XH = with_holds(X, T)
    angles = np.array([round(float(np.rad2deg(x[0, 1])), 6) for x in X])
    interior = [a for a in np.unique(angles) if angles.min() < a < angles.max()]
    lines = ["| ridge | N | held-out RMSE x / y / z (mm) | mean |", "|---|---|---|---|"]
    scores = {}
    for ridge in ridges:
        for n in sizes:
            errs = []
            for held in interior:
                fit, val = np.flatnonzero(angles != held), np.flatnonzero(angles == held)
                model = HybridModel(ESN(n_reservoir=n, spectral_radius=0.95, sparsity=0.97,
                                        ridge=ridge, readout=READOUT, seed=seed), prior=prior)
                model.fit([XH[i] for i in fit], [Y[i] for i in fit])
                P = np.concatenate(model.predict([XH[i] for i in val]))
                truth = np.concatenate([Y[i] for i in val]) - prior.recording_offset_mm
                errs.append(np.sqrt(np.mean((P - truth) ** 2, axis=0)))
            err = np.mean(errs, axis=0)
            scores[(ridge, n)] = float(err.mean())
            lines.append(f"| {ridge:g} | {n} | " + " / ".join(f"{v:.3f}" for v in err)
                         + f" | {scores[(ridge, n)]:.3f} |")
    best = min(scores, key=scores.get)
    lines.append(f"\nChosen: ridge {best[0]:g}, N = {best[1]} (held out: "
                 + ", ".join(f"{a:g}" for a in interior) + " deg).")
    return best, lines


def floors(meta: dict, test, unseen, zero_mm=None) -> dict[str, np.ndarray]:
    """RMSE (3,) mm against the truth of the two references of the module docstring (and,
    with ``zero_mm`` (3,) mm, of the camera's view minus that rest-zero offset)."""
    import dataclasses

    from studies.bench import bench_settings, bench_truth, camera_frame

    interp = bench_curves(meta, meta["path"])
    params, effects, seed = bench_settings(meta)
    average = dataclasses.replace(effects, print_stiffness_sd=0.0, print_offset_mm=0.0)
    err: dict[str, list] = {"average print (true frame)": [],
                            "average print seen by the camera": []}
    steps = test.drop_duplicates(["sequence_id", "step"]).sort_values(["sequence_id", "step"])
    for theta in unseen:
        for _, g in steps.groupby("sequence_id", sort=True):
            args = (interp, theta, g["pressure_mpa"], g["hold_s"], params)
            truth = bench_truth(*args, profile=effects, seed=seed)
            mean = bench_truth(*args, profile=average, seed=seed)
            err["average print (true frame)"].append(mean - truth)
            err["average print seen by the camera"].append(camera_frame(mean, effects) - truth)
            if zero_mm is not None:
                err.setdefault("average print seen by the camera, rest-zeroed", []).append(
                    camera_frame(mean, effects) - zero_mm - truth)
    return {k: np.sqrt(np.mean(np.concatenate(v) ** 2, axis=0)) for k, v in err.items()}


def rest_zero(kind: str | None, train, meta: dict):
    """``train`` with the rest-zero offset (3,) mm of ``kind`` subtracted, and that offset
    (``None``: ``train`` as it is and no offset; ``"estimate"``: from the recordings,
    :func:`studies.calibration.rest_zero_offset`; ``"oracle"``: the bench's camera bias at the
    FEA rest tip)."""
    if kind is None:
        return train, None
    from studies.bench import bench_settings, camera_frame

    curves = bench_curves(meta, meta["path"])
    if kind == "estimate":
        zero = rest_zero_offset(train, curves)
    else:
        rest = curves.tip_at(float(train["theta_deg"].iloc[0]), [0.0])
        zero = (camera_frame(rest, bench_settings(meta)[1]) - rest)[0]
    logging.info("rest-zero (%s) offset %s mm subtracted from the training recordings", kind,
                 zero.round(3))
    return rest_zeroed(train, zero), zero


def run_profile(profile: str, args) -> tuple[dict, dict, dict]:
    """RMSE (3,) mm per model, training time s per model and the auto hybrids' info."""
    cfg = GeneralisationConfig(bench_profile=profile, progress=False)
    exp, meta = load_experiment(cfg)
    train, test = exp[exp["split"] == "train"], exp[exp["split"] == "test"]
    train, zero = rest_zero(args.rest_zero, train, meta)
    X, Y, T, _ = sequences_of(train)
    Xt, Yt, Tt, _ = sequences_of(bench_truth_data(meta, test, UNSEEN))
    rmse, times, info = floors(meta, test, UNSEEN, zero), {}, {"rest-zero offset": zero}
    pure, hybrids = entries(args)
    if args.angle_cv:
        (ridge, n), info["angle-cv"] = angle_cv(X, Y, T, (100, 300), ANGLE_CV_RIDGES, args.seed)
        hybrids.append(ModelEntry("Hybrid-dynamic-residual-angleCV", "hybrid", (
            ("prior", "dynamic"), ("mode", "residual"), ("ridge", ridge), ("sizes", (n,)),
            ("n_folds", 3))))
    for e in pure + hybrids:
        t0 = time.perf_counter()
        (s,) = train_entry(e, X, Y, T, seed=args.seed)
        times[e.name] = time.perf_counter() - t0
        P = s.predict(Xt, Tt, Yt)
        rmse[e.name] = np.sqrt(np.mean((np.concatenate(P) - np.concatenate(Yt)) ** 2, axis=0))
        info[e.name] = s.info
        logging.info("%s %s: RMSE %s mm (%.0f s)", profile, e.name, rmse[e.name].round(3),
                     times[e.name])
        if e.kind == "hybrid" and e.get("prior") == "dynamic" and DYNAMIC_ALONE not in rmse:
            F = prior_sequences_mm(s.model.prior, s.inputs(Xt, Tt))
            rmse[DYNAMIC_ALONE] = np.sqrt(np.mean((np.concatenate(F) - np.concatenate(Yt)) ** 2,
                                                  axis=0))
            times[DYNAMIC_ALONE], info[DYNAMIC_ALONE] = times[e.name], {
                "dynamic": s.info["dynamic"]}
    return rmse, times, info


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--profiles", nargs="+", default=["hard", "default"])
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 300, 1000])
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--seed", type=int, default=42)
    ap.add_argument("--priors", nargs="+", default=["nominal", "calibrated", "dynamic"],
                    help="hybrid priors (nominal, calibrated, dynamic, dynamic-unzeroed)")
    ap.add_argument("--modes", nargs="+", default=["residual", "input", "auto"])
    ap.add_argument("--angle-cv", action="store_true",
                    help="also the dynamic residual hybrid whose ESN ridge and size are "
                         "chosen by leaving each interior printed angle out (training data "
                         "only), with its table")
    ap.add_argument("--rest-zero", choices=REST_ZERO, default=None,
                    help="subtract a rest-zero offset from the training recordings of every "
                         "model: estimated from them (studies.calibration.rest_zero_offset) "
                         "or the bench's own camera bias at rest (oracle)")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s",
                        stream=sys.stderr)
    start = datetime.datetime.now(datetime.UTC)
    print("## Hybrid (FEA prior + ESN) vs pure ESNs at the 19 unseen angles (issue 17)\n")
    print(f"{start:%Y-%m-%d %H:%M} UTC, `{' '.join(['python'] + sys.argv)}`. RMSE against "
          "bench truth pooled over the 19 unseen angles x 16 test sequences (mm); ratio = "
          "hybrid / best pure ESN on that axis.\n")
    pure_names = [e.name for e in entries(args)[0]]
    for profile in args.profiles:
        rmse, times, info = run_profile(profile, args)
        best = np.min([rmse[n] for n in pure_names], axis=0)
        print(f"### profile `{profile}`\n")
        if info["rest-zero offset"] is not None:
            print(f"Rest-zero offset ({args.rest_zero}) subtracted from the training "
                  "recordings: "
                  + " / ".join(f"{v:+.3f}" for v in info["rest-zero offset"]) + " mm.\n")
        print("| model | RMSE x / y / z (mm) | ratio x / y / z | train (s) | chosen |")
        print("|---|---|---|---|---|")
        for name, r in rmse.items():
            ratio = " / ".join(f"{v:.2f}" for v in r / best) if name not in pure_names \
                else "-"
            if name not in info:  # a reference, not a model
                print(f"| reference: {name} | " + " / ".join(f"{v:.3f}" for v in r)
                      + f" | {ratio} | - | - |")
                continue
            i = info[name]
            chosen = ", ".join(filter(None, [
                i.get("mode"), f"N={i['n_reservoir']}" if "n_reservoir" in i else None,
                f"scale {i['calibration']['scale']:.3f}" if "calibration" in i else None,
                f"scale {i['dynamic']['params']['scale']:.3f}, offset "
                + "/".join(f"{v:+.2f}" for v in i["dynamic"]["recording_offset_mm"])
                if "dynamic" in i else None]))
            print(f"| {name} | " + " / ".join(f"{v:.3f}" for v in r)
                  + f" | {ratio} | {times[name]:.0f} | {chosen} |")
        print(f"\nBest pure ESN per axis: {' / '.join(f'{v:.3f}' for v in best)} mm.\n")
        if "angle-cv" in info:
            print("Leave-one-interior-printed-angle-out CV of the dynamic residual hybrid "
                  "(training recordings only):\n")
            print("\n".join(info["angle-cv"]) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
