"""Generic channel recordings: any input and output columns, one trial per file or per group.

The tidy SPA table (:mod:`studies.schema`) is the special case with one pressure and the tip
x, y, z. A lab's rig may have several chamber pressures and 2-D or 3-D marker positions sampled
at a fixed rate; :func:`read_trials` reads such recordings, CSV (UTF-8, with or without the
byte-order mark an Excel export writes) or Parquet, as arrays for the physics-free models of
:mod:`esn`:

>>> import pandas as pd, tempfile, pathlib
>>> folder = pathlib.Path(tempfile.mkdtemp())
>>> pd.DataFrame({"time_s": [0.0, 0.1, 0.2], "u1": [0, 1, 2], "x_cm": [1.0, 1.5, 2.0]}
...              ).to_csv(folder / "trial01.csv", index=False)
>>> [trial] = read_trials([folder / "trial01.csv"], inputs=["u1"], outputs=["x_cm"])
>>> trial.name, trial.inputs.shape, trial.outputs.shape
('trial01', (3, 1), (3, 1))

Bad input is refused with a :class:`ChannelDataError` that names the file, the row (the data
row, counted from 1 as a spreadsheet shows it below the header) and the column.
"""

from __future__ import annotations

import glob
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from studies.errors import InputFileError

__all__ = ["ChannelDataError", "Trial", "expand_paths", "read_trials"]

_SUFFIXES = (".csv", ".parquet")


class ChannelDataError(InputFileError):
    """A channel recording that cannot be used; the message names file, row and column."""


@dataclass(frozen=True)
class Trial:
    """One recorded trial.

    Attributes
    ----------
    name : str
        The file stem, or ``<stem>:<group value>`` when a file holds several trials.
    inputs : ndarray, shape (T, n_inputs)
        Input channels in the file's own units.
    outputs : ndarray, shape (T, n_outputs) or None
        Output channels; ``None`` when read without outputs (a file to predict from).
    time_s : ndarray, shape (T,) or None
        Sample times (strictly increasing) when a time column was named.
    """

    name: str
    inputs: np.ndarray
    outputs: np.ndarray | None
    time_s: np.ndarray | None


def expand_paths(patterns: Iterable[str | os.PathLike]) -> list[Path]:
    """Files named by paths or glob patterns (``'trials/*.csv'``), sorted within a pattern.

    Raises :class:`ChannelDataError` for a pattern that matches nothing or a file of another
    kind than CSV or Parquet.
    """
    paths: list[Path] = []
    for pattern in patterns:
        text = os.fspath(pattern)
        found = sorted(glob.glob(text)) if glob.has_magic(text) else [text]
        if not found or not Path(found[0]).exists():
            raise ChannelDataError(f"--data {text!r}: no such file; give CSV or Parquet files")
        for name in found:
            path = Path(name)
            if path.suffix.lower() not in _SUFFIXES:
                raise ChannelDataError(
                    f"{path}: a {path.suffix or 'suffix-less'} file; recordings are "
                    f"{' or '.join(_SUFFIXES)}"
                )
            paths.append(path)
    return paths


def _read_table(path: Path) -> pd.DataFrame:
    try:
        if path.suffix.lower() == ".parquet":
            return pd.read_parquet(path)
        return pd.read_csv(path, encoding="utf-8-sig", dtype=str, keep_default_na=False,
                           on_bad_lines="error", engine="python")
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, OSError,
            ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ChannelDataError(f"{path}: not a readable {path.suffix[1:]} table ({first})") from exc


def _numeric(path: Path, frame: pd.DataFrame, column: str) -> np.ndarray:
    """The column as float64; refuses empty, non-numeric and non-finite cells by row."""
    raw = frame[column]
    values = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=np.float64)
    bad = ~np.isfinite(values)
    if bad.any():
        pos = int(np.flatnonzero(bad)[0])
        cell = raw.iloc[pos]
        what = "an empty cell" if str(cell).strip() == "" else f"{cell!r}"
        raise ChannelDataError(
            f"{path}: row {frame.index[pos] + 1}, column {column!r}: {what} is not a finite number "
            f"({int(bad.sum())} such cells in that column); fix or drop those rows"
        )
    return values


def _columns(path: Path, frame: pd.DataFrame, names: Sequence[str], role: str) -> np.ndarray:
    missing = [n for n in names if n not in frame.columns]
    if missing:
        raise ChannelDataError(
            f"{path}: no {role} column {', '.join(map(repr, missing))}; the file has "
            f"{', '.join(map(repr, map(str, frame.columns)))}"
        )
    return np.column_stack([_numeric(path, frame, n) for n in names])


def _split_groups(path: Path, frame: pd.DataFrame, group: str | None):
    if group is None:
        yield path.stem, frame
        return
    if group not in frame.columns:
        raise ChannelDataError(
            f"{path}: no group column {group!r}; the file has "
            f"{', '.join(map(repr, map(str, frame.columns)))}"
        )
    for value, part in frame.groupby(frame[group].astype(str), sort=False):
        yield f"{path.stem}:{value}", part


def _keep(path: Path, frame: pd.DataFrame, column: str, value: str) -> pd.DataFrame:
    if column not in frame.columns:
        raise ChannelDataError(
            f"{path}: no column {column!r} to select rows by; the file has "
            f"{', '.join(map(repr, map(str, frame.columns)))}"
        )
    kept = frame[frame[column].astype(str) == value]
    if kept.empty:
        raise ChannelDataError(f"{path}: no row has {column} = {value!r}")
    return kept


def _check_time(name: str, path: Path, part: pd.DataFrame, t: np.ndarray, column: str) -> None:
    steps = np.diff(t)
    if (steps <= 0).any():
        row = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise ChannelDataError(
            f"{path}: row {part.index[row] + 1}, column {column!r}: time {t[row]:g} does not "
            f"increase (previous {t[row - 1]:g}) within trial {name!r}; sort the rows or "
            "split the trials with --group"
        )


def read_trials(
    patterns: Iterable[str | os.PathLike],
    *,
    inputs: Sequence[str],
    outputs: Sequence[str] | None,
    time: str | None = None,
    group: str | None = None,
    where: tuple[str, str] | None = None,
    min_samples: int = 2,
) -> list[Trial]:
    """Read recordings as trials of input and output arrays.

    Parameters
    ----------
    patterns
        CSV or Parquet files, or glob patterns; one trial per file unless ``group`` is given.
    inputs, outputs
        Column names of the input and output channels (``outputs=None``: inputs only).
    time
        Optional time column (s); its samples must increase strictly within each trial.
    group
        Optional column whose values split a file into trials.
    where
        Optional ``(column, value)``: keep only the rows whose column reads ``value``
        (e.g. ``("split", "train")``).
    min_samples
        Fewest samples a trial may have.

    Returns
    -------
    list of Trial, in file order (and group order of first appearance within a file).
    """
    if not inputs:
        raise ChannelDataError("no input columns given; name them, e.g. --inputs u1,u2,u3")
    overlap = set(inputs) & set(outputs or ())
    if overlap:
        raise ChannelDataError(
            f"column(s) {', '.join(sorted(overlap))} given as both input and output"
        )
    trials = []
    for path in expand_paths(patterns):
        frame = _read_table(path)
        if frame.empty:
            raise ChannelDataError(f"{path}: no data rows")
        frame = frame.reset_index(drop=True)
        if where is not None:
            frame = _keep(path, frame, *where)
        for name, part in _split_groups(path, frame, group):
            if len(part) < min_samples:
                raise ChannelDataError(
                    f"{path}: trial {name!r} has {len(part)} samples, fewer than {min_samples}"
                )
            t = None
            if time is not None:
                t = _columns(path, part, [time], "time")[:, 0]
                _check_time(name, path, part, t, time)
            trials.append(Trial(
                name=name,
                inputs=_columns(path, part, inputs, "input"),
                outputs=None if outputs is None else _columns(path, part, outputs, "output"),
                time_s=t,
            ))
    return trials
