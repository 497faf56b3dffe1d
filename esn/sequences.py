"""Sequences in, sequences out: validation of the ``X_list`` / ``Y_list`` arguments and the
time-major padded batch the models run on.

A batch sorts the sequences by decreasing length, so the sequences still running at time step
``t`` are always the first ``active[t]`` columns; the recurrent update then works on a
contiguous block that shrinks as sequences end.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["SequenceBatch", "as_inputs", "as_sequences", "check_pairs"]

ArrayList = list[np.ndarray]


def as_sequences(data: np.ndarray | Sequence[np.ndarray], name: str, dtype: np.dtype) -> ArrayList:
    """A list of 2-D finite arrays of one width, in ``dtype``.

    Parameters
    ----------
    data : array (T, d), array (T,), or a sequence of such arrays
        One sequence or many. A 1-D array is one sequence with one feature.
    name : str
        Argument name used in error messages (``"X_list"``).
    dtype : numpy.dtype

    Raises
    ------
    ValueError
        Empty input, an array that is not 1-D/2-D, a width that differs between sequences,
        an empty sequence, or a non-finite value (with the sequence index).
    """
    if isinstance(data, np.ndarray):
        seqs = [data]
    else:
        seqs = list(data)
    if not seqs:
        raise ValueError(f"{name} is empty; expected at least one (T, n_features) array")
    out: ArrayList = []
    for i, s in enumerate(seqs):
        a = np.asarray(s, dtype=dtype)
        if a.ndim == 1:
            a = a[:, None]
        if a.ndim != 2:
            raise ValueError(
                f"{name}[{i}] must be a 2-D (T, n_features) array, got shape {a.shape}"
            )
        if a.shape[0] == 0:
            raise ValueError(f"{name}[{i}] has no time steps")
        if a.shape[1] != (out[0].shape[1] if out else a.shape[1]):
            raise ValueError(
                f"{name}[{i}] has {a.shape[1]} features, {name}[0] has {out[0].shape[1]}"
            )
        if not np.all(np.isfinite(a)):
            row = int(np.argwhere(~np.isfinite(a))[0, 0])
            raise ValueError(f"{name}[{i}] has a non-finite value at time step {row}")
        out.append(a)
    return out


def as_inputs(X_list: np.ndarray | Sequence[np.ndarray], n_inputs: int,
              dtype: np.dtype = np.float64) -> ArrayList:
    """Input sequences for a fitted model: :func:`as_sequences`, with ``n_inputs`` columns."""
    X = as_sequences(X_list, "X_list", dtype)
    if X[0].shape[1] != n_inputs:
        raise ValueError(
            f"X_list has {X[0].shape[1]} features, the model was fitted with {n_inputs}"
        )
    return X


def check_pairs(X: ArrayList, Y: ArrayList) -> None:
    """Raise ValueError unless X and Y hold the same number of equally long sequences."""
    if len(X) != len(Y):
        raise ValueError(f"X_list has {len(X)} sequences but Y_list has {len(Y)}")
    for i, (x, y) in enumerate(zip(X, Y, strict=True)):
        if x.shape[0] != y.shape[0]:
            raise ValueError(
                f"sequence {i}: X_list[{i}] has {x.shape[0]} time steps, Y_list[{i}] has "
                f"{y.shape[0]}"
            )


class SequenceBatch:
    """Sequences padded into a time-major block, longest first.

    Parameters
    ----------
    lengths : sequence of int
        Length of each sequence, in the caller's order.

    Attributes
    ----------
    order : ndarray (B,)
        Caller index of each batch column (longest first; ties keep the caller's order).
    lengths : ndarray (B,)
        Sorted lengths.
    active : ndarray (T_max,)
        Number of sequences still running at each time step (a prefix of the columns).
    t_max : int
        Length of the longest sequence.
    """

    def __init__(self, lengths: Sequence[int]) -> None:
        lengths = np.asarray(lengths, dtype=np.int64)
        self.order = np.argsort(-lengths, kind="stable")
        self.lengths = lengths[self.order]
        self.t_max = int(self.lengths[0])
        t = np.arange(self.t_max)
        self.active = (self.lengths[None, :] > t[:, None]).sum(axis=1)

    def pad(self, seqs: ArrayList, shift: int = 0) -> np.ndarray:
        """Time-major padded copy (T_max, B, d), zeros past each end.

        With ``shift=1`` row t holds step t - 1 (row 0 is zero): the previous output that
        teacher-forced feedback needs.
        """
        d = seqs[0].shape[1]
        out = np.zeros((self.t_max, len(seqs), d), dtype=seqs[0].dtype)
        for col, i in enumerate(self.order):
            s = seqs[i]
            out[shift : s.shape[0], col] = s[: s.shape[0] - shift]
        return out

    def unpad(self, padded: np.ndarray) -> ArrayList:
        """Split a (T_max, B, d) block back into the caller's list of (T_i, d) arrays."""
        result: ArrayList = [np.empty(0)] * len(self.order)
        for col, i in enumerate(self.order):
            result[i] = np.ascontiguousarray(padded[: self.lengths[col], col])
        return result

    def segments(self, max_steps: int) -> list[tuple[int, int, int]]:
        """Time blocks ``(t0, t1, b)`` in order, in which the first ``b`` columns are running.

        Blocks end where a sequence ends and are at most ``max_steps`` long.
        """
        out = []
        t0 = 0
        for b in sorted(set(self.active.tolist()), reverse=True):
            t_end = int(np.count_nonzero(self.active >= b))
            for t in range(t0, t_end, max_steps):
                out.append((t, min(t_end, t + max_steps), b))
            t0 = t_end
        return out
