"""Linear ARX model: the next output from past outputs and inputs, by least squares.

For inputs u(n) (n_in,) and outputs y(n) (n_out,)::

    y(n) = c + sum_{i=1..na} A_i y(n-i) + sum_{j=0..nb-1} B_j u(n-j)

(the linear-Koopman / delay-embedding kind; ``nb`` input lags include the current input).
``fit`` solves for ``coef_ = [c, A_1 .. A_na, B_0 .. B_nb-1]`` by (ridge) least squares on
every step n >= max(na, nb - 1) of every sequence, where all lags lie inside the sequence.
``predict`` runs free: the model's own outputs fill the output lags. Values from before the
start of a sequence count as 0, unless a warm-up (:mod:`esn.warmstart`) gives the measured
outputs of the first K steps; with K >= max(na, nb - 1) no pre-start value is used.

>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> u = rng.normal(size=(200, 1)); y = np.zeros((200, 1))
>>> for n in range(1, 200):
...     y[n] = 0.8 * y[n - 1] + 0.5 * u[n] + 0.1
>>> m = ARX(na=1, nb=1).fit([u], [y])
>>> np.round(m.coef_, 6).tolist()
[[0.1, 0.8, 0.5]]
>>> bool(np.allclose(m.predict([u], warmup=[y[:1]])[0], y))
True
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple, Self

import numpy as np

from esn.baseline import lag_matrix
from esn.cv import cross_validate
from esn.estimator import ParamsMixin, RegressorMixin, check_is_fitted
from esn.ridge import RidgeAccumulator
from esn.sequences import as_inputs, as_sequences, check_pairs
from esn.warmstart import check_warmup, fill_warmup

__all__ = ["ARX", "ARXState", "arx_lags_by_cv"]


class ARXState(NamedTuple):
    """What the next ARX step needs from the past.

    Attributes
    ----------
    y : ndarray (na, n_out)
        Past outputs, most recent first: y(n-1), ..., y(n-na).
    u : ndarray (nb - 1, n_in)
        Past inputs, most recent first: u(n-1), ..., u(n-nb+1).
    """

    y: np.ndarray
    u: np.ndarray


class ARX(ParamsMixin, RegressorMixin):
    """Linear autoregressive model with exogenous inputs (module docstring).

    Parameters
    ----------
    na : int
        Output lags, >= 1.
    nb : int
        Input lags including the current input, >= 1.
    ridge : float
        Ridge regularisation, >= 0 (0 = least squares, minimum-norm solution).
    intercept : bool
        Fit the constant c.

    Attributes
    ----------
    coef_ : ndarray (n_out, intercept + na * n_out + nb * n_in)
        Weights on [1?; y(n-1); ...; y(n-na); u(n); ...; u(n-nb+1)].
    n_inputs_, n_outputs_ : int
    """

    def __init__(
        self, *, na: int = 2, nb: int = 2, ridge: float = 0.0, intercept: bool = True
    ) -> None:
        self.na = na
        self.nb = nb
        self.ridge = ridge
        self.intercept = intercept

    @property
    def min_warmup(self) -> int:
        """Measured steps a warm-up needs so that no pre-start value is used."""
        return max(self.na, self.nb - 1)

    def _check_params(self) -> None:
        for name in ("na", "nb"):
            v = getattr(self, name)
            if not isinstance(v, int | np.integer) or isinstance(v, bool) or v < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
        if not (np.isfinite(self.ridge) and self.ridge >= 0):
            raise ValueError(f"ridge must be a finite number >= 0, got {self.ridge!r}")

    def _features(self, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        parts = [lag_matrix(y, self.na, first_lag=1), lag_matrix(u, self.nb)]
        if self.intercept:
            parts.insert(0, np.ones((len(u), 1)))
        return np.hstack(parts)

    def fit(
        self,
        X_list: np.ndarray | Sequence[np.ndarray],
        Y_list: np.ndarray | Sequence[np.ndarray],
    ) -> Self:
        """Least squares on the steps whose lags lie inside their sequence; returns self."""
        self._check_params()
        X = as_sequences(X_list, "X_list", np.float64)
        Y = as_sequences(Y_list, "Y_list", np.float64)
        check_pairs(X, Y)
        self.n_inputs_, self.n_outputs_ = X[0].shape[1], Y[0].shape[1]
        n_feat = int(self.intercept) + self.na * self.n_outputs_ + self.nb * self.n_inputs_
        acc = RidgeAccumulator(n_feat, self.n_outputs_)
        first = self.min_warmup
        for x, y in zip(X, Y, strict=True):
            acc.add(self._features(x, y)[first:], y[first:])
        if acc.n_rows == 0:
            raise ValueError(
                f"no training steps: every sequence is at most max(na, nb - 1) = {first} steps "
                "long; use shorter lags"
            )
        self.coef_ = acc.solve(self.ridge)
        return self

    # ------------------------------------------------------------------ prediction
    def _split(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(c (n_out,), A (n_out, na*n_out), B (n_out, nb*n_in)) views of ``coef_``."""
        off = int(self.intercept)
        c = self.coef_[:, 0] if off else np.zeros(self.n_outputs_)
        n_a = self.na * self.n_outputs_
        return c, self.coef_[:, off : off + n_a], self.coef_[:, off + n_a :]

    def predict(
        self, X_list: np.ndarray | Sequence[np.ndarray], *,
        warmup: np.ndarray | Sequence[np.ndarray] | None = None,
    ) -> list[np.ndarray]:
        """Free-running predictions, optionally after a warm-up on measured outputs.

        Parameters
        ----------
        X_list : (T, n_in) array or list of (T_i, n_in) arrays
        warmup : list of (K_i, n_out) arrays, optional
            Measured outputs of the first K_i steps (:mod:`esn.warmstart`); ideally
            K_i >= :attr:`min_warmup`.

        Returns
        -------
        list of (T_i, n_out) arrays; the first K_i rows are the warm-up values
        """
        check_is_fitted(self, "coef_")
        X = as_inputs(X_list, self.n_inputs_)
        W = check_warmup(warmup, [len(x) for x in X], self.n_outputs_)
        c, A, B = self._split()
        na, n_out = self.na, self.n_outputs_
        out = []
        for i, x in enumerate(X):
            k = 0 if W is None else len(W[i])
            drive = lag_matrix(x, self.nb) @ B.T + c  # (T, n_out) input part of every step
            y = np.zeros((na + len(x), n_out))  # row na + n holds y(n); rows < na: before start
            if k:
                y[na : na + k] = W[i]
            for n in range(k, len(x)):
                y[na + n] = drive[n] + A @ y[n : na + n][::-1].ravel()
            out.append(y[na:])
        return fill_warmup(out, W)

    # ------------------------------------------------------------------ online use
    def initial_state(self) -> ARXState:
        """At rest: all past outputs and inputs 0 (a new object each call)."""
        check_is_fitted(self, "coef_")
        return ARXState(np.zeros((self.na, self.n_outputs_)),
                        np.zeros((self.nb - 1, self.n_inputs_)))

    def step(self, state: ARXState, u: np.ndarray) -> tuple[ARXState, np.ndarray]:
        """One free-running step; returns (new state, y(n) (n_out,)). ``state`` is kept."""
        check_is_fitted(self, "coef_")
        u = np.asarray(u, dtype=np.float64).reshape(self.n_inputs_)
        c, A, B = self._split()
        y = c + A @ state.y.ravel() + B @ np.concatenate([u, state.u.ravel()])
        return self._push(state, u, y), y

    def _push(self, state: ARXState, u: np.ndarray, y: np.ndarray) -> ARXState:
        return ARXState(np.vstack([y, state.y[:-1]]), np.vstack([u, state.u])[: self.nb - 1])

    def warm_state(self, u_warm: np.ndarray, y_warm: np.ndarray) -> ARXState:
        """The state after K measured steps: their outputs and inputs fill the lags.

        Stepping on from it reproduces ``predict(X, warmup=[y_warm])`` from step K on.

        Parameters
        ----------
        u_warm : (K, n_in) array
        y_warm : (K, n_out) array
        """
        state = self.initial_state()
        u_warm = np.asarray(u_warm, dtype=np.float64).reshape(-1, self.n_inputs_)
        (y_warm,) = check_warmup([y_warm], [len(u_warm)], self.n_outputs_)
        if len(y_warm) != len(u_warm):
            raise ValueError(
                f"u_warm has {len(u_warm)} steps but y_warm has {len(y_warm)}; give the inputs "
                "and the measured outputs of the same warm-up steps"
            )
        for u, y in zip(u_warm, y_warm, strict=True):
            state = self._push(state, u, y)
        return state


def arx_lags_by_cv(
    X_list: Sequence[np.ndarray],
    Y_list: Sequence[np.ndarray],
    *,
    lags: Sequence[int] = (1, 2, 3, 4, 6, 8, 10),
    warmup: int = 10,
    n_folds: int = 5,
    seed: int = 0,
    ridge: float = 0.0,
) -> tuple[ARX, dict[tuple[int, int], float]]:
    """The ARX whose (na, nb) give the lowest cross-validated free-run RMSE, refitted on all.

    Every pair from ``lags`` x ``lags`` with max(na, nb - 1) <= ``warmup`` is scored by
    :func:`esn.cv.cross_validate` by sequence, each validation run warm-started on its first
    ``warmup`` measured steps and scored on the free run after them (mean over folds and
    outputs, in the outputs' units).

    Returns
    -------
    model : ARX
        The best lags, fitted on all sequences.
    scores : dict
        ``{(na, nb): CV RMSE}`` of every pair tried.
    """
    scores = {}
    for na in lags:
        for nb in lags:
            model = ARX(na=na, nb=nb, ridge=ridge)
            if model.min_warmup <= warmup:
                scores[(na, nb)] = cross_validate(model, X_list, Y_list, n_folds=n_folds,
                                                  seed=seed, warmup=warmup).mean()
    if not scores:
        raise ValueError(f"no lags in {tuple(lags)} fit a warm-up of {warmup} steps; "
                         "give lags <= warmup")
    na, nb = min(scores, key=scores.get)
    return ARX(na=na, nb=nb, ridge=ridge).fit(X_list, Y_list), scores
