"""One model per output axis, each with its own hyperparameters (the SPA study's Table 1)."""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Self

import numpy as np
import scipy.linalg

from esn.estimator import ParamsMixin, RegressorMixin, check_is_fitted, clone
from esn.model import ESN, ESNState
from esn.sequences import as_sequences, check_pairs
from esn.warmstart import check_warmup

__all__ = ["PerAxisESN"]

# The SPA study's optimised per-axis hyperparameters (x / y / z): its Table 1, quoted in the
# project's shared reference notes (shared/ref/paper-numbers.md, outside this repository).
_TABLE1 = {
    "n_reservoir": (2065, 100, 100),
    "input_scaling": (1.0, 0.646784, 1.0),
    "feedback_scaling": (1.0, 0.30386, 1.0),
    "leak_rate": (1.0, 1.0, 1.0),
    "spectral_radius": (0.5, 0.550113, 0.855145),
    "sparsity": (0.999, 0.999, 0.999),
    "ridge": (10.0, 0.07043, 0.029732),
}


class PerAxisESN(ParamsMixin, RegressorMixin):
    """Output column k is predicted by its own :class:`ESN` ``estimators[k]``.

    Each model sees all inputs and feeds back only its own output. The interface is the ESN's:
    ``fit``/``predict``/``score`` on lists of sequences, and ``initial_state``/``step``/
    ``features`` for online use, where the state is a tuple of per-axis :class:`ESNState`.

    Parameters
    ----------
    estimators : sequence of ESN
        Unfitted templates, one per output column; :meth:`fit` trains clones of them.

    Attributes
    ----------
    estimators_ : list of ESN
        The fitted per-axis models (adapt ``estimators_[k].readout_`` for online learning).
    n_inputs_, n_outputs_ : int
    """

    def __init__(self, estimators: Sequence[ESN]) -> None:
        self.estimators = estimators

    @classmethod
    def paper_table1(cls, *, seed: int = 123, washout: int = 0, dtype: str = "float64") -> Self:
        """The SPA study's optimised x / y / z models (readout on [u; x], seed 123)."""
        models = [
            ESN(**{k: v[axis] for k, v in _TABLE1.items()}, seed=seed, washout=washout,
                dtype=dtype)
            for axis in range(3)
        ]
        return cls(models)

    def fit(
        self,
        X_list: np.ndarray | Sequence[np.ndarray],
        Y_list: np.ndarray | Sequence[np.ndarray],
    ) -> Self:
        """Fit ``estimators[k]`` (a clone) on output column k; returns self."""
        X = as_sequences(X_list, "X_list", np.float64)
        Y = as_sequences(Y_list, "Y_list", np.float64)
        check_pairs(X, Y)
        n_out = Y[0].shape[1]
        if len(self.estimators) != n_out:
            raise ValueError(
                f"estimators has {len(self.estimators)} models but Y_list has {n_out} columns"
            )
        self.estimators_ = [
            clone(est).fit(X, [y[:, k : k + 1] for y in Y])
            for k, est in enumerate(self.estimators)
        ]
        self.n_inputs_, self.n_outputs_ = X[0].shape[1], n_out
        return self

    def predict(
        self, X_list: np.ndarray | Sequence[np.ndarray], *,
        warmup: np.ndarray | Sequence[np.ndarray] | None = None,
    ) -> list[np.ndarray]:
        """List of (T_i, n_out) predictions, column k from model k.

        ``warmup`` (list of (K_i, n_out) measured outputs) warm-starts every axis model on its
        own column (:meth:`ESN.predict`).
        """
        check_is_fitted(self, "estimators_")
        X = as_sequences(X_list, "X_list", np.float64)
        W = check_warmup(warmup, [len(x) for x in X], self.n_outputs_)
        per_axis = [
            est.predict(X, warmup=None if W is None else [w[:, k : k + 1] for w in W])
            for k, est in enumerate(self.estimators_)
        ]
        return [np.hstack(cols) for cols in zip(*per_axis, strict=True)]

    def warm_state(self, u_warm: np.ndarray, y_warm: np.ndarray) -> tuple[ESNState, ...]:
        """Per-axis states after a teacher-forced warm-up (:meth:`ESN.warm_state`).

        Parameters
        ----------
        u_warm : (K, n_in) array
        y_warm : (K, n_out) array
            Measured outputs; column k warms model k.
        """
        check_is_fitted(self, "estimators_")
        y_warm = np.asarray(y_warm, dtype=np.float64).reshape(len(u_warm), self.n_outputs_)
        return tuple(est.warm_state(u_warm, y_warm[:, k : k + 1])
                     for k, est in enumerate(self.estimators_))


    def initial_state(self) -> tuple[ESNState, ...]:
        """Per-axis initial states."""
        check_is_fitted(self, "estimators_")
        return tuple(est.initial_state() for est in self.estimators_)

    def step(
        self, state: tuple[ESNState, ...], u: np.ndarray
    ) -> tuple[tuple[ESNState, ...], np.ndarray]:
        """One free-running step of every axis model; returns (new states, y (n_out,))."""
        check_is_fitted(self, "estimators_")
        stepped = [est.step(s, u) for est, s in zip(self.estimators_, state, strict=True)]
        return tuple(s for s, _ in stepped), np.concatenate([y for _, y in stepped])

    def astype(self, dtype: str) -> Self:
        """A copy whose per-axis models compute in ``dtype`` (`ESN.astype`)."""
        check_is_fitted(self, "estimators_")
        out = copy.copy(self)
        out.estimators_ = [est.astype(dtype) for est in self.estimators_]
        return out

    def features(self, state: tuple[ESNState, ...], u: np.ndarray) -> np.ndarray:
        """Concatenated per-axis features; ``readout_ @ features(state, u)`` is y."""
        check_is_fitted(self, "estimators_")
        return np.concatenate(
            [est.features(s, u) for est, s in zip(self.estimators_, state, strict=True)]
        )

    @property
    def readout_(self) -> np.ndarray:
        """Block-diagonal (n_out, sum of per-axis n_features) readout (a copy)."""
        check_is_fitted(self, "estimators_")
        return scipy.linalg.block_diag(*[est.readout_ for est in self.estimators_])
