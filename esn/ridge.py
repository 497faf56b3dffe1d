"""Ridge regression for readouts: normal equations accumulated per block of rows.

``W_out = Y^T Z (Z^T Z + ridge I)^-1``, solved with a symmetric positive-definite solve (no
explicit inverse). When there are fewer rows than features (e.g. N = 10 000 units on 1128
steps) the same solution is computed from the ``rows x rows`` kernel matrix instead
(``W_out = Y^T (Z Z^T + ridge I)^-1 Z``, the push-through identity), which is far cheaper.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

__all__ = ["RidgeAccumulator", "solve_ridge"]

_FOLD_ELEMENTS = 8_000_000  # buffered feature values before folding into the Gram matrix


def solve_ridge(gram: np.ndarray, rhs: np.ndarray, ridge: float) -> np.ndarray:
    """Solve ``(gram + ridge I) W = rhs`` for a symmetric positive semi-definite ``gram``.

    Parameters
    ----------
    gram : ndarray, shape (m, m)
    rhs : ndarray, shape (m, k)
    ridge : float
        Tikhonov parameter, >= 0. With 0 the minimum-norm least-squares solution is returned.

    Returns
    -------
    ndarray, shape (m, k)
    """
    if ridge < 0.0 or not np.isfinite(ridge):
        raise ValueError(f"ridge must be a finite number >= 0, got {ridge!r}")
    if ridge == 0.0:
        return scipy.linalg.lstsq(gram, rhs)[0]
    a = gram + ridge * np.eye(gram.shape[0], dtype=gram.dtype)
    return scipy.linalg.solve(a, rhs, assume_a="pos", overwrite_a=True)


class RidgeAccumulator:
    """Accumulates a ridge readout over blocks of rows, then solves once.

    Blocks are added with :meth:`add` and buffered; buffered rows are folded into
    ``Z^T Z`` and ``Y^T Z`` (float64) in large groups, so many small blocks cost one big matrix
    product. If, at :meth:`solve`, fewer rows than features were seen, nothing was folded and the
    dual (kernel) form is solved instead.

    Parameters
    ----------
    n_features : int
        Width F of the feature rows z.
    n_outputs : int
        Width of the target rows y.
    """

    def __init__(self, n_features: int, n_outputs: int) -> None:
        self.n_features = n_features
        self.n_outputs = n_outputs
        self.n_rows = 0
        self._blocks: list[tuple[np.ndarray, np.ndarray]] = []
        self._buffered = 0
        self._zz: np.ndarray | None = None
        self._yz: np.ndarray | None = None

    def add(self, Z: np.ndarray, Y: np.ndarray) -> None:
        """Add rows ``Z`` (n, F) with targets ``Y`` (n, n_outputs)."""
        if Z.shape[0] == 0:
            return
        self.n_rows += Z.shape[0]
        self._blocks.append((Z, Y))
        self._buffered += Z.shape[0]
        if self.n_rows >= self.n_features and self._buffered * self.n_features > _FOLD_ELEMENTS:
            self._fold()

    def _fold(self) -> None:
        if not self._blocks:
            return
        if self._zz is None:
            self._zz = np.zeros((self.n_features, self.n_features))
            self._yz = np.zeros((self.n_outputs, self.n_features))
        Z, Y = self._stacked()
        self._zz += Z.T @ Z
        self._yz += Y.T @ Z
        self._blocks, self._buffered = [], 0

    def _stacked(self) -> tuple[np.ndarray, np.ndarray]:
        Z = np.concatenate([z for z, _ in self._blocks]).astype(np.float64, copy=False)
        Y = np.concatenate([y for _, y in self._blocks]).astype(np.float64, copy=False)
        return Z, Y

    def solve(self, ridge: float) -> np.ndarray:
        """The readout ``W_out``, shape (n_outputs, F), float64."""
        if self.n_rows == 0:
            raise ValueError("no training rows: every sequence is shorter than the washout")
        if self.n_rows < self.n_features:
            Z, Y = self._stacked()
            return (Z.T @ solve_ridge(Z @ Z.T, Y, ridge)).T
        self._fold()
        return solve_ridge(self._zz, self._yz.T, ridge).T
