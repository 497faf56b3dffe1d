"""Cross-validation of a linear readout from per-fold normal equations (one reservoir run).

Without output feedback the reservoir states depend on the inputs only, so every fold's
training and validation features come from one run over all sequences. With the per-fold sums
``ZZ = Z^T Z``, ``YZ = Y^T Z``, ``YY = sum y^2`` and the row count n (from
:meth:`esn.model.ESN.normal_equations`), fold f's readout and validation error are::

    W_f   = solve(sum_{g != f} ZZ_g + ridge I, sum_{g != f} YZ_g^T)^T
    SSE_f = YY_f - 2 sum(W_f * YZ_f, axis=1) + diag(W_f ZZ_f W_f^T)

and RMSE_f = sqrt(SSE_f / n_f) per output, the value :func:`esn.cv.cross_validate` computes
from predictions (pooled over the fold's sequences), at the cost of solves instead of runs.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.linalg

__all__ = ["fold_readout", "gram_cv_rmse"]


def fold_readout(equations: Sequence[list], fold: int, ridge: float) -> np.ndarray:
    """Readout (n_out, F) trained on every group but ``fold``."""
    zz = sum(eq[0] for k, eq in enumerate(equations) if k != fold)
    yz = sum(eq[1] for k, eq in enumerate(equations) if k != fold)
    a = zz + ridge * np.eye(zz.shape[0])
    return scipy.linalg.solve(a, yz.T, assume_a="pos", overwrite_a=True).T


def gram_cv_rmse(
    equations: Sequence[list], ridges: Sequence[float], y_scale: np.ndarray | None = None,
    folds: Sequence[int] | None = None,
) -> np.ndarray:
    """Mean over folds and outputs of the validation RMSE, for each ridge.

    One symmetric eigendecomposition per fold serves every ridge value (it is the cost: an
    N = 1000 reservoir takes ~0.4 s per fold on one idle core).

    Parameters
    ----------
    equations : list, per fold, of [ZZ (F, F), YZ (n_out, F), YY (n_out,), rows]
    ridges : sequence of float
        Ridge values to score, each > 0.
    y_scale : (n_out,) array, optional
        Output scale: errors of standardised outputs times ``y_scale`` are in the outputs'
        units.
    folds : sequence of int, optional
        Score only these folds (a cheaper, noisier estimate); default all.

    Returns
    -------
    ndarray (len(ridges),)
    """
    ridges = np.asarray(ridges, dtype=np.float64)
    total_zz = sum(eq[0] for eq in equations)
    total_yz = sum(eq[1] for eq in equations)
    rmse = []  # per fold: (n_ridges, n_out)
    for f, (zz, yz, yy, n) in enumerate(equations):
        if n == 0 or (folds is not None and f not in folds):
            continue
        lam, V = scipy.linalg.eigh(total_zz - zz)
        B = V.T @ (total_yz - yz).T  # (F, n_out)
        P = yz @ V  # (n_out, F)
        Q = V.T @ zz @ V  # (F, F)
        d = 1.0 / (np.maximum(lam, 0.0)[None, :] + ridges[:, None])  # (n_ridges, F)
        DB = d[:, :, None] * B[None]  # (n_ridges, F, n_out): W^T in the eigenbasis
        cross = np.einsum("of,rfo->ro", P, DB)
        quad = np.einsum("rfo,fg,rgo->ro", DB, Q, DB, optimize=True)
        sse = yy[None, :] - 2.0 * cross + quad
        rmse.append(np.sqrt(np.maximum(sse, 0.0) / n))
    err = np.array(rmse)  # (n_folds, n_ridges, n_out)
    if y_scale is not None:
        err = err * y_scale
    return err.mean(axis=(0, 2))
