"""Recursive least squares with directional forgetting, for adapting a linear readout online.

With ``forgetting`` lambda = 1, a prior ``W_0`` and prior precision ``delta`` the weights after
samples (z_1, y_1) .. (z_n, y_n) are exactly the ridge solution

    W = (Y^T Z + delta W_0^T)^T (Z^T Z + delta I)^-1,

so from ``W_0 = 0`` they equal the batch readout fit ``Y^T Z (Z^T Z + delta I)^-1``.

With lambda < 1, plain exponential forgetting would inflate the inverse information matrix P
in *every* direction, also in those the data never excites (a reservoir driven by one pressure
signal spans few directions), where P would grow without bound ("covariance wind-up") and make
later updates explode. The forgetting is therefore *directional* (Kulhavy 1987; Bittanti,
Bolzern & Campi 1990): old information is discounted only along the direction of the new
sample, information update ``P^-1 <- P^-1 + beta z z^T`` with
``beta = lambda - (1 - lambda) / (z^T P z)``. A direction that is excited again and again has a
memory of about 1 / (1 - lambda) samples; a direction never excited keeps its prior.

One update costs one symmetric matrix-vector product and one symmetric rank-1 update (BLAS
``dsymv`` / ``dsyr`` on the lower triangle), O(n_features^2).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import blas

__all__ = ["RecursiveLeastSquares"]


class RecursiveLeastSquares:
    """RLS with directional forgetting for ``y = W z`` (several outputs share one P).

    Parameters
    ----------
    weights : ndarray, shape (n_out, n_features)
        Initial weights W_0 (the prior), float64. Updated **in place**, so passing a model's
        readout array adapts that model.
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
        self._P = np.asfortranarray(np.eye(weights.shape[1]) / delta)  # lower triangle used
        self.n_updates = 0

    @property
    def P(self) -> np.ndarray:
        """The inverse information matrix, shape (n_features, n_features) (a full copy)."""
        lower = np.tril(self._P)
        return lower + np.tril(lower, -1).T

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
        pz = blas.dsymv(1.0, self._P, z, lower=1)
        r = float(z @ pz)
        self.n_updates += 1
        if r <= 0.0:  # z = 0: nothing to learn
            return error
        beta = self.forgetting - (1.0 - self.forgetting) / r
        gain = 1.0 + beta * r  # = lambda (1 + r) > 0
        self.weights += np.outer(error, pz / gain)
        self._P = blas.dsyr(-beta / gain, pz, lower=1, a=self._P, overwrite_a=1)
        return error
