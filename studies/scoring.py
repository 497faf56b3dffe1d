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

__all__ = ["AXES", "POSITION", "score_reference", "score_rows", "score_source",
           "sequences_of"]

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
               lo: list[np.ndarray] | None = None, hi: list[np.ndarray] | None = None,
               **extra) -> list[dict]:
    """One row per axis: ``rmse_mm``, ``nrmse``, ``max_abs_mm``, ``n_steps``,
    ``interval_coverage`` (the share of target samples inside ``[lo, hi]``, the model's
    interval; NaN without one) and ``extra``."""
    r, n, m = rmse(Y, P), nrmse(Y, P), max_abs_error(Y, P)
    steps = int(sum(len(y) for y in Y))
    cover = np.full(len(AXES), np.nan) if lo is None else np.mean(
        (np.concatenate(Y) >= np.concatenate(lo)) & (np.concatenate(Y) <= np.concatenate(hi)),
        axis=0)
    return [dict(model=model, source=source, axis=a, rmse_mm=float(r[i]), nrmse=float(n[i]),
                 max_abs_mm=float(m[i]), n_steps=steps, interval_coverage=float(cover[i]),
                 **extra) for i, a in enumerate(AXES)]


def score_source(models: list[Surrogate], source: str, df: pd.DataFrame,
                 y_cols: list[str] = POSITION, fold: Fold | None = None,
                 keep_predictions: bool = True):
    """Scores pooled, per angle, per-step errors and predictions of every model on a source.

    Parameters
    ----------
    models
        Trained surrogates.
    source
        Label of the source (``bench`` or ``experiment`` for the test recordings, ``fea``,
        ``bench-truth``).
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
        prediction frames. Nothing is pooled when no angle of ``df`` is held out. A model
        with an interval (:meth:`studies.surrogates.Surrogate.predict_interval`) adds
        ``{axis}_lo_mm`` and ``{axis}_hi_mm`` to its predictions.
    """
    X, Y, T, keys = sequences_of(df, y_cols)
    out: tuple[list, list, list, list] = ([], [], [], [])
    for m in models:
        P, lo, hi = m.predict_interval(X, T, Y)
        _add(out, _scored(m.name, source, keys, X, T, Y, P, fold, keep_predictions, lo,
                           hi))
    return out


def score_reference(name: str, source: str, target: pd.DataFrame, reference: pd.DataFrame,
                    fold: Fold | None = None, keep_predictions: bool = True):
    """Score a table that is not a model (the nominal FEA, the calibrated FEA, the bench
    truth) against a source, as :func:`score_source` scores a model.

    ``target`` and ``reference`` are tidy tables over the same angles, sequences and steps;
    ``reference``'s tip is the "prediction" of a row named ``name``.
    """
    X, Y, T, keys = sequences_of(target)
    _, P, _, ref_keys = sequences_of(reference)
    if ref_keys != keys or any(len(p) != len(y) for p, y in zip(P, Y, strict=True)):
        raise ValueError(f"{name}: the reference table does not cover the {source} table's "
                         "angles, sequences and steps")
    out: tuple[list, list, list, list] = ([], [], [], [])
    _add(out, _scored(name, source, keys, X, T, Y, P, fold, keep_predictions))
    return out


def _add(out: tuple, part: tuple) -> None:
    for acc, new in zip(out, part, strict=True):
        acc += new


def _scored(name: str, source: str, keys: list, X: list, T: list, Y: list, P: list,
            fold: Fold | None, keep_predictions: bool, lo: list | None = None,
            hi: list | None = None):
    """The four outputs of :func:`score_source` for one model's predictions ``P`` of the
    sequences ``keys`` (inputs ``X``, times ``T``, targets ``Y``; bands ``lo``/``hi``)."""
    thetas = np.array([k[0] for k in keys])
    held = np.ones(len(keys), bool) if fold is None or fold.heldout_thetas_deg is None else \
        np.isin(thetas, fold.heldout_thetas_deg)
    pooled, by_theta, preds = [], [], []

    def rows(idx, **extra) -> list[dict]:
        def pick(arrays):
            return None if arrays is None else [arrays[i] for i in idx]

        return score_rows(name, source, pick(Y), pick(P), pick(lo), pick(hi), **extra)

    if held.any():
        pooled += rows(np.flatnonzero(held))
    for theta in np.unique(thetas):
        extra = {} if fold is None else {
            "distance_deg": nearest_distance_deg(float(theta), fold.train_thetas_deg)}
        by_theta += rows(np.flatnonzero(thetas == theta), theta_deg=float(theta), **extra)
    err = np.abs(np.concatenate(Y) - np.concatenate(P))
    th = np.concatenate([np.full(len(y), t) for y, t in zip(Y, thetas, strict=True)])
    errors = [pd.DataFrame({"model": name, "source": source, "theta_deg": th,
                            **{f"abs_error_{a}_mm": err[:, i] for i, a in enumerate(AXES)}})]
    if keep_predictions:
        for k, ((theta, sid), x, t, y, p) in enumerate(zip(keys, X, T, Y, P, strict=True)):
            band = {} if lo is None else {
                **{f"{a}_lo_mm": lo[k][:, i] for i, a in enumerate(AXES)},
                **{f"{a}_hi_mm": hi[k][:, i] for i, a in enumerate(AXES)}}
            preds.append(pd.DataFrame({
                "model": name, "source": source, "theta_deg": theta, "sequence_id": sid,
                "time_s": t, "pressure_mpa": x[:, 0],
                **{f"{a}_mm": y[:, i] for i, a in enumerate(AXES)},
                **{f"{a}_pred_mm": p[:, i] for i, a in enumerate(AXES)}, **band}))
    return pooled, by_theta, errors, preds
