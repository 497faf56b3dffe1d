"""Windowed linear regression: the output at step n from the inputs at steps n-w+1 .. n.

The electrostrictive study's baseline (window 20 for force, 30 for deflection). Inputs before
the start of a sequence count as zero, so every sequence is treated alike.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Self

import numpy as np

from esn.estimator import ParamsMixin, RegressorMixin, check_is_fitted
from esn.ridge import RidgeAccumulator
from esn.sequences import as_inputs, as_sequences, check_pairs
from esn.warmstart import check_warmup, fill_warmup

__all__ = ["WindowedLinear", "lag_matrix"]


def lag_matrix(a: np.ndarray, n_lags: int, first_lag: int = 0) -> np.ndarray:
    """Row n holds ``[a(n - first_lag); a(n - first_lag - 1); ...]``, ``n_lags`` blocks.

    Parameters
    ----------
    a : (T, d) array
    n_lags : int
        Number of lagged copies, >= 0.
    first_lag : int
        Lag of the first block (0: the current step).

    Returns
    -------
    (T, n_lags * d) array; values from before the start of the sequence are 0 (at rest).
    """
    T, d = a.shape
    Z = np.zeros((T, n_lags * d))
    for k in range(n_lags):
        lag = first_lag + k
        if lag < T:
            Z[lag:, k * d : (k + 1) * d] = a[: T - lag]
    return Z


class WindowedLinear(ParamsMixin, RegressorMixin):
    """Linear regression on a sliding window of past inputs.

    Parameters
    ----------
    window : int
        Number of input steps used, >= 1 (1 = the current input only).
    ridge : float
        Ridge regularisation, >= 0 (0 = ordinary least squares, minimum-norm solution).
    intercept : bool
        Fit a constant term.

    Attributes
    ----------
    coef_ : ndarray (n_out, intercept + window * n_in)
        Weights on [1?; u(n); u(n-1); ...; u(n-w+1)].
    n_inputs_, n_outputs_ : int
    """

    def __init__(self, *, window: int = 20, ridge: float = 0.0, intercept: bool = True) -> None:
        self.window = window
        self.ridge = ridge
        self.intercept = intercept

    def _lagged(self, u: np.ndarray) -> np.ndarray:
        lags = lag_matrix(u, self.window)
        return np.hstack([np.ones((len(u), 1)), lags]) if self.intercept else lags

    def fit(
        self,
        X_list: np.ndarray | Sequence[np.ndarray],
        Y_list: np.ndarray | Sequence[np.ndarray],
    ) -> Self:
        """Least-squares fit on all steps of all sequences; returns self."""
        if not isinstance(self.window, int | np.integer) or self.window < 1:
            raise ValueError(f"window must be an integer >= 1, got {self.window!r}")
        X = as_sequences(X_list, "X_list", np.float64)
        Y = as_sequences(Y_list, "Y_list", np.float64)
        check_pairs(X, Y)
        self.n_inputs_, self.n_outputs_ = X[0].shape[1], Y[0].shape[1]
        acc = RidgeAccumulator(int(self.intercept) + self.window * self.n_inputs_, self.n_outputs_)
        for x, y in zip(X, Y, strict=True):
            acc.add(self._lagged(x), y)
        self.coef_ = acc.solve(self.ridge)
        return self

    def predict(
        self, X_list: np.ndarray | Sequence[np.ndarray], *,
        warmup: np.ndarray | Sequence[np.ndarray] | None = None,
    ) -> list[np.ndarray]:
        """List of (T_i, n_out) predictions.

        The model has no output state: a ``warmup`` (list of (K_i, n_out) measured outputs,
        :mod:`esn.warmstart`) only fills the first K_i rows with the measured values.
        """
        check_is_fitted(self, "coef_")
        X = as_inputs(X_list, self.n_inputs_)
        W = check_warmup(warmup, [len(x) for x in X], self.n_outputs_)
        return fill_warmup([self._lagged(x) @ self.coef_.T for x in X], W)

