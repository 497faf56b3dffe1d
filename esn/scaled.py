"""Standardised inputs and outputs around any sequence model.

Real recordings come in their own units (pressures 0..7, positions in cm). Reservoir and
regularisation settings mean the same thing on every rig once each input and output column is
standardised with the training sequences' mean and standard deviation::

    u' = (u - u_mean) / u_scale,   y = y_mean + y_scale * model(u')

>>> import numpy as np
>>> from esn import ARX
>>> u = np.linspace(0, 7, 50)[:, None]; y = 100 + 3 * u
>>> m = Standardized(ARX(na=1, nb=1)).fit([u], [y])
>>> bool(np.allclose(m.predict([u], warmup=[y[:1]])[0], y))
True
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Self

import numpy as np

from esn.estimator import ParamsMixin, RegressorMixin, check_is_fitted, clone
from esn.sequences import as_sequences, check_pairs
from esn.warmstart import check_warmup

__all__ = ["Standardized", "column_moments"]


def column_moments(seqs: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Pooled column mean and standard deviation (1 where a column is constant)."""
    stacked = np.concatenate(seqs)
    scale = stacked.std(axis=0)
    return stacked.mean(axis=0), np.where(scale > 0, scale, 1.0)


class Standardized(ParamsMixin, RegressorMixin):
    """A model fitted and run on standardised inputs and outputs (module docstring).

    Parameters
    ----------
    estimator : estimator
        Unfitted template; :meth:`fit` trains a clone on the standardised data.

    Attributes
    ----------
    estimator_ : estimator
        The fitted inner model (works in standardised units).
    x_mean_, x_scale_ : ndarray (n_in,)
        Input standardisation, in the inputs' units.
    y_mean_, y_scale_ : ndarray (n_out,)
        Output standardisation, in the outputs' units.
    n_inputs_, n_outputs_ : int
    """

    def __init__(self, estimator: Any) -> None:
        self.estimator = estimator

    def fit(
        self,
        X_list: np.ndarray | Sequence[np.ndarray],
        Y_list: np.ndarray | Sequence[np.ndarray],
    ) -> Self:
        """Standardise with the training sequences' moments and fit the inner model."""
        X = as_sequences(X_list, "X_list", np.float64)
        Y = as_sequences(Y_list, "Y_list", np.float64)
        check_pairs(X, Y)
        self.x_mean_, self.x_scale_ = column_moments(X)
        self.y_mean_, self.y_scale_ = column_moments(Y)
        self.n_inputs_, self.n_outputs_ = X[0].shape[1], Y[0].shape[1]
        self.estimator_ = clone(self.estimator).fit(self._x(X), self._y(Y))
        return self

    def _x(self, X: list[np.ndarray]) -> list[np.ndarray]:
        return [(x - self.x_mean_) / self.x_scale_ for x in X]

    def _y(self, Y: list[np.ndarray]) -> list[np.ndarray]:
        return [(y - self.y_mean_) / self.y_scale_ for y in Y]

    def predict(
        self, X_list: np.ndarray | Sequence[np.ndarray], *,
        warmup: np.ndarray | Sequence[np.ndarray] | None = None,
    ) -> list[np.ndarray]:
        """Predictions in the outputs' units; ``warmup`` as in :mod:`esn.warmstart`."""
        check_is_fitted(self, "estimator_")
        X = as_sequences(X_list, "X_list", np.float64)
        W = check_warmup(warmup, [len(x) for x in X], self.n_outputs_)
        kwargs = {} if W is None else {"warmup": self._y(W)}
        pred = self.estimator_.predict(self._x(X), **kwargs)
        return [self.y_mean_ + self.y_scale_ * p for p in pred]

    # ------------------------------------------------------------------ online use
    def initial_state(self) -> Any:
        """The inner model's initial state."""
        check_is_fitted(self, "estimator_")
        return self.estimator_.initial_state()

    def warm_state(self, u_warm: np.ndarray, y_warm: np.ndarray) -> Any:
        """The inner model's state after a warm-up on measured (K, n_in) / (K, n_out) data."""
        check_is_fitted(self, "estimator_")
        u = (np.asarray(u_warm, dtype=np.float64) - self.x_mean_) / self.x_scale_
        y = (np.asarray(y_warm, dtype=np.float64) - self.y_mean_) / self.y_scale_
        return self.estimator_.warm_state(u, y)

    def step(self, state: Any, u: np.ndarray) -> tuple[Any, np.ndarray]:
        """One free-running step; returns (new inner state, y (n_out,) in the outputs' units)."""
        check_is_fitted(self, "estimator_")
        u = (np.asarray(u, dtype=np.float64) - self.x_mean_) / self.x_scale_
        state, y = self.estimator_.step(state, u)
        return state, self.y_mean_ + self.y_scale_ * y
