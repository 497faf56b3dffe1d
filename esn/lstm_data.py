"""Data preparation of the LSTM comparator: uniform grids, min-max scaling and look-back windows.

Pure numpy; the torch model lives in :mod:`esn.lstm`. Protocol A of the source study
resamples each irregular sequence linearly onto a uniform time grid, scales every column to
[0, 1] with ranges taken from the training data, and feeds the network a flattened window of
the previous ``lookback`` inputs and outputs plus the current input.

>>> import numpy as np
>>> uniform_grid(np.array([0.0, 0.4, 1.0]), 0.5)
array([0. , 0.5, 1. ])
>>> u = np.array([[1.0], [2.0], [3.0]]); y = np.array([[10.0], [20.0], [30.0]])
>>> lagged_features(u, y, lookback=2, u_pad=np.array([0.0]), y_pad=np.array([-1.0]))
array([[ 0., -1.,  0., -1.,  1.],
       [ 0., -1.,  1., 10.,  2.],
       [ 1., 10.,  2., 20.,  3.]])
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "MinMaxScaler",
    "Seq",
    "as_sequences",
    "interpolate",
    "lagged_features",
    "uniform_grid",
]

_GRID_TOL = 1e-9  # relative slack so that times already on the grid do not add a point

Seq = tuple[np.ndarray, np.ndarray, np.ndarray | None]  # times (T,) s, inputs, outputs | None


def uniform_grid(times_s: np.ndarray, dt_s: float) -> np.ndarray:
    """A uniform grid from the first time until it covers the last one.

    Parameters
    ----------
    times_s : (T,) array
        Increasing step times in s.
    dt_s : float
        Grid spacing in s, > 0.

    Returns
    -------
    (K,) array
        ``t0 + dt_s * k`` for ``k = 0 .. ceil((t_end - t0) / dt_s)``; the last point is at or
        (by less than ``dt_s``) after ``t_end``.
    """
    if not dt_s > 0:
        raise ValueError(f"dt_s must be > 0 s, got {dt_s!r}")
    span = float(times_s[-1] - times_s[0])
    n = int(np.ceil(span / dt_s - _GRID_TOL)) + 1
    return times_s[0] + dt_s * np.arange(n)


def interpolate(times_s: np.ndarray, values: np.ndarray, new_times_s: np.ndarray) -> np.ndarray:
    """Piecewise-linear resampling of every column; held constant outside ``times_s``.

    Parameters
    ----------
    times_s : (T,) array
        Increasing sample times in s.
    values : (T, n) array
        Samples at ``times_s``.
    new_times_s : (K,) array
        Times to evaluate at, in s.

    Returns
    -------
    (K, n) array
    """
    return np.column_stack([np.interp(new_times_s, times_s, col) for col in values.T])


def lagged_features(
    u: np.ndarray, y: np.ndarray, *, lookback: int, u_pad: np.ndarray, y_pad: np.ndarray
) -> np.ndarray:
    """Flattened look-back windows: previous inputs and outputs, then the current input.

    Row ``k`` is ``[u(k-L), y(k-L), u(k-L+1), y(k-L+1), ..., u(k-1), y(k-1), u(k)]`` with
    ``L = lookback``; samples before the start are ``u_pad`` and ``y_pad``.

    Parameters
    ----------
    u : (T, n_in) array
        Inputs.
    y : (T, n_out) array
        Outputs (true past for teacher forcing).
    lookback : int
        Number of previous steps, >= 1.
    u_pad : (n_in,) array
        Input assumed before the first step.
    y_pad : (n_out,) array
        Output assumed before the first step.

    Returns
    -------
    (T, lookback * (n_in + n_out) + n_in) array
    """
    if lookback < 1:
        raise ValueError(f"lookback must be >= 1, got {lookback!r}")
    pad = np.tile(np.concatenate([u_pad, y_pad]), (lookback, 1))
    z = np.vstack([pad, np.hstack([u, y])])  # (L + T, n_in + n_out)
    t = len(u)
    past = np.hstack([z[j : j + t] for j in range(lookback)])
    return np.hstack([past, u])


@dataclass(frozen=True)
class MinMaxScaler:
    """Column-wise map of ``[data_min, data_max]`` onto ``[0, 1]``.

    A constant column (``data_max == data_min``) is shifted to 0 and not stretched.

    Attributes
    ----------
    data_min, data_max : (n,) arrays
        Column ranges of the data the scaler was fitted on.
    """

    data_min: np.ndarray
    data_max: np.ndarray

    @classmethod
    def fit(cls, arrays: Sequence[np.ndarray]) -> MinMaxScaler:
        """Column ranges over all rows of all ``(T_i, n)`` arrays."""
        stacked = np.vstack(arrays)
        return cls(data_min=stacked.min(axis=0), data_max=stacked.max(axis=0))

    @property
    def span(self) -> np.ndarray:
        """(n,) column ranges, 1 where a column is constant."""
        span = self.data_max - self.data_min
        return np.where(span > 0, span, 1.0)

    def transform(self, x: np.ndarray) -> np.ndarray:
        """(T, n) data -> scaled; ranges are never refitted."""
        return (x - self.data_min) / self.span

    def inverse_transform(self, z: np.ndarray) -> np.ndarray:
        """(T, n) scaled -> data units."""
        return z * self.span + self.data_min

    def to_dict(self) -> dict[str, list[float]]:
        """JSON-ready form."""
        return {"data_min": self.data_min.tolist(), "data_max": self.data_max.tolist()}

    @classmethod
    def from_dict(cls, d: dict[str, list[float]]) -> MinMaxScaler:
        """Inverse of :meth:`to_dict`."""
        return cls(data_min=np.asarray(d["data_min"]), data_max=np.asarray(d["data_max"]))


def _as_list(arrays: Any, name: str) -> list[np.ndarray]:
    items = [arrays] if isinstance(arrays, np.ndarray) and arrays.ndim <= 2 else list(arrays)
    out = []
    for i, a in enumerate(items):
        a = np.asarray(a, dtype=float)
        a = a[:, None] if a.ndim == 1 else a
        if a.ndim != 2 or len(a) == 0 or not np.all(np.isfinite(a)):
            raise ValueError(f"{name}[{i}] must be a finite, non-empty 2-D array, got {a.shape}")
        out.append(a)
    return out


def as_sequences(X_list: Any, Y_list: Any, times: Any) -> list[Seq]:
    """Validated ``(times_s, inputs, outputs)`` per sequence.

    Parameters
    ----------
    X_list : (T, n_in) array or list of them
        Inputs.
    Y_list : (T, n_out) array or list of them, or None
        Outputs (None: every sequence gets ``None``).
    times : (T,) array or list of them, or None
        Strictly increasing step times in s; default the step index.
    """
    xs = _as_list(X_list, "X_list")
    ys = _as_list(Y_list, "Y_list") if Y_list is not None else [None] * len(xs)
    ts = (
        [np.arange(len(x), dtype=float) for x in xs]
        if times is None
        else [a.ravel() for a in _as_list(times, "times")]
    )
    if not len(xs) == len(ys) == len(ts):
        raise ValueError(
            f"X_list, Y_list and times must hold as many sequences, got "
            f"{len(xs)}, {len(ys)}, {len(ts)}"
        )
    for i, (t, x, y) in enumerate(zip(ts, xs, ys, strict=True)):
        if len(t) != len(x) or (y is not None and len(y) != len(x)):
            raise ValueError(
                f"sequence {i}: X has {len(x)} steps, times {len(t)}, "
                f"Y {None if y is None else len(y)}; they must be equal"
            )
        if np.any(np.diff(t) <= 0):
            raise ValueError(f"times[{i}] must be strictly increasing (s)")
    return list(zip(ts, xs, ys, strict=True))
