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

    Blocks are added with :meth:`add`; :meth:`solve` returns the readout. While the number of
    rows seen stays below the number of features the blocks are kept and solved in the dual
    (kernel) form; beyond that they are folded into ``Z^T Z`` and ``Y^T Z`` (float64).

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
        self._zz: np.ndarray | None = None
        self._yz: np.ndarray | None = None

    def add(self, Z: np.ndarray, Y: np.ndarray) -> None:
        """Add rows ``Z`` (n, F) with targets ``Y`` (n, n_outputs)."""
        if Z.shape[0] == 0:
            return
        self.n_rows += Z.shape[0]
        if self._zz is None:
            self._blocks.append((Z, Y))
            if self.n_rows < self.n_features:
                return
            self._zz = np.zeros((self.n_features, self.n_features))
            self._yz = np.zeros((self.n_outputs, self.n_features))
            blocks, self._blocks = self._blocks, []
        else:
            blocks = [(Z, Y)]
        for z, y in blocks:
            z64 = z.astype(np.float64, copy=False)
            self._zz += z64.T @ z64
            self._yz += y.astype(np.float64, copy=False).T @ z64

    def solve(self, ridge: float) -> np.ndarray:
        """The readout ``W_out``, shape (n_outputs, F), float64."""
        if self.n_rows == 0:
            raise ValueError("no training rows: every sequence is shorter than the washout")
        if self._zz is not None:
            return solve_ridge(self._zz, self._yz.T, ridge).T
        Z = np.concatenate([z for z, _ in self._blocks]).astype(np.float64, copy=False)
        Y = np.concatenate([y for _, y in self._blocks]).astype(np.float64, copy=False)
        return (Z.T @ solve_ridge(Z @ Z.T, Y, ridge)).T
