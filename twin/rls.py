"""Recursive least squares with exponential forgetting, for adapting a linear readout online.

After samples (z_1, y_1) .. (z_n, y_n) the weights minimise

    sum_i lambda^(n - i) |y_i - W z_i|^2  +  lambda^n delta |W - W_0|_F^2,

so with ``forgetting`` lambda = 1, a prior ``W_0 = 0`` and ``delta`` equal to a ridge parameter
they are exactly the batch ridge solution ``Y^T Z (Z^T Z + delta I)^-1``. With lambda < 1 old
samples fade with a memory of about 1 / (1 - lambda) samples.

Forgetting inflates the inverse information matrix P in every direction, also in those the data
never excites (a reservoir driven by one pressure signal spans few directions), where it would
grow without bound ("covariance wind-up") and make later updates explode. The inflation is
therefore capped: P is never inflated beyond the trace it started with, i.e. the twin never
becomes less certain than its prior. One update costs one symmetric matrix-vector product and
one symmetric rank-1 update (BLAS ``dsymv`` / ``dsyr`` on the lower triangle), O(n_features^2).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import blas

__all__ = ["RecursiveLeastSquares"]

_RESCALE_AT = 1e8  # fold the scalar factor of P back into the matrix beyond this


class RecursiveLeastSquares:
    """Exponentially weighted RLS for ``y = W z`` (several outputs share one P).

    Parameters
    ----------
    weights : ndarray, shape (n_out, n_features)
        Initial weights W_0 (the prior). Updated **in place**, so passing a model's readout
        array adapts that model.
    forgetting : float
        lambda in (0, 1]; 1 keeps every sample with equal weight.
    delta : float
        Prior precision (> 0): the ridge weight pulling W towards W_0; P starts as I / delta.

    Attributes
    ----------
    weights : ndarray, shape (n_out, n_features)
    n_updates : int
    """

    def __init__(self, weights: np.ndarray, *, forgetting: float = 0.999, delta: float = 1.0):
        if not 0.0 < forgetting <= 1.0:
            raise ValueError(f"forgetting must be in (0, 1], got {forgetting!r}")
        if not delta > 0.0:
            raise ValueError(f"delta must be > 0, got {delta!r}")
        if weights.ndim != 2 or weights.dtype != np.float64:
            raise ValueError(
                f"weights must be a float64 array of shape (n_out, n_features), got "
                f"{weights.dtype} {weights.shape}"
            )
        self.weights = weights
        self.forgetting = float(forgetting)
        self.delta = float(delta)
        n = weights.shape[1]
        self._P = np.asfortranarray(np.eye(n) / delta)  # lower triangle is authoritative
        self._scale = 1.0  # P = _scale * _P
        self._trace = n / delta  # trace of _P
        self._trace_cap = n / delta
        self.n_updates = 0

    @property
    def P(self) -> np.ndarray:
        """The current inverse information matrix, shape (n_features, n_features) (a copy)."""
        lower = np.tril(self._P)
        return self._scale * (lower + np.tril(lower, -1).T)

    def update(self, z: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Take one sample; return the a-priori error ``y - W z`` (before the update).

        Parameters
        ----------
        z : ndarray, shape (n_features,)
            Readout input (e.g. ``model.features(state, u)``).
        y : ndarray, shape (n_out,)
            Target (e.g. the measured tip in mm).
        """
        z = np.asarray(z, dtype=np.float64)
        error = np.asarray(y, dtype=np.float64) - self.weights @ z
        inflate = min(1.0 / self.forgetting, self._trace_cap / (self._scale * self._trace))
        if inflate > 1.0:
            self._scale *= inflate
        pz_tilde = blas.dsymv(1.0, self._P, z, lower=1)
        pz = self._scale * pz_tilde
        denom = 1.0 + float(z @ pz)
        self.weights += np.outer(error, pz / denom)
        coef = -self._scale / denom
        self._P = blas.dsyr(coef, pz_tilde, lower=1, a=self._P, overwrite_a=1)
        self._trace += coef * float(pz_tilde @ pz_tilde)
        if self._scale > _RESCALE_AT:
            self._P *= self._scale
            self._trace = float(np.trace(self._P))
            self._scale = 1.0
        self.n_updates += 1
        return error
