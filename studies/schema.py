"""The tidy dataset: one row per actuation step, its columns, validation and file IO.

Columns (units in the names; see ``COLUMNS``)::

    source        str     "fea", "experiment" or "bench"
    design_id     str     content hash of the design (+ material for FEA)
    theta_deg     float   chamber orientation angle, degrees, in [35, 145] (geometry's range)
    sequence_id   int     one actuation sequence (>= 0)
    step          int     order of the step within its sequence (>= 0, increasing)
    time_s        float   time of the step, seconds (>= 0, increasing within a sequence)
    pressure_mpa  float   commanded pressure, MPa, in [0, 0.6]
    x_mm, y_mm, z_mm float tip position, mm

Optional columns with a fixed meaning (``OPTIONAL_COLUMNS``): ``split`` ("train"/"test"),
the bench's ground truth ``x_true_mm``, ``y_true_mm``, ``z_true_mm`` and ``outlier`` (bool), and
the FEA tip orientation ``bend_deg``, ``twist_deg`` (degrees; `fea.tip_orientation`, defined in
docs/INTERFACES.md).
Other extra columns pass through unchecked.

Files: ``.parquet`` keeps the metadata dict as JSON in the Parquet schema metadata under the
key ``spa_twin``; ``.csv`` writes the table plus a sidecar ``<name>.csv.meta.json`` that also
records the table's row count and SHA-256 (``"table"``), so that a table and a sidecar of
different writes are refused on reading. All writes are atomic; table and sidecar are written as
one set (both new or both old).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import math
import os
import platform
from collections.abc import Sequence
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from geometry.design import THETA_RANGE_DEG as _DESIGN_THETA_RANGE_DEG
from studies.atomic import OutputSet, output_set

__all__ = [
    "COLUMNS",
    "OPTIONAL_COLUMNS",
    "Column",
    "PRESSURE_RANGE_MPA",
    "THETA_RANGE_DEG",
    "SOURCES",
    "META_KEY",
    "conform",
    "validate",
    "write_dataset",
    "read_dataset",
    "sidecar_path",
    "software_versions",
    "content_id",
    "empty_table",
]

logger = logging.getLogger(__name__)

PRESSURE_RANGE_MPA = (0.0, 0.6)
THETA_RANGE_DEG = _DESIGN_THETA_RANGE_DEG  # one range for designs and recordings
SOURCES = ("fea", "experiment", "bench")
META_KEY = b"spa_twin"
SCHEMA_VERSION = 1
_POSITION_LIMIT_MM = 1000.0


@dataclass(frozen=True)
class Column:
    """One column of the tidy table: dtype kind, unit, meaning and allowed values."""

    name: str
    kind: str  # "str", "int", "float" or "bool"
    unit: str
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] | None = None


COLUMNS: dict[str, Column] = {
    c.name: c
    for c in (
        Column("source", "str", "", "origin of the row", choices=SOURCES),
        Column("design_id", "str", "", "content hash of the design (+ material for FEA)"),
        Column("theta_deg", "float", "deg", "chamber orientation angle", *THETA_RANGE_DEG),
        Column("sequence_id", "int", "", "actuation sequence", 0, None),
        Column("step", "int", "", "order of the step within its sequence", 0, None),
        Column("time_s", "float", "s", "time of the step", 0.0, None),
        Column("pressure_mpa", "float", "MPa", "commanded pressure", *PRESSURE_RANGE_MPA),
        Column("x_mm", "float", "mm", "tip x", -_POSITION_LIMIT_MM, _POSITION_LIMIT_MM),
        Column("y_mm", "float", "mm", "tip y", -_POSITION_LIMIT_MM, _POSITION_LIMIT_MM),
        Column("z_mm", "float", "mm", "tip z", -_POSITION_LIMIT_MM, _POSITION_LIMIT_MM),
    )
}

OPTIONAL_COLUMNS: dict[str, Column] = {
    c.name: c
    for c in (
        Column("split", "str", "", "train or test", choices=("train", "test")),
        Column("x_true_mm", "float", "mm", "bench ground-truth tip x"),
        Column("y_true_mm", "float", "mm", "bench ground-truth tip y"),
        Column("z_true_mm", "float", "mm", "bench ground-truth tip z"),
        Column("outlier", "bool", "", "bench: the recorded row is a tracking outlier"),
        Column("hold_s", "float", "s", "pressure sequences: hold time of the step", 0.0, None),
        Column("bend_deg", "float", "deg", "FEA: bending angle of the tip face", -180.0, 180.0),
        Column("twist_deg", "float", "deg", "FEA: twist of the tip face", -180.0, 180.0),
    )
}

_ALL = {**COLUMNS, **OPTIONAL_COLUMNS}
_DTYPES = {"int": "int64", "float": "float64", "bool": "bool"}
_SEQUENCE_KEY = ["source", "design_id", "theta_deg", "sequence_id"]


def _known(df: pd.DataFrame) -> list[Column]:
    return [_ALL[c] for c in df.columns if c in _ALL]


def _kind_ok(series: pd.Series, kind: str) -> bool:
    dtype = series.dtype
    if kind == "str":
        if not (pd.api.types.is_object_dtype(dtype) or isinstance(dtype, pd.StringDtype)):
            return False
        return bool(series.map(lambda v: isinstance(v, str)).all())
    if kind == "int":
        return pd.api.types.is_integer_dtype(dtype) and not pd.api.types.is_bool_dtype(dtype)
    if kind == "float":
        return pd.api.types.is_float_dtype(dtype)
    return pd.api.types.is_bool_dtype(dtype)


def _where(df: pd.DataFrame, pos: int, col: str, source: str | None) -> str:
    prefix = f"{source}: " if source else ""
    label = df.index[pos]
    at = f"row {pos}" if label == pos else f"row {pos} (index {label!r})"
    return f"{prefix}{at}, column {col!r}"


def _py(value: Any) -> Any:
    """A numpy scalar as the Python value (for readable messages)."""
    return value.item() if isinstance(value, np.generic) else value


def _first(mask: np.ndarray) -> int | None:
    hits = np.flatnonzero(mask)
    return int(hits[0]) if hits.size else None


def validate(
    df: pd.DataFrame, *, source: str | None = None, required: Sequence[str] = tuple(COLUMNS)
) -> None:
    """Check a tidy table; raise ``ValueError`` naming the row and column of the first problem.

    Checks, in this order: required columns present and unique; dtypes of every known column;
    then, row by row, missing or non-finite values, values outside their range or choices,
    and steps and times that do not increase within a sequence (rows of one sequence share
    ``source, design_id, theta_deg, sequence_id``; they may be interleaved with others, the
    row order is the time order). Of the row problems the one with the smallest row number
    is reported.

    Parameters
    ----------
    df
        The table.
    source
        Optional file name put in front of the message.
    required
        The columns that must be present (default: all of ``COLUMNS``; the pressure-sequence
        tables of :mod:`studies.sequences` require fewer).
    """
    prefix = f"{source}: " if source else ""
    dupes = df.columns[df.columns.duplicated()].tolist()
    if dupes:
        raise ValueError(f"{prefix}duplicated column(s) {dupes}")
    missing = [c for c in required if c not in df.columns]
    if missing:
        raise ValueError(f"{prefix}missing column(s) {missing}; required: {list(required)}")
    for col in _known(df):
        if not _kind_ok(df[col.name], col.kind):
            raise ValueError(
                f"{prefix}column {col.name!r} has dtype {df[col.name].dtype}, "
                f"expected {col.kind} ({_DTYPES.get(col.kind, 'str')})"
            )
    if len(df) == 0:
        return
    problems: list[tuple[int, int, str, str]] = []  # (row, check order, column, message)
    for order, col in enumerate(_known(df)):
        values = df[col.name]
        if col.kind == "str":
            if col.choices is not None:
                pos = _first(~values.isin(col.choices).to_numpy())
                if pos is not None:
                    problems.append((pos, order, col.name, (
                        f"value {_py(values.iloc[pos])!r} is not one of {list(col.choices)}")))
            continue
        if col.kind == "bool":
            continue
        arr = values.to_numpy(dtype=float)
        pos = _first(~np.isfinite(arr))
        if pos is not None:
            problems.append((pos, order, col.name, f"value {_py(arr[pos])!r} is not finite"))
            continue
        lo = -math.inf if col.low is None else col.low
        hi = math.inf if col.high is None else col.high
        pos = _first((arr < lo) | (arr > hi))
        if pos is not None:
            unit = f" {col.unit}" if col.unit else ""
            problems.append((pos, order, col.name, (f"value {_py(values.iloc[pos])!r}{unit} "
                                                    f"is outside the allowed range [{lo}, {hi}]")))
    key = [c for c in _SEQUENCE_KEY if c in df.columns]
    groups = df.groupby(key, sort=False, dropna=False)
    for order, name in ((len(_ALL), "step"), (len(_ALL) + 1, "time_s")):
        if name not in df.columns:
            continue
        diff = groups[name].diff().to_numpy(dtype=float)
        pos = _first(diff <= 0)
        if pos is not None:
            prev = df[name].iloc[pos] - diff[pos]
            seq = ", ".join(f"{k}={_py(df[k].iloc[pos])!r}" for k in key)
            problems.append((pos, order, name, (
                f"{name} {_py(df[name].iloc[pos])!r} does not increase (the previous row of "
                f"the sequence {seq} has {_py(prev)!r})")))
    if problems:
        pos, _, col, message = min(problems)
        raise ValueError(f"{_where(df, pos, col, source)}: {message}")


def empty_table() -> pd.DataFrame:
    """A tidy table with no rows and the required columns in their canonical dtypes."""
    return pd.DataFrame({c.name: pd.Series(dtype=_DTYPES.get(c.kind, object))
                         for c in COLUMNS.values()})


def conform(df: pd.DataFrame) -> pd.DataFrame:
    """A copy with known columns cast to their canonical dtypes, in schema order, extras last.

    Integer-valued float columns become int64 for ``int`` columns; values that do not convert
    exactly raise ``ValueError`` naming the column.
    """
    out = {}
    for col in [*_ALL.values()]:
        if col.name not in df.columns:
            continue
        s = df[col.name]
        if col.kind == "str":
            out[col.name] = s.astype(str)
        elif col.kind == "int" and not pd.api.types.is_integer_dtype(s.dtype):
            arr = s.to_numpy(dtype=float)
            if not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr)):
                raise ValueError(f"column {col.name!r} holds non-integer values")
            out[col.name] = pd.Series(arr.astype("int64"), index=df.index)
        else:
            out[col.name] = s.astype(_DTYPES[col.kind])
    for name in df.columns:
        if name not in _ALL:
            out[name] = df[name]
    return pd.DataFrame(out, index=df.index).reset_index(drop=True)


def content_id(*parts: str) -> str:
    """A short stable id (16 hex digits of SHA-256) of the given strings, e.g. content hashes."""
    return hashlib.sha256("\x1f".join(parts).encode()).hexdigest()[:16]


def software_versions() -> dict[str, str]:
    """Versions of Python and the packages that produce and read the datasets."""
    found = {"python": platform.python_version()}
    for pkg in ("spa-twin", "numpy", "pandas", "pyarrow", "scipy", "sfepy"):
        try:
            found[pkg] = version(pkg)
        except PackageNotFoundError:
            continue
    return found


def _full_meta(meta: dict[str, Any] | None, columns) -> dict[str, Any]:
    full = dict(meta or {})
    full.setdefault("schema_version", SCHEMA_VERSION)
    # the units of the table's columns only: a new optional column must not change the
    # metadata of files without it (the shipped bench regenerates bit for bit)
    full.setdefault("units", {c.name: c.unit for c in _ALL.values()
                              if c.unit and c.name in columns})
    full.setdefault("software", software_versions())
    return full


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"metadata value of type {type(obj).__name__} is not JSON-serialisable")


def _dumps(meta: dict[str, Any]) -> str:
    return json.dumps(meta, default=_json_default, sort_keys=True, allow_nan=False)


def sidecar_path(path: str | os.PathLike) -> Path:
    """The JSON file with a CSV dataset's metadata: ``<name>.csv`` -> ``<name>.csv.meta.json``."""
    p = Path(path)
    return p.with_name(p.name + ".meta.json")


def _format(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in (".parquet", ".csv"):
        raise ValueError(f"dataset path must end in .parquet or .csv, got {str(path)!r}")
    return suffix[1:]


def write_dataset(
    df: pd.DataFrame,
    path: str | os.PathLike,
    meta: dict | None = None,
    *,
    required: Sequence[str] = tuple(COLUMNS),
    outputs: OutputSet | None = None,
) -> Path:
    """Validate ``df`` and write it atomically as Parquet or CSV (chosen by the suffix).

    Parameters
    ----------
    df
        A tidy table (see :func:`validate`).
    path
        ``*.parquet`` (metadata in the schema metadata) or ``*.csv`` (metadata in the sidecar
        :func:`sidecar_path`).
    meta
        JSON-serialisable metadata (material, mesh, solver statistics, seed, ...). The schema
        version, column units and software versions are added unless given.
    required
        Columns that must be present (see :func:`validate`).
    outputs
        Stage the file(s) in this output set of the caller (committed with the command's
        other outputs); default: a set of their own, committed before returning.

    Returns
    -------
    Path
        The written file (with ``outputs``: where it will be once the set is committed).
    """
    path = Path(path)
    fmt = _format(path)
    validate(df, source=str(path), required=required)
    table_df = conform(df)
    text = _dumps(_full_meta(meta, set(table_df.columns)))
    with output_set() if outputs is None else contextlib.nullcontext(outputs) as outs:
        tmp = outs.file(path)
        if fmt == "parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            table = pa.Table.from_pandas(table_df, preserve_index=False)
            table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                                   META_KEY: text.encode()})
            pq.write_table(table, tmp)
        else:
            table_df.to_csv(tmp, index=False, lineterminator="\n")
            full = json.loads(text)
            full[_CSV_TABLE_KEY] = {"rows": len(table_df), "sha256": _sha256(tmp)}
            outs.file(sidecar_path(path)).write_text(_dumps(full))
    logger.debug("wrote %d rows to %s", len(table_df), path)
    return path


_CSV_TABLE_KEY = "table"


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _check_sidecar(path: Path, meta: dict[str, Any], n_rows: int) -> None:
    """Refuse a CSV table that is not the one its sidecar describes (row count and SHA-256)."""
    recorded = meta.pop(_CSV_TABLE_KEY, None)
    if recorded is None:  # a sidecar from before the check, or written by hand
        return
    found = {"rows": n_rows, "sha256": _sha256(path)}
    if found != {k: recorded.get(k) for k in found}:
        raise ValueError(
            f"{path}: the table does not match its sidecar {sidecar_path(path).name} (sidecar: "
            f"{recorded.get('rows')} rows, sha256 {str(recorded.get('sha256'))[:12]}; table: "
            f"{n_rows} rows, sha256 {found['sha256'][:12]}); they come from different writes. "
            "Write the dataset again, or delete the sidecar to read the table without metadata")


def _check_csv_rows(path: Path) -> None:
    """Refuse a CSV with a row of more or fewer fields than its header (a truncated file, an
    extra field), naming the line: pandas would say "Error tokenizing data" or "cannot safely
    convert passed user dtype of bool"."""
    import csv

    from studies.errors import InputFileError

    with open(path, newline="", encoding="utf-8-sig") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if not header:
            raise InputFileError(f"{path}: empty file (no header line)")
        for row in reader:
            if row and len(row) != len(header):
                raise InputFileError(
                    f"{path}: line {reader.line_num} has {len(row)} fields but the header has "
                    f"{len(header)} (a truncated file or an extra field); repair or rewrite it")


def _read_csv(path: Path) -> pd.DataFrame:
    from studies.errors import InputFileError

    _check_csv_rows(path)
    header = pd.read_csv(path, nrows=0).columns
    dtypes = {}
    na_values = {}
    for name in header:
        col = _ALL.get(name)
        if col is None:
            continue
        dtypes[name] = str if col.kind == "str" else _DTYPES[col.kind]
        if col.kind == "float":
            na_values[name] = ["", "nan", "NaN"]
    try:
        return pd.read_csv(path, dtype=dtypes, keep_default_na=False, na_values=na_values)
    except (ValueError, pd.errors.ParserError) as exc:  # e.g. a word in a number column
        raise InputFileError(f"{path}: a value does not fit its column's type "
                             f"({' '.join(str(exc).split())}); repair or rewrite it") from None


def read_dataset(
    path: str | os.PathLike, *, required: Sequence[str] = tuple(COLUMNS)
) -> tuple[pd.DataFrame, dict[str, Any]]:
    """Read a dataset written by :func:`write_dataset`; returns ``(df, meta)``, validated."""
    path = Path(path)
    fmt = _format(path)
    if not path.is_file():
        raise FileNotFoundError(f"dataset {str(path)!r} does not exist")
    if fmt == "parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        from studies.errors import InputFileError

        try:
            table = pq.read_table(path)
        except (pa.ArrowException, OSError) as exc:
            raise InputFileError(f"{path}: not a readable Parquet file (truncated or corrupt: "
                                 f"{exc}); write it again") from None
        raw = (table.schema.metadata or {}).get(META_KEY)
        meta = json.loads(raw) if raw else {}
        df = table.to_pandas()
    else:
        side = sidecar_path(path)
        meta = json.loads(side.read_text()) if side.is_file() else {}
        df = _read_csv(path)
        _check_sidecar(path, meta, len(df))
    df = conform(df)
    validate(df, source=str(path), required=required)
    return df, meta
