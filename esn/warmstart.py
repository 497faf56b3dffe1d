"""Warm start: a run that begins from K measured samples instead of from rest.

A real rig never starts at y = 0. Every model's ``predict(X_list, *, warmup=...)`` takes, per
sequence, the measured outputs of its first K steps (a ``(K_i, n_out)`` array, K_i may differ
between sequences and may be 0). During those steps the model is teacher-forced: wherever it
would use its own past output (output feedback, output lags) it uses the measured one. From
step K on it runs free. The returned predictions cover all T_i steps; their first K_i rows are
the warm-up values as given, so a score of the free run reads rows K_i onward
(:func:`after_warmup`).

>>> import numpy as np
>>> Y = [np.arange(6.0)[:, None]]
>>> [w.ravel().tolist() for w in warmup_of(Y, 2)]
[[0.0, 1.0]]
>>> after_warmup(Y, 4)[0].ravel().tolist()
[4.0, 5.0]
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from esn.sequences import as_sequences

__all__ = ["after_warmup", "check_warmup", "fill_warmup", "warmup_of"]

Arrays = list[np.ndarray]


def warmup_of(Y_list: Sequence[np.ndarray], k: int) -> Arrays:
    """The first ``k`` measured steps of each sequence (shorter sequences give all they have)."""
    if not isinstance(k, int | np.integer) or k < 0:
        raise ValueError(f"warmup must be an integer >= 0 steps, got {k!r}")
    return [np.asarray(y)[:k] for y in Y_list]


def after_warmup(Y_list: Sequence[np.ndarray], k: int) -> Arrays:
    """Each sequence from step ``k`` on: the free-running part that a warm start scores."""
    return [np.asarray(y)[k:] for y in Y_list]


def check_warmup(
    warmup: np.ndarray | Sequence[np.ndarray] | None, lengths: Sequence[int], n_out: int,
    dtype: np.dtype = np.float64,
) -> Arrays | None:
    """Validate ``warmup`` against the input sequences; None stays None.

    Parameters
    ----------
    warmup : (K, n_out) array (one sequence), list of (K_i, n_out) arrays, or None
    lengths : sequence of int
        Length T_i of each input sequence.
    n_out : int
        Output width of the fitted model.

    Returns
    -------
    list of (K_i, n_out) arrays in ``dtype``, or None

    Raises
    ------
    ValueError
        A different number of sequences, a wrong width, K_i > T_i, or a non-finite value.
    """
    if warmup is None:
        return None
    seqs = [warmup] if isinstance(warmup, np.ndarray) else list(warmup)
    if len(seqs) != len(lengths):
        raise ValueError(
            f"warmup has {len(seqs)} sequences but X_list has {len(lengths)}; give one "
            "(K_i, n_out) array of measured outputs per sequence"
        )
    out = []
    for i, (w, t) in enumerate(zip(seqs, lengths, strict=True)):
        w = np.asarray(w, dtype=dtype)
        if w.ndim == 1 and n_out == 1:
            w = w[:, None]
        if w.ndim != 2 or w.shape[1] != n_out:
            raise ValueError(
                f"warmup[{i}] must be a (K, {n_out}) array of measured outputs, got shape "
                f"{w.shape}"
            )
        if w.shape[0] > t:
            raise ValueError(f"warmup[{i}] has {w.shape[0]} steps but X_list[{i}] only {t}")
        if w.size:
            as_sequences(w, f"warmup[{i}]", dtype)  # finite values
        out.append(w)
    return out


def fill_warmup(pred: Arrays, warmup: Arrays | None) -> Arrays:
    """Copy the warm-up values into the first K_i rows of each prediction (in place)."""
    if warmup is not None:
        for p, w in zip(pred, warmup, strict=True):
            p[: len(w)] = w
    return pred
