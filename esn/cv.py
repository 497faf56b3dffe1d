"""k-fold cross-validation by sequence: whole sequences go to the training or the validation
side of a fold, never parts of one (the steps of a sequence are not independent)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from esn.estimator import ParamsMixin, clone
from esn.metrics import nrmse, rmse
from esn.sequences import as_sequences, check_pairs
from esn.warmstart import after_warmup, warmup_of

__all__ = ["CVResult", "cross_validate", "kfold_sequences"]


def kfold_sequences(
    n_sequences: int, n_folds: int = 5, *, seed: int = 0
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Shuffled k-fold split of sequence indices.

    Returns
    -------
    list of (train_indices, validation_indices), one per fold; the validation sets partition
    ``range(n_sequences)`` into folds whose sizes differ by at most one.
    """
    if not isinstance(n_folds, int | np.integer) or not 2 <= n_folds <= n_sequences:
        raise ValueError(
            f"n_folds must be an integer in [2, n_sequences={n_sequences}], got {n_folds!r}"
        )
    perm = np.random.default_rng(seed).permutation(n_sequences)
    folds = np.array_split(perm, n_folds)
    return [
        (np.sort(np.concatenate(folds[:k] + folds[k + 1 :])), np.sort(val))
        for k, val in enumerate(folds)
    ]


@dataclass(frozen=True)
class CVResult:
    """Validation errors of a cross-validation.

    Attributes
    ----------
    rmse, nrmse : ndarray (n_folds, n_out)
        Per fold and output column (RMSE in the targets' units).
    """

    rmse: np.ndarray
    nrmse: np.ndarray

    def mean(self, metric: str = "rmse") -> float:
        """Mean over folds and outputs of ``"rmse"`` or ``"nrmse"``."""
        if metric not in ("rmse", "nrmse"):
            raise ValueError(f"metric must be 'rmse' or 'nrmse', got {metric!r}")
        return float(np.mean(getattr(self, metric)))


def cross_validate(
    model: ParamsMixin,
    X_list: np.ndarray | Sequence[np.ndarray],
    Y_list: np.ndarray | Sequence[np.ndarray],
    *,
    n_folds: int = 5,
    seed: int = 0,
    warmup: int = 0,
) -> CVResult:
    """Fit a clone of ``model`` on each fold's training sequences, score its validation ones.

    Parameters
    ----------
    model : estimator with fit(X_list, Y_list) and predict(X_list) -> list
    X_list, Y_list : lists of (T_i, n_in) / (T_i, n_out) arrays
    n_folds : int
        Number of folds, in [2, number of sequences].
    seed : int
        Seed of the fold assignment.
    warmup : int
        Measured steps K a validation run starts from (``predict(..., warmup=...)``, see
        :mod:`esn.warmstart`); the score covers the free run after them. 0: from rest, all
        steps scored.
    """
    X = as_sequences(X_list, "X_list", np.float64)
    Y = as_sequences(Y_list, "Y_list", np.float64)
    check_pairs(X, Y)
    errs, nerrs = [], []
    for train, val in kfold_sequences(len(X), n_folds, seed=seed):
        fitted = clone(model).fit([X[i] for i in train], [Y[i] for i in train])
        y_val = [Y[i] for i in val]
        x_val = [X[i] for i in val]
        if warmup:
            pred = after_warmup(fitted.predict(x_val, warmup=warmup_of(y_val, warmup)), warmup)
            y_val = after_warmup(y_val, warmup)
        else:
            pred = fitted.predict(x_val)
        errs.append(rmse(y_val, pred))
        nerrs.append(nrmse(y_val, pred))
    return CVResult(rmse=np.array(errs), nrmse=np.array(nerrs))
