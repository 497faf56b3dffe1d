"""Irregular pressure-step sequences, the actuation programmes of the datasets.

A sequence is a run of pressure steps on a valve grid (default 0.1-0.6 MPa every 0.05 MPa)
with irregular hold times; consecutive steps differ, go up and down, and every sequence
revisits at least one pressure once from above and once from below (the memory effect the
source study exposes). The defaults are shaped like the study's data: 52 sequences,
1128 steps in all.

The table: ``sequence_id, step, time_s, hold_s, pressure_mpa`` — one row per step, the
command ``pressure_mpa`` applied at ``time_s`` and held for ``hold_s`` seconds.

>>> seqs = generate_sequences(n_sequences=4, n_steps=40, seed=1)
>>> len(seqs), seqs["sequence_id"].nunique()
(40, 4)
>>> bool(seqs["pressure_mpa"].between(0.1, 0.6).all())
True
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np
import pandas as pd

from studies.schema import read_dataset, write_dataset

__all__ = [
    "SEQUENCE_COLUMNS",
    "generate_sequences",
    "read_sequences",
    "write_sequences",
    "revisit_directions",
    "split_sequences",
]

logger = logging.getLogger(__name__)

SEQUENCE_COLUMNS = ("sequence_id", "step", "time_s", "hold_s", "pressure_mpa")
_MAX_TRIES = 10_000


def _lengths(rng: np.random.Generator, n_sequences: int, n_steps: int, min_length: int):
    spare = n_steps - n_sequences * min_length
    shares = rng.dirichlet(np.full(n_sequences, 2.0))
    return min_length + rng.multinomial(spare, shares)


def revisit_directions(pressures_mpa: np.ndarray) -> dict[float, set[str]]:
    """For each pressure level, the directions it was reached from: ``"up"`` / ``"down"``.

    ``pressures_mpa`` (n,) is one sequence; the first step has no direction.
    """
    p = np.round(np.asarray(pressures_mpa, dtype=float), 9)
    found: dict[float, set[str]] = {}
    for prev, cur in zip(p[:-1], p[1:], strict=True):
        found.setdefault(float(cur), set()).add("up" if cur > prev else "down")
    return found


def _walk(rng: np.random.Generator, levels: np.ndarray, n: int) -> np.ndarray:
    """Random level walk of length ``n`` with no repeated level and a two-sided revisit."""
    for _ in range(_MAX_TRIES):
        idx = [int(rng.integers(len(levels)))]
        for _ in range(n - 1):
            jump = int(rng.integers(1, len(levels)))  # any other level
            idx.append((idx[-1] + jump) % len(levels))
        p = levels[idx]
        if any(d == {"up", "down"} for d in revisit_directions(p).values()):
            return p
    raise ValueError(f"could not draw a sequence of {n} steps with a two-sided revisit")


def generate_sequences(
    n_sequences: int = 52,
    n_steps: int = 1128,
    *,
    p_min_mpa: float = 0.1,
    p_max_mpa: float = 0.6,
    p_step_mpa: float = 0.05,
    hold_range_s: tuple[float, float] = (1.0, 12.0),
    min_length: int = 8,
    seed: int = 0,
) -> pd.DataFrame:
    """Seeded irregular pressure-step sequences.

    Parameters
    ----------
    n_sequences, n_steps
        Number of sequences and of steps in all (lengths vary, at least ``min_length``).
    p_min_mpa, p_max_mpa, p_step_mpa
        The valve's pressure grid, MPa.
    hold_range_s
        Hold times are log-uniform in this range, seconds.
    min_length
        Shortest sequence (>= 3, so that a level can be revisited from both sides).
    seed
        Seed of the generator; the same arguments give the same table.

    Returns
    -------
    pandas.DataFrame
        ``sequence_id, step, time_s, hold_s, pressure_mpa`` with ``n_steps`` rows; time
        starts at 0 in every sequence.
    """
    if n_sequences < 1:
        raise ValueError(f"n_sequences must be >= 1, got {n_sequences!r}")
    if min_length < 3:
        raise ValueError(f"min_length must be >= 3, got {min_length!r}")
    if n_steps < n_sequences * min_length:
        raise ValueError(
            f"n_steps must be >= n_sequences * min_length = {n_sequences * min_length}, "
            f"got {n_steps!r}"
        )
    if not 0.0 <= p_min_mpa < p_max_mpa <= 0.6:
        raise ValueError(
            f"need 0 <= p_min_mpa < p_max_mpa <= 0.6 MPa, got {p_min_mpa!r}, {p_max_mpa!r}"
        )
    lo_s, hi_s = hold_range_s
    if not 0.0 < lo_s <= hi_s:
        raise ValueError(f"hold_range_s must satisfy 0 < low <= high, got {hold_range_s!r}")
    n_levels = int(round((p_max_mpa - p_min_mpa) / p_step_mpa)) + 1
    levels = np.round(np.linspace(p_min_mpa, p_max_mpa, n_levels), 9)
    if n_levels < 3:
        raise ValueError(f"p_step_mpa={p_step_mpa!r} leaves fewer than 3 pressure levels")
    rng = np.random.default_rng(seed)
    len_rng, walk_rng, hold_rng = rng.spawn(3)
    frames = []
    for sid, n in enumerate(_lengths(len_rng, n_sequences, n_steps, min_length)):
        hold = np.exp(hold_rng.uniform(np.log(lo_s), np.log(hi_s), n))
        frames.append(pd.DataFrame({
            "sequence_id": np.full(n, sid, dtype="int64"),
            "step": np.arange(n, dtype="int64"),
            "time_s": np.concatenate([[0.0], np.cumsum(hold[:-1])]),
            "hold_s": hold,
            "pressure_mpa": _walk(walk_rng, levels, int(n)),
        }))
    return pd.concat(frames, ignore_index=True)


def write_sequences(df: pd.DataFrame, path: str | os.PathLike, meta: dict | None = None) -> Path:
    """Write a sequence table (Parquet or CSV by suffix), validated, atomically."""
    return write_dataset(df[list(SEQUENCE_COLUMNS)], path, meta, required=SEQUENCE_COLUMNS)


def read_sequences(path: str | os.PathLike) -> pd.DataFrame:
    """Read a sequence table written by :func:`write_sequences` (or any Parquet/CSV with the
    columns ``sequence_id, step, time_s, pressure_mpa``).

    A missing ``hold_s`` is taken from the time to the next step; a sequence's last step
    gets the median hold of its sequence (1 s for a single-step sequence).
    """
    required = tuple(c for c in SEQUENCE_COLUMNS if c != "hold_s")
    df, _ = read_dataset(path, required=required)
    if "hold_s" not in df.columns:
        nxt = df.groupby("sequence_id", sort=False)["time_s"].shift(-1)
        hold = nxt - df["time_s"]
        fill = hold.groupby(df["sequence_id"], sort=False).transform("median").fillna(1.0)
        df["hold_s"] = hold.fillna(fill)
    return df[list(SEQUENCE_COLUMNS)]


def split_sequences(
    lengths: pd.Series,
    *,
    n_test: int,
    n_test_steps: int | None = None,
    strata: pd.Series | None = None,
    seed: int = 0,
) -> pd.Series:
    """Seeded train/test split of whole sequences.

    Parameters
    ----------
    lengths
        Steps per sequence, indexed by ``sequence_id``.
    n_test
        Number of test sequences; with ``strata`` it is shared out in proportion (each
        stratum's share must be a whole number).
    n_test_steps
        If given, the test sequences hold exactly this many steps (found by a seeded swap
        search); ``ValueError`` if no such split is found.
    strata
        Optional label per sequence (e.g. its angle), same index as ``lengths``.
    seed
        Seed of the choice.

    Returns
    -------
    pandas.Series
        ``"train"`` or ``"test"`` per ``sequence_id``.
    """
    if not 0 < n_test < len(lengths):
        raise ValueError(f"n_test must be in [1, {len(lengths) - 1}], got {n_test!r}")
    strata = pd.Series(0, index=lengths.index) if strata is None else strata.loc[lengths.index]
    rng = np.random.default_rng(seed)
    groups = [np.flatnonzero(strata.to_numpy() == s) for s in pd.unique(strata)]
    quotas = [n_test * len(g) / len(lengths) for g in groups]
    if any(q != int(q) for q in quotas):
        raise ValueError(f"n_test={n_test} cannot be shared out evenly over the strata {quotas}")
    n = lengths.to_numpy()
    test = np.zeros(len(n), dtype=bool)
    for g, q in zip(groups, quotas, strict=True):
        test[rng.choice(g, int(q), replace=False)] = True
    if n_test_steps is not None:
        for _ in range(_MAX_TRIES):
            gap = int(n[test].sum()) - n_test_steps
            if gap == 0:
                break
            g = groups[int(rng.integers(len(groups)))]
            a = rng.choice(g[test[g]])
            b = rng.choice(g[~test[g]])
            if abs(gap - n[a] + n[b]) <= abs(gap):
                test[a], test[b] = False, True
        else:
            raise ValueError(f"no split with n_test_steps={n_test_steps} found")
    return pd.Series(np.where(test, "test", "train"), index=lengths.index, name="split")
