"""Scores of trained surrogates on one source (recordings, FEA, bench truth), per fold.

A source is a tidy table (``theta_deg, sequence_id, step, time_s, pressure_mpa`` and the tip
columns). Every model predicts every sequence of it; the predictions are scored pooled over the
fold's held-out angles (all angles for the printed split) and per angle. Per-angle rows of a
fold carry ``distance_deg``, the distance to the fold's nearest trained angle.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from esn import max_abs_error, nrmse, rmse
from studies.protocols import Fold, nearest_distance_deg
from studies.surrogates import Surrogate

__all__ = ["AXES", "POSITION", "score_rows", "score_source", "sequences_of"]

AXES = ("x", "y", "z")
POSITION = [f"{a}_mm" for a in AXES]


def sequences_of(df: pd.DataFrame, y_cols: list[str] = POSITION
                 ) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray], list]:
    """Model arrays per sequence of a tidy table.

    Returns
    -------
    X, Y, T, keys
        Inputs (T_i, 2) ``[pressure_mpa, theta_rad]``, targets (T_i, 3) from ``y_cols``,
        step times (T_i,) s, and the ``(theta_deg, sequence_id)`` of each sequence.
    """
    X, Y, T, keys = [], [], [], []
    for key, g in df.sort_values(["theta_deg", "sequence_id", "step"]).groupby(
            ["theta_deg", "sequence_id"], sort=True):
        X.append(np.column_stack([g["pressure_mpa"].to_numpy(float),
                                  np.deg2rad(g["theta_deg"].to_numpy(float))]))
        Y.append(g[y_cols].to_numpy(float))
        T.append(g["time_s"].to_numpy(float))
        keys.append(key)
    return X, Y, T, keys


def score_rows(model: str, source: str, Y: list[np.ndarray], P: list[np.ndarray],
               **extra) -> list[dict]:
    """One row per axis: ``rmse_mm``, ``nrmse``, ``max_abs_mm``, ``n_steps`` and ``extra``."""
    r, n, m = rmse(Y, P), nrmse(Y, P), max_abs_error(Y, P)
    steps = int(sum(len(y) for y in Y))
    return [dict(model=model, source=source, axis=a, rmse_mm=float(r[i]), nrmse=float(n[i]),
                 max_abs_mm=float(m[i]), n_steps=steps, **extra) for i, a in enumerate(AXES)]


def score_source(models: list[Surrogate], source: str, df: pd.DataFrame,
                 y_cols: list[str] = POSITION, fold: Fold | None = None,
                 keep_predictions: bool = True):
    """Scores pooled, per angle, per-step errors and predictions of every model on a source.

    Parameters
    ----------
    models
        Trained surrogates.
    source
        Label of the source (``experiment``, ``fea``, ``bench-truth``).
    df
        The source's tidy table.
    y_cols
        Its tip columns.
    fold
        Pool over ``fold.heldout_thetas_deg`` and give per-angle rows their
        ``distance_deg``; None: pool over every angle, no distances.
    keep_predictions
        Return the predictions (one frame per sequence; else an empty list).

    Returns
    -------
    pooled, by_theta, errors, predictions
        Lists of score rows (dicts), of score rows per angle, of per-step error frames and of
        prediction frames. Nothing is pooled when no angle of ``df`` is held out.
    """
    X, Y, T, keys = sequences_of(df, y_cols)
    thetas = np.array([k[0] for k in keys])
    held = np.ones(len(keys), bool) if fold is None or fold.heldout_thetas_deg is None else \
        np.isin(thetas, fold.heldout_thetas_deg)
    pooled, by_theta, errors, preds = [], [], [], []
    for m in models:
        P = m.predict(X, T, Y)
        if held.any():
            idx = np.flatnonzero(held)
            pooled += score_rows(m.name, source, [Y[i] for i in idx], [P[i] for i in idx])
        for theta in np.unique(thetas):
            idx = np.flatnonzero(thetas == theta)
            extra = {} if fold is None else {
                "distance_deg": nearest_distance_deg(float(theta), fold.train_thetas_deg)}
            by_theta += score_rows(m.name, source, [Y[i] for i in idx], [P[i] for i in idx],
                                   theta_deg=float(theta), **extra)
        err = np.abs(np.concatenate(Y) - np.concatenate(P))
        th = np.concatenate([np.full(len(y), t) for y, t in zip(Y, thetas, strict=True)])
        errors.append(pd.DataFrame({"model": m.name, "source": source, "theta_deg": th,
                                    **{f"abs_error_{a}_mm": err[:, i]
                                       for i, a in enumerate(AXES)}}))
        if keep_predictions:
            for (theta, sid), t, y, p in zip(keys, T, Y, P, strict=True):
                preds.append(pd.DataFrame({
                    "model": m.name, "source": source, "theta_deg": theta, "sequence_id": sid,
                    "time_s": t, **{f"{a}_mm": y[:, i] for i, a in enumerate(AXES)},
                    **{f"{a}_pred_mm": p[:, i] for i, a in enumerate(AXES)}}))
    return pooled, by_theta, errors, preds
