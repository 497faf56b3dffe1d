"""How the hold-aware hybrid's constants were chosen: 5-fold CV on the bench's training split.

    .venv/bin/python benchmarks/bench_settling.py [--top 8]

(SYNTHETIC: virtual-bench recordings.) :class:`twin.settling.SettlingHybrid` with the study's
fixed ESN (N = 300, as ``bench_alarms.py``) and the nominal FEA prior, scored over a grid of
play-operator radii and relaxation constants (settling tau, creep tau, creep fraction) by a
5-fold cross-validation by sequence (the folds of :func:`twin.cv_residuals`) on the shipped
bench's 36 training sequences at the four printed angles; no test sequence is used. The
reservoir's weights do not depend on the data, so its features are computed once and each
fold's readout is solved from the normal equations of the lagged features
(:meth:`SettlingHybrid.static_features`, :meth:`Relaxation.filter`): the same readouts as
refitting the model per fold. Score: the sum over x, y, z of the robust sd (1.4826 MAD) of the
held-out residuals model - recording, mm (the camera's own noise, 0.3 mm per axis, with 0.5 %
outliers of 8 mm, is in every residual; the robust sd leaves the outliers out). The lowest
score is the class default. Rows: the ESN alone (no prior, no hold) and the best grid points.
"""

from __future__ import annotations

import argparse
import itertools
import logging
import time

import numpy as np
from threadpoolctl import threadpool_limits

from esn.cv import kfold_sequences
from esn.ridge import solve_ridge
from studies.bench_faults import shipped_bench, with_holds
from studies.generalisation import sequences_of
from twin import cv_residuals
from twin.settling import Relaxation, SettlingHybrid, default_learner

RADII = [(0.0,), (0.0, 0.02, 0.04), (0.0, 0.01, 0.02, 0.03, 0.04), (0.0, 0.025, 0.05),
         (0.0, 0.04, 0.08)]
SETTLE_S = (0.6, 0.8, 1.0)
CREEP_S = (15.0, 30.0, 60.0)
CREEP_FRACTION = (0.03, 0.05, 0.08)


def robust_sd(r: np.ndarray) -> np.ndarray:
    """1.4826 x the median absolute deviation per column."""
    return 1.4826 * np.median(np.abs(r - np.median(r, axis=0)), axis=0)


def cv_score(rows: list[np.ndarray], Y: list[np.ndarray], ridge: float) -> np.ndarray:
    """Robust sd (3,) mm of the 5-fold CV residuals of a ridge readout on feature ``rows``."""
    grams = [(F.T @ F, F.T @ y) for F, y in zip(rows, Y, strict=True)]
    residuals = []
    for train, val in kfold_sequences(len(rows), 5, seed=0):
        W = solve_ridge(sum(grams[i][0] for i in train), sum(grams[i][1] for i in train),
                        ridge)
        residuals += [rows[i] @ W - Y[i] for i in val]
    return robust_sd(np.concatenate(residuals))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--top", type=int, default=8, help="rows of the best grid points")
    args = parser.parse_args()
    logging.disable(logging.WARNING)
    data, interp = shipped_bench()
    train = data[data["split"] == "train"]
    X, Y, _, _ = sequences_of(train)
    X3 = with_holds(train, X)
    esn = default_learner()
    t0 = time.perf_counter()
    rows = []
    with threadpool_limits(1):
        base = robust_sd(cv_residuals(esn, X, Y, n_folds=5, seed=0)[0])
        for radii in RADII:
            model = SettlingHybrid(esn, prior=interp, radii_mpa=radii).fit(X3, Y)
            static = [model.static_features(x) for x in X3]
            check = robust_sd(cv_residuals(model, X3, Y, n_folds=5, seed=0)[0])
            for tau1, tau2, c in itertools.product(SETTLE_S, CREEP_S, CREEP_FRACTION):
                lag = Relaxation(tau1, tau2, c)
                lagged = [lag.filter(F, x[:, 2], rest) for (F, rest), x in zip(static, X3,
                                                                              strict=True)]
                sd = cv_score(lagged, Y, esn.ridge)
                if lag == model._lag:  # the shortcut is the refit: check it once per radii
                    np.testing.assert_allclose(sd, check, rtol=1e-6)
                rows.append((float(sd.sum()), radii, tau1, tau2, c, sd))
    rows.sort(key=lambda r: r[0])
    print(f"5-fold CV by sequence, {len(X)} training sequences, {len(rows)} grid points "
          f"({time.perf_counter() - t0:.0f} s)\n")
    print("| model | radii MPa | settle s | creep s | creep share | robust sd x / y / z mm "
          "| sum |")
    print("|---|---|---|---|---|---|---|")
    print(f"| ESN alone (no prior, no hold) | - | - | - | - | "
          f"{' / '.join(f'{v:.3f}' for v in base)} | {base.sum():.3f} |")
    best_of = {}
    for r in rows:
        best_of.setdefault(r[1], r)
    shown = rows[:args.top] + [r for r in best_of.values() if r not in rows[:args.top]]
    for score, radii, tau1, tau2, c, sd in shown:
        label = "**chosen**" if score == rows[0][0] else "SettlingHybrid"
        print(f"| {label} | {', '.join(f'{x:g}' for x in radii)} | {tau1:g} | {tau2:g} | "
              f"{c:g} | {' / '.join(f'{v:.3f}' for v in sd)} | {score:.3f} |")


if __name__ == "__main__":
    main()
