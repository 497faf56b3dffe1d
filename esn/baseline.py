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
from esn.sequences import as_sequences, check_pairs

__all__ = ["WindowedLinear"]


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
        T, d = u.shape
        Z = np.zeros((T, int(self.intercept) + self.window * d))
        off = int(self.intercept)
        Z[:, :off] = 1.0
        for k in range(min(self.window, T)):  # lags beyond the start stay 0 (at rest)
            Z[k:, off + k * d : off + (k + 1) * d] = u[: T - k]
        return Z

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

    def predict(self, X_list: np.ndarray | Sequence[np.ndarray]) -> list[np.ndarray]:
        """List of (T_i, n_out) predictions."""
        check_is_fitted(self, "coef_")
        X = as_sequences(X_list, "X_list", np.float64)
        if X[0].shape[1] != self.n_inputs_:
            raise ValueError(
                f"X_list has {X[0].shape[1]} features, the model was fitted with {self.n_inputs_}"
            )
        return [self._lagged(x) @ self.coef_.T for x in X]

