"""Real recordings: the dynamic layer of the calibrated dynamic FEA response on a static map
learned from data, against the ARX anchor, on the soft arm (issue 17's outside check).

On the virtual bench the dynamic forms of :mod:`twin.dynamic` (Prandtl-Ishlinskii play on the
pressure, two first-order relaxation stages over each sample's hold) are the bench's own, so
their fit there is close to exact by construction. This benchmark asks whether the same forms
help on a REAL actuator. There is no FEA of the soft arm, so the static map is learned: a
quadratic polynomial of the play-operated chamber pressures, ``s_k = W phi(P_r(u_k))``, and
the position is that map relaxed by the two stages, ``y_k = L[s]_k`` (a fast stage of
``settle_tau_s`` carrying ``1 - creep_fraction``, a creep of ``creep_tau_s``; every trial
starts settled at its first sample). The relaxation is linear, so ``y = W L[phi]``: for given
``(r, settle_tau_s, creep_tau_s, creep_fraction)`` the map ``W`` is one ridge regression on the
lagged features. Those four constants are chosen on a grid by 5-fold CV over the trials, then
every model is scored by leave-one-trial-out (13 folds, refitted per fold), free run, on the
samples after the first ``WARMUP`` (the ARX anchor is warmed up on those 10 measured outputs;
this model uses none of them). Rows:

- ARX anchor, lags by the same 5-fold CV (:func:`esn.arx_lags_by_cv`; issue 15's anchor);
- static map only (``r = 0``, no relaxation: the quasi-static model's analogue);
- static map + play hysteresis (no relaxation);
- static map + hysteresis + two-stage relaxation (the dynamic layer).

Data: the 13 trials of Bruder et al. (IEEE T-RO 37, 2021) read from ``../shared/ref/real-softarm/``
(third-party; never copied into the project; without it the benchmark says so and exits).

    .venv/bin/python benchmarks/bench_softarm_dynamic.py

Prints a Markdown section for benchmarks/RESULTS.md.
"""

from __future__ import annotations

import datetime
import itertools
import sys
import time

import numpy as np
from bench_softarm import DATA, INPUTS, OUTPUTS, WARMUP, load_trials

from esn import ARX, Standardized, arx_lags_by_cv, rmse
from esn.cv import kfold_sequences
from esn.warmstart import after_warmup, warmup_of
from twin.settling import Relaxation, play_operators

#: The grid of the dynamic constants: play radius (the inputs' units, 0..7), fast and slow
#: time constants (s), creep share.
RADII = (0.0, 0.1, 0.25, 0.5, 1.0)
SETTLE_TAUS_S = (0.05, 0.15, 0.4, 1.0)
CREEP_TAUS_S = (3.0, 10.0, 30.0)
CREEP_FRACTIONS = (0.0, 0.1, 0.3)
RIDGE = 1e-6


def features(u: np.ndarray, radius: float) -> np.ndarray:
    """Quadratic features (T, 10) of the play-operated pressures (T, 3): 1, p_j, p_i p_j."""
    p = np.column_stack([play_operators(u[:, j], [radius])[:, 0] for j in range(u.shape[1])])
    pairs = [p[:, i] * p[:, j] for i, j in itertools.combinations_with_replacement(range(3), 2)]
    return np.column_stack([np.ones(len(p)), p, *pairs])


def lagged(Phi: list[np.ndarray], T, lag: Relaxation | None) -> list[np.ndarray]:
    """Per trial the features (T_i, n) relaxed over each sample's hold (the time to the next
    sample), starting settled at the first sample's."""
    if lag is None:
        return Phi
    out = []
    for phi, t in zip(Phi, T, strict=True):
        hold = np.append(np.diff(t), np.median(np.diff(t)))
        out.append(lag.filter(phi, hold, phi[0]))
    return out


def fit_map(F: list[np.ndarray], Y: list[np.ndarray]) -> np.ndarray:
    """Ridge readout (n_features, 2) of the lagged features (standardised but the intercept)."""
    A, B = np.vstack(F), np.vstack(Y)
    G = A.T @ A + RIDGE * len(A) * np.diag(np.r_[0.0, np.ones(A.shape[1] - 1)])
    return np.linalg.solve(G, A.T @ B)


def fold_rmse(F, Y, folds) -> float:
    """Mean over x, y and the folds of the RMSE (cm) after the warm-up samples."""
    errs = []
    for train, test in folds:
        W = fit_map([F[i] for i in train], [Y[i] for i in train])
        pred = [F[i] @ W for i in test]
        errs.append(np.mean(rmse(after_warmup([Y[i] for i in test], WARMUP),
                                 after_warmup(pred, WARMUP))))
    return float(np.mean(errs))


def choose(Phi: dict, Y, T, grid, folds) -> tuple[tuple, float]:
    """The grid point ``(r, settle_tau_s, creep_tau_s, creep_fraction)`` (taus None: no
    relaxation) with the lowest CV RMSE (cm), and that RMSE; ``Phi`` the features per radius."""
    scores = {}
    for r, tau1, tau2, c in grid:
        lag = None if tau1 is None else Relaxation(tau1, tau2, c)
        scores[(r, tau1, tau2, c)] = fold_rmse(lagged(Phi[r], T, lag), Y, folds)
    best = min(scores, key=scores.get)
    return best, scores[best]


def main() -> int:
    if not DATA.is_dir():
        print(f"the soft-arm recordings are not at {DATA}; nothing to benchmark")
        return 0
    import pandas as pd

    start = time.perf_counter()
    X, Y = load_trials(DATA)
    T = [pd.read_csv(p)["time_s"].to_numpy(float) for p in sorted(DATA.glob("trial*.csv"))]
    cv_folds = kfold_sequences(len(X), 5, seed=0)
    loo = [(np.delete(np.arange(len(X)), i), np.array([i])) for i in range(len(X))]
    rows = []
    best_arx, _ = arx_lags_by_cv(X, Y, lags=(1, 2, 3, 4, 6, 8, 10), warmup=WARMUP, n_folds=5,
                                 seed=0)
    errs = []
    for train, test in loo:
        model = Standardized(ARX(na=best_arx.na, nb=best_arx.nb)).fit(
            [X[i] for i in train], [Y[i] for i in train])
        y_test = [Y[i] for i in test]
        pred = model.predict([X[i] for i in test], warmup=warmup_of(y_test, WARMUP))
        errs.append(rmse(after_warmup(y_test, WARMUP), after_warmup(pred, WARMUP)))
    rows.append((f"ARX anchor (na = {best_arx.na}, nb = {best_arx.nb}, by 5-fold CV)",
                 np.mean(errs, axis=0)))
    Phi = {r: [features(u, r) for u in X] for r in RADII}
    static, _ = choose(Phi, Y, T, [(0.0, None, None, None)], cv_folds)
    played, _ = choose(Phi, Y, T, [(r, None, None, None) for r in RADII], cv_folds)
    relaxed, _ = choose(Phi, Y, T, list(itertools.product(
        RADII, SETTLE_TAUS_S, CREEP_TAUS_S, CREEP_FRACTIONS)), cv_folds)
    chosen = {"static map (quadratic in the pressures)": static,
              "static map + play hysteresis": played,
              "static map + hysteresis + two-stage relaxation": relaxed}
    for name, (r, tau1, tau2, c) in chosen.items():
        F = lagged(Phi[r], T, None if tau1 is None else Relaxation(tau1, tau2, c))
        errs = []
        for train, test in loo:
            W = fit_map([F[i] for i in train], [Y[i] for i in train])
            errs.append(rmse(after_warmup([Y[i] for i in test], WARMUP),
                             after_warmup([F[i] @ W for i in test], WARMUP)))
        rows.append((name, np.mean(errs, axis=0)))
    anchor = rows[0][1].mean()
    now = datetime.datetime.now(datetime.UTC)
    print(f"{now:%Y-%m-%d %H:%M} UTC, `{' '.join(['python'] + sys.argv)}`, "
          f"{time.perf_counter() - start:.0f} s. Leave-one-trial-out RMSE (cm) on the "
          f"{len(X)} soft-arm trials ({', '.join(INPUTS)} -> {', '.join(OUTPUTS)}), free run, "
          f"scored after the first {WARMUP} samples.\n")
    print("| model | RMSE x | RMSE y | mean | vs ARX anchor | constants (5-fold CV) |")
    print("|---|---|---|---|---|---|")
    for name, err in rows:
        c = chosen.get(name)
        text = "-" if c is None else (f"r {c[0]:g}" + ("" if c[1] is None else
                                      f", tau {c[1]:g} / {c[2]:g} s, creep {c[3]:g}"))
        print(f"| {name} | {err[0]:.4f} | {err[1]:.4f} | {err.mean():.4f} | "
              f"{100 * (err.mean() / anchor - 1):+.1f} % | {text} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
