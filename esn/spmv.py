"""``out += W @ x`` for a fixed CSR matrix without scipy's per-call dispatch.

The reservoir update calls a sparse matrix-vector product once per time step; for the twin's
N = 2065 at 0.1 % density the product itself is ~4000 multiply-adds, less than the ~30 us that
``W @ x`` spends in scipy's Python dispatch. This module calls scipy's compiled CSR kernels
(``scipy.sparse._sparsetools``, the functions ``W @ x`` ends in) directly, accumulating into a
caller-owned output. If a future scipy moves them, it falls back to the public ``W @ x``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse

try:
    from scipy.sparse import _sparsetools
except ImportError:  # pragma: no cover - scipy without the private module
    _sparsetools = None

__all__ = ["CSRKernel"]


class CSRKernel:
    """Accumulating products with one CSR matrix.

    Parameters
    ----------
    W : scipy sparse matrix or array, shape (M, N)
        Converted to CSR with sorted indices; its dtype is the dtype of every operand.

    Attributes
    ----------
    source : the matrix passed in (to tell whether a cached kernel is still current)
    """

    def __init__(self, W: scipy.sparse.sparray) -> None:
        self.source = W
        W = scipy.sparse.csr_array(W)
        W.sort_indices()
        self.W = W
        self.m, self.n = W.shape
        self._args = (W.indptr, W.indices, W.data)

    def add_matvec(self, x: np.ndarray, out: np.ndarray) -> None:
        """``out += W @ x`` for x (N,) and a C-contiguous out (M,), both in W's dtype."""
        if _sparsetools is None:  # pragma: no cover
            out += self.W @ x
            return
        _sparsetools.csr_matvec(self.m, self.n, *self._args, x, out)

    def add_matmat(self, X: np.ndarray, out: np.ndarray) -> None:
        """``out += W @ X`` for C-contiguous X (N, b) and out (M, b), in W's dtype."""
        if _sparsetools is None:  # pragma: no cover
            out += self.W @ X
        elif X.shape[1] == 1:  # the single-vector kernel is ~3x faster than matvecs with b=1
            _sparsetools.csr_matvec(self.m, self.n, *self._args, X.ravel(), out.ravel())
        else:
            b = X.shape[1]
            _sparsetools.csr_matvecs(self.m, self.n, b, *self._args, X.ravel(), out.ravel())
