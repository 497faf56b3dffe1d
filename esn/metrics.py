"""Error metrics per output axis, in the caller's units.

Each function takes the targets and the predictions as one (T, n_out) array or as lists of
such arrays (the sequences are pooled), and returns one value per output column.

>>> import numpy as np
>>> y = np.array([[0.0], [2.0]]); p = np.array([[1.0], [1.0]])
>>> rmse(y, p), nrmse(y, p), max_abs_error(y, p)
(array([1.]), array([1.]), array([1.]))
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["max_abs_error", "nrmse", "rmse"]

Data = np.ndarray | Sequence[np.ndarray]


def _pooled(y_true: Data, y_pred: Data) -> tuple[np.ndarray, np.ndarray]:
    def stack(d: Data) -> np.ndarray:
        arrs = [d] if isinstance(d, np.ndarray) else list(d)
        arrs = [np.asarray(a, dtype=np.float64) for a in arrs]
        return np.concatenate([a[:, None] if a.ndim == 1 else a for a in arrs])

    t, p = stack(y_true), stack(y_pred)
    if t.shape != p.shape:
        raise ValueError(f"y_true has shape {t.shape} but y_pred has shape {p.shape}")
    return t, p


def rmse(y_true: Data, y_pred: Data) -> np.ndarray:
    """Root-mean-square error per column, shape (n_out,), in the units of ``y_true``."""
    t, p = _pooled(y_true, y_pred)
    return np.sqrt(np.mean((t - p) ** 2, axis=0))


def nrmse(y_true: Data, y_pred: Data) -> np.ndarray:
    """RMSE divided by the (population) standard deviation of ``y_true``, per column.

    A column whose target is constant gives ``inf`` (or ``nan`` if also predicted exactly).
    """
    t, p = _pooled(y_true, y_pred)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.sqrt(np.mean((t - p) ** 2, axis=0)) / np.std(t, axis=0)


def max_abs_error(y_true: Data, y_pred: Data) -> np.ndarray:
    """Largest absolute error per column, shape (n_out,), in the units of ``y_true``."""
    t, p = _pooled(y_true, y_pred)
    return np.max(np.abs(t - p), axis=0)
