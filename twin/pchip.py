"""Monotone piecewise-cubic (PCHIP) interpolation, vectorised over trailing axes.

scipy's :class:`~scipy.interpolate.PchipInterpolator` needs one interpolant per set of values;
the response table needs the Fritsch-Carlson slopes of many value sets at once (one per query
angle) and a scalar evaluation that costs a bisection and a Horner step. These three functions
give exactly scipy's interpolant (same slopes, same end conditions), as arrays of coefficients.
"""

from __future__ import annotations

import numpy as np

__all__ = ["pchip_slopes", "hermite_coefficients", "evaluate_piecewise"]


def _edge_slope(h0: np.ndarray, h1: np.ndarray, m0: np.ndarray, m1: np.ndarray) -> np.ndarray:
    """One-sided three-point slope at an end, limited to keep the shape (scipy's rule)."""
    d = ((2.0 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    d = np.where(np.sign(d) != np.sign(m0), 0.0, d)
    flip = (np.sign(m0) != np.sign(m1)) & (np.abs(d) > 3.0 * np.abs(m0))
    return np.where(flip, 3.0 * m0, d)


def pchip_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Fritsch-Carlson slopes dy/dx at the nodes.

    Parameters
    ----------
    x : ndarray, shape (n,)
        Strictly increasing nodes, n >= 2.
    y : ndarray, shape (n, ...)
        Values; any trailing axes are independent data sets.

    Returns
    -------
    ndarray, shape (n, ...)
        Slopes: zero where the data has a local extremum or a flat step, otherwise a weighted
        harmonic mean of the neighbouring secants, so the interpolant never overshoots.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    h = np.diff(x).reshape((-1,) + (1,) * (y.ndim - 1))
    m = np.diff(y, axis=0) / h
    if x.size == 2:
        return np.concatenate([m, m], axis=0)
    d = np.zeros_like(y)
    h0, h1 = h[:-1], h[1:]
    m0, m1 = m[:-1], m[1:]
    w1 = 2.0 * h1 + h0
    w2 = h1 + 2.0 * h0
    same = (np.sign(m0) == np.sign(m1)) & (m0 != 0.0) & (m1 != 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        harmonic = (w1 + w2) / (w1 / m0 + w2 / m1)
    d[1:-1] = np.where(same, harmonic, 0.0)
    d[0] = _edge_slope(h[0], h[1], m[0], m[1])
    d[-1] = _edge_slope(h[-1], h[-2], m[-1], m[-2])
    return d


def hermite_coefficients(x: np.ndarray, y: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Power-basis coefficients of the cubic Hermite interpolant on each interval.

    Parameters
    ----------
    x : ndarray, shape (n,)
    y, d : ndarray, shape (n, ...)
        Values and slopes at the nodes.

    Returns
    -------
    ndarray, shape (n - 1, 4, ...)
        ``c[i, k]`` multiplies ``(x - x[i])**k`` on ``[x[i], x[i + 1]]``.
    """
    x = np.asarray(x, dtype=float)
    h = np.diff(x).reshape((-1,) + (1,) * (y.ndim - 1))
    m = np.diff(y, axis=0) / h
    c2 = (3.0 * m - 2.0 * d[:-1] - d[1:]) / h
    c3 = (d[:-1] + d[1:] - 2.0 * m) / h**2
    return np.stack([y[:-1], d[:-1], c2, c3], axis=1)


def evaluate_piecewise(
    x: np.ndarray, coeffs: np.ndarray, xq: np.ndarray, *, per_query: bool = False
) -> np.ndarray:
    """Evaluate piecewise cubics at query points (no range check; the end cubics extend).

    Parameters
    ----------
    x : ndarray, shape (n,)
        Nodes.
    coeffs : ndarray, shape (n - 1, 4, ...), or (k, n - 1, 4, ...) with ``per_query``
        From :func:`hermite_coefficients`; with ``per_query`` query j uses set j.
    xq : ndarray, shape (k,)
    per_query : bool
        Whether ``coeffs`` has one leading set per query.

    Returns
    -------
    ndarray, shape (k, ...)
    """
    xq = np.asarray(xq, dtype=float)
    i = np.clip(np.searchsorted(x, xq, side="right") - 1, 0, x.size - 2)
    c = coeffs[np.arange(xq.size), i] if per_query else coeffs[i]
    t = (xq - x[i]).reshape((-1,) + (1,) * (c.ndim - 2))
    return c[:, 0] + t * (c[:, 1] + t * (c[:, 2] + t * c[:, 3]))
