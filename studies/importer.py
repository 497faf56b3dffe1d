"""Import tracking recordings (CSV) into the tidy table with ``source = "experiment"``.

A recording has time, commanded pressure and the tracked tip x, y, z; either one file per
sequence or one file with a sequence column; optionally a theta column. Headers are matched
case-insensitively by name (``time``/``t``, ``pressure``/``p``, ``x``/``tip_x``, ...,
``sequence``/``seq``/``run``, ``theta``) or by an explicit mapping, and may carry their unit
(``x_mm``, ``x [m]``, ``p (kPa)``, ``t_ms``). Units: length mm/m, pressure MPa/kPa/bar, time
s/ms, angle deg.

Bad input is refused with an :class:`studies.errors.InputFileError` (a ``ValueError``) naming
the file, the line (header = line 1), the data row and the column, and nothing is written:
empty files, missing or duplicated columns, ragged rows, non-numeric or empty cells, NaN/inf,
time not increasing within a sequence, pressure or theta out of range, and mixed units
(between the x, y, z columns, between files, or a header unit that contradicts the one given).
A UTF-8 byte-order mark (an Excel export) is accepted.
"""

from __future__ import annotations

import csv
import logging
import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from studies.errors import InputFileError
from studies.schema import COLUMNS, content_id, validate, write_dataset

__all__ = ["UNITS", "import_csv"]

logger = logging.getLogger(__name__)

#: Unit -> (multiplier, divisor) to the tidy unit (mm, MPa, s, deg), per quantity kind; a
#: divisor rather than an inexact factor (6 bar -> 6 / 10 = 0.6 MPa exactly, not 0.6000...01).
UNITS: dict[str, dict[str, tuple[float, float]]] = {
    "length": {"mm": (1.0, 1.0), "m": (1000.0, 1.0)},
    "pressure": {"mpa": (1.0, 1.0), "kpa": (1.0, 1000.0), "bar": (1.0, 10.0)},
    "time": {"s": (1.0, 1.0), "ms": (1.0, 1000.0)},
    "angle": {"deg": (1.0, 1.0)},
}
_KIND = {"time": "time", "pressure": "pressure", "x": "length", "y": "length", "z": "length",
         "theta": "angle"}
_ALIASES = {
    "time": ("time", "t"),
    "pressure": ("pressure", "p", "pressure_cmd", "p_cmd"),
    "x": ("x", "tip_x", "x_tip"),
    "y": ("y", "tip_y", "y_tip"),
    "z": ("z", "tip_z", "z_tip"),
    "sequence": ("sequence", "sequence_id", "seq", "run"),
    "theta": ("theta", "angle"),
}
_TIDY = {"time_s": "time", "pressure_mpa": "pressure", "x_mm": "x", "y_mm": "y", "z_mm": "z",
         "sequence_id": "sequence", "theta_deg": "theta"}
_REQUIRED = ("time", "pressure", "x", "y", "z")
_ALL_UNITS = {u for table in UNITS.values() for u in table}
_BRACKET = re.compile(r"^(?P<name>.*?)\s*[\[(]\s*(?P<unit>[A-Za-z]+)\s*[\])]$")


@dataclass(frozen=True)
class _Column:
    index: int
    header: str
    quantity: str
    unit: str | None


def _split_unit(header: str) -> tuple[str, str | None]:
    text = header.strip()
    m = _BRACKET.match(text)
    if m and m.group("unit").lower() in _ALL_UNITS:
        return m.group("name").strip().lower(), m.group("unit").lower()
    name, sep, unit = text.rpartition("_")
    if sep and name and unit.lower() in _ALL_UNITS:
        return name.strip().lower(), unit.lower()
    return text.lower(), None


def _quantity_key(key: str) -> str:
    k = key.strip().lower()
    if k in _TIDY:
        return _TIDY[k]
    if k in _ALIASES:
        return k
    raise InputFileError(f"column mapping key {key!r} is not one of {sorted(_ALIASES)} "
                     f"(or {sorted(_TIDY)})")


def _match_columns(name: str, header: list[str], mapping: Mapping[str, str]) -> dict[str, _Column]:
    lowered = [h.strip().lower() for h in header]
    seen: dict[str, int] = {}
    for i, h in enumerate(lowered):
        if h in seen:
            raise InputFileError(f"{name}: line 1: duplicated column {header[i].strip()!r} "
                             f"(columns {seen[h] + 1} and {i + 1})")
        seen[h] = i
    explicit = {_quantity_key(k): v for k, v in mapping.items()}
    found: dict[str, _Column] = {}
    for quantity, wanted in explicit.items():
        if wanted.strip().lower() not in seen:
            raise InputFileError(f"{name}: line 1: missing column {wanted!r} mapped to {quantity} "
                             f"(header: {[h.strip() for h in header]})")
        i = seen[wanted.strip().lower()]
        found[quantity] = _Column(i, header[i].strip(), quantity, _split_unit(header[i])[1])
    mapped = {c.index for c in found.values()}
    for i, h in enumerate(header):
        if i in mapped:
            continue
        base, unit = _split_unit(h)
        for quantity, aliases in _ALIASES.items():
            if quantity in explicit or base not in aliases:
                continue
            if quantity in found:
                raise InputFileError(f"{name}: line 1: duplicated column for {quantity}: "
                                 f"{found[quantity].header!r} and {h.strip()!r}")
            found[quantity] = _Column(i, h.strip(), quantity, unit)
    for quantity in _REQUIRED:
        if quantity not in found:
            raise InputFileError(
                f"{name}: line 1: missing column for {quantity} (looked for "
                f"{list(_ALIASES[quantity])} with an optional unit; map it with columns=/--map)")
    return found


def _resolve_units(name: str, cols: dict[str, _Column], given: dict[str, str | None],
                   chosen: dict[str, tuple[str, str]]) -> dict[str, tuple[float, float]]:
    """(multiplier, divisor) per quantity; checks header units against the given ones and
    across files.

    ``chosen`` (kind -> (unit, where)) carries the units seen so far in this import.
    """
    factors = {}
    for quantity, col in cols.items():
        kind = _KIND.get(quantity)
        if kind is None:
            continue
        unit = col.unit
        if unit is not None and unit not in UNITS[kind]:
            raise InputFileError(f"{name}: line 1, column {col.header!r}: unit {unit!r} is not a "
                             f"{kind} unit {sorted(UNITS[kind])}")
        option = given.get(kind)
        if unit is not None and option is not None and unit != option:
            raise InputFileError(f"{name}: line 1, column {col.header!r}: mixed units: the header "
                             f"says {unit!r} but {kind} unit {option!r} was given")
        unit = unit or option
        if unit is None:
            unit = next(iter(UNITS[kind]))
        if kind in chosen and chosen[kind][0] != unit:
            raise InputFileError(f"{name}: line 1, column {col.header!r}: mixed units: {kind} in "
                             f"{unit!r} here but in {chosen[kind][0]!r} in {chosen[kind][1]}")
        chosen.setdefault(kind, (unit, f"{name} column {col.header!r}"))
        factors[quantity] = UNITS[kind][unit]
    return factors


def _check_range(name, line, row, col: _Column, value: float, tidy: str, shown: float):
    spec = COLUMNS[tidy]
    lo = -math.inf if spec.low is None else spec.low
    hi = math.inf if spec.high is None else spec.high
    if not lo <= value <= hi:
        raise InputFileError(f"{name}: line {line} (data row {row}), column {col.header!r}: "
                         f"{shown!r} = {value!r} {spec.unit} is outside [{lo}, {hi}] {spec.unit}")


def _read_file(path: Path, mapping, given, chosen, theta_option: float | None):
    name = str(path)
    with open(path, newline="", encoding="utf-8-sig") as fh:
        rows = list(csv.reader(fh))
    numbered = [(i + 1, r) for i, r in enumerate(rows) if any(c.strip() for c in r)]
    if not numbered:
        raise InputFileError(f"{name}: empty file (no header, no data)")
    (_, header), body = numbered[0], numbered[1:]
    if not body:
        raise InputFileError(f"{name}: empty file (a header but no data rows)")
    cols = _match_columns(name, header, mapping)
    if "theta" in cols and theta_option is not None:
        raise InputFileError(f"{name}: line 1, column {cols['theta'].header!r}: theta given twice "
                         f"(a theta column and theta_deg={theta_option!r})")
    if "theta" not in cols and theta_option is None:
        raise InputFileError(f"{name}: no theta: add a theta column or give theta_deg/--theta")
    factors = _resolve_units(name, cols, given, chosen)
    numeric = [q for q in ("time", "pressure", "x", "y", "z", "theta") if q in cols]
    tidy = {"time": "time_s", "pressure": "pressure_mpa", "x": "x_mm", "y": "y_mm",
            "z": "z_mm", "theta": "theta_deg"}
    out = {q: [] for q in numeric}
    out["sequence"] = []
    last: dict[str, tuple[float, int]] = {}
    theta_of: dict[str, float] = {}
    for row, (line, cells) in enumerate(body, start=1):
        where = f"{name}: line {line} (data row {row})"
        if len(cells) != len(header):
            raise InputFileError(f"{where}: {len(cells)} fields but the header has {len(header)}")
        label = cells[cols["sequence"].index].strip() if "sequence" in cols else ""
        if "sequence" in cols and not label:
            raise InputFileError(f"{where}, column {cols['sequence'].header!r}: empty sequence "
                                 "label")
        for q in numeric:
            col = cols[q]
            text = cells[col.index].strip()
            if not text:
                raise InputFileError(f"{where}, column {col.header!r}: empty cell")
            try:
                raw = float(text)
            except ValueError:
                raise InputFileError(f"{where}, column {col.header!r}: non-numeric value "
                                 f"{text!r}") from None
            if not math.isfinite(raw):
                raise InputFileError(f"{where}, column {col.header!r}: value {text!r} is not "
                                     "finite")
            mul, div = factors[q]
            value = raw * mul / div
            _check_range(name, line, row, col, value, tidy[q], raw)
            out[q].append(value)
        t = out["time"][-1]
        if label in last and t <= last[label][0]:
            seq = f" of sequence {label!r}" if label else ""
            raise InputFileError(f"{where}, column {cols['time'].header!r}: time {t!r} s does not "
                             f"increase (line {last[label][1]}{seq} has {last[label][0]!r} s)")
        last[label] = (t, line)
        if "theta" in cols:
            th = out["theta"][-1]
            if theta_of.setdefault(label, th) != th:
                raise InputFileError(f"{where}, column {cols['theta'].header!r}: theta {th!r} "
                                 f"changes within sequence {label!r} (was {theta_of[label]!r})")
        out["sequence"].append(label)
    frame = pd.DataFrame({tidy[q]: out[q] for q in numeric})
    if "theta" not in cols:
        frame["theta_deg"] = float(theta_option)
    frame["label"] = out["sequence"]
    return frame, {q: c.header for q, c in cols.items()}


def _theta_options(paths: list[Path], theta_deg) -> list[float | None]:
    if theta_deg is None or isinstance(theta_deg, (int, float)):
        values = [theta_deg] * len(paths)
    elif isinstance(theta_deg, Mapping):
        values = [theta_deg.get(str(p), theta_deg.get(p.name)) for p in paths]
    else:
        values = list(theta_deg)
        if len(values) == 1:
            values *= len(paths)
        if len(values) != len(paths):
            raise InputFileError(f"theta_deg needs one angle or one per file ({len(paths)}), "
                             f"got {len(values)}")
    for p, v in zip(paths, values, strict=True):
        if v is not None:
            lo, hi = COLUMNS["theta_deg"].low, COLUMNS["theta_deg"].high
            if not lo <= float(v) <= hi:
                raise InputFileError(f"{p}: theta_deg must be in [{lo}, {hi}], got {v!r}")
    return [None if v is None else float(v) for v in values]


def import_csv(
    paths: Sequence[str | os.PathLike] | str | os.PathLike,
    *,
    theta_deg: float | Sequence[float] | Mapping[str, float] | None = None,
    length_unit: str | None = None,
    pressure_unit: str | None = None,
    time_unit: str | None = None,
    columns: Mapping[str, str] | None = None,
    design_id: str | None = None,
    out: str | os.PathLike | None = None,
) -> tuple[pd.DataFrame, dict]:
    """Read tracking CSV files into one tidy table (``source = "experiment"``).

    Parameters
    ----------
    paths
        One file per sequence, or files with a sequence column (their sequences are
        numbered in order of appearance across the files).
    theta_deg
        Angle for all files, one per file (sequence or ``{file name: angle}``), or ``None``
        when the files have a theta column.
    length_unit, pressure_unit, time_unit
        ``"mm"``/``"m"``, ``"MPa"``/``"kPa"``/``"bar"``, ``"s"``/``"ms"`` (case-insensitive).
        ``None``: the header's unit, else mm, MPa, s.
    columns
        Explicit mapping ``{quantity: header}``; quantities ``time, pressure, x, y, z,
        sequence, theta`` (or the tidy names ``time_s``, ``x_mm``, ...).
    design_id
        Id of the printed design; default ``experiment:theta=<angle>``.
    out
        If given, the table is written there atomically — only if every file is valid.

    Returns
    -------
    (pandas.DataFrame, dict)
        The tidy table and its metadata (files, units, column mapping, sequence labels).
    """
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    paths = [Path(p) for p in paths]
    if not paths:
        raise InputFileError("paths must name at least one CSV file, got none")
    given = {}
    for kind, unit in (("length", length_unit), ("pressure", pressure_unit), ("time", time_unit)):
        if unit is not None and unit.lower() not in UNITS[kind]:
            raise InputFileError(f"{kind}_unit must be one of {sorted(UNITS[kind])}, "
                                 f"got {unit!r}")
        given[kind] = None if unit is None else unit.lower()
    for p in paths:
        if not p.is_file():
            raise FileNotFoundError(f"{p}: no such file")
    chosen: dict[str, tuple[str, str]] = {}
    frames, sequences, mappings = [], [], {}
    for path, theta in zip(paths, _theta_options(paths, theta_deg), strict=True):
        frame, mappings[str(path)] = _read_file(path, columns or {}, given, chosen, theta)
        ids = {}
        for label in pd.unique(frame["label"]):
            ids[label] = len(sequences)
            sequences.append({"sequence_id": ids[label], "file": str(path), "label": label})
        frame["sequence_id"] = frame["label"].map(ids)
        frames.append(frame)
    df = pd.concat(frames, ignore_index=True)
    df["sequence_id"] = df["sequence_id"].astype("int64")
    df["step"] = df.groupby("sequence_id").cumcount().astype("int64")
    df["source"] = "experiment"
    df["design_id"] = [design_id or f"experiment:theta={t:g}" for t in df["theta_deg"]]
    df = df[list(COLUMNS)]
    validate(df)
    meta = {
        "source": "experiment",
        "files": [str(p) for p in paths],
        "units_in": {kind: unit for kind, (unit, _) in chosen.items()},
        "columns": mappings,
        "sequences": sequences,
        "import_id": content_id(*(str(p) for p in paths)),
        "n_sequences": len(sequences),
        "n_steps": len(df),
        "thetas_deg": sorted(np.unique(df["theta_deg"]).tolist()),
    }
    if out is not None:
        write_dataset(df, out, meta)
    return df, meta
