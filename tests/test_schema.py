"""The tidy table: round trips keep values and metadata; validate names row and column."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from studies.atomic import atomic_path, atomic_write_text, remove_stale_temps
from studies.schema import COLUMNS, read_dataset, sidecar_path, validate, write_dataset


def _table(n_seq: int = 3, n_steps: int = 5, seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    rows = []
    for sid in range(n_seq):
        t = np.cumsum(rng.uniform(0.5, 5.0, n_steps)) - 0.5
        for k in range(n_steps):
            rows.append({"source": "fea", "design_id": "0123456789abcdef", "theta_deg": 60.0,
                         "sequence_id": sid, "step": k, "time_s": t[k],
                         "pressure_mpa": rng.uniform(0.1, 0.6), "x_mm": rng.normal(95, 3),
                         "y_mm": rng.normal(0, 1) / 3.0, "z_mm": -rng.uniform(0, 30)})
    return pd.DataFrame(rows)


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_round_trip_keeps_values_and_metadata(tmp_path, suffix):
    df = _table()
    df["design_id"] = "000123"  # digits only: must stay a string, not become a number
    df["split"] = np.where(df["sequence_id"] == 2, "test", "train")
    df["x_true_mm"] = df["x_mm"] + 1 / 3
    df["outlier"] = df["step"] == 3
    meta = {"material": {"c10": 1.5e6, "c01": 0.5e6}, "seed": 42, "solver": {"n_iter": [3, 4]}}
    path = write_dataset(df, tmp_path / f"d{suffix}", meta)
    back, meta_back = read_dataset(path)
    pd.testing.assert_frame_equal(back, df, check_exact=True)  # float64 bit-exact
    assert {k: meta_back[k] for k in meta} == meta
    assert meta_back["units"]["pressure_mpa"] == "MPa"
    assert "numpy" in meta_back["software"]
    if suffix == ".csv":
        assert sidecar_path(path).is_file()


def test_columns_carry_units():
    assert [c for c in COLUMNS] == ["source", "design_id", "theta_deg", "sequence_id", "step",
                                    "time_s", "pressure_mpa", "x_mm", "y_mm", "z_mm"]
    assert COLUMNS["x_mm"].unit == "mm" and COLUMNS["time_s"].unit == "s"
    assert COLUMNS["step"].kind == "int" and COLUMNS["theta_deg"].kind == "float"


def _broken(change):
    df = _table()
    change(df)
    return df


def _set(col, row, value):
    def change(df):
        df.loc[row, col] = value
    return change


CASES = [
    ("missing", lambda df: df.pop("z_mm"), r"missing column\(s\) \['z_mm'\]"),
    ("dtype", lambda df: df.__setitem__("step", df["step"].astype(float)),
     r"column 'step' has dtype float64, expected int"),
    ("nan", _set("y_mm", 7, np.nan), r"row 7, column 'y_mm': value nan is not finite"),
    ("inf", _set("x_mm", 4, np.inf), r"row 4, column 'x_mm': value inf is not finite"),
    ("pressure", _set("pressure_mpa", 6, 0.75),
     r"row 6, column 'pressure_mpa': value 0.75 MPa is outside the allowed range \[0.0, 0.6\]"),
    ("theta", _set("theta_deg", 0, 170.0),
     r"row 0, column 'theta_deg': .*outside .*\[35.0, 145.0\]"),
    ("source", _set("source", 9, "lab"), r"row 9, column 'source': value 'lab' is not one of"),
    ("time", _set("time_s", 8, 0.0), r"row 8, column 'time_s': time_s 0.0 does not increase"),
    ("step", _set("step", 12, 1), r"row 12, column 'step': step 1 does not increase"),
    ("duplicate", lambda df: df.insert(3, "x_mm", 0.0, allow_duplicates=True),
     r"duplicated column\(s\) \['x_mm'\]"),
]


@pytest.mark.parametrize("name,change,message", CASES, ids=[c[0] for c in CASES])
def test_each_bad_table_has_its_message_and_writes_nothing(tmp_path, name, change, message):
    df = _broken(change)
    with pytest.raises(ValueError, match=message):
        validate(df)
    out = tmp_path / "bad.parquet"
    with pytest.raises(ValueError, match=message):
        write_dataset(df, out)
    assert list(tmp_path.iterdir()) == []


def test_first_problem_is_reported_by_row():
    df = _table()
    df.loc[10, "x_mm"] = np.nan
    df.loc[3, "pressure_mpa"] = 0.9
    with pytest.raises(ValueError, match=r"^row 3, column 'pressure_mpa'"):
        validate(df)
    df.index = df.index + 100
    with pytest.raises(ValueError, match=r"^f.csv: row 3 \(index 103\), column 'pressure_mpa'"):
        validate(df, source="f.csv")


def test_interleaved_sequences_and_angles_are_separate():
    a, b = _table(1), _table(1)
    b["theta_deg"] = 120.0  # same sequence id at another angle: its own time line
    validate(pd.concat([a, b], ignore_index=True))
    mixed = pd.concat([a, b]).sort_index(kind="stable").reset_index(drop=True)
    validate(mixed)


def test_failed_write_keeps_the_old_file(tmp_path):
    path = tmp_path / "d.parquet"
    write_dataset(_table(), path, {"v": 1})
    with pytest.raises(ValueError):
        write_dataset(_broken(_set("x_mm", 0, np.nan)), path, {"v": 2})
    assert read_dataset(path)[1]["v"] == 1
    with pytest.raises(RuntimeError), atomic_path(path) as tmp:
        tmp.write_bytes(b"half a file")
        raise RuntimeError("writer died")
    assert read_dataset(path)[1]["v"] == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.parquet"]


def test_bad_suffix_and_metadata_are_refused(tmp_path):
    with pytest.raises(ValueError, match=r"must end in .parquet or .csv"):
        write_dataset(_table(), tmp_path / "d.xlsx")
    with pytest.raises(TypeError, match="not JSON-serialisable"):
        write_dataset(_table(), tmp_path / "d.parquet", {"obj": object()})
    assert list(tmp_path.iterdir()) == []


def test_stale_temps_of_dead_writers_are_removed(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    atomic_write_text(tmp_path / "keep.txt", "ok")
    stale = tmp_path / f".d.parquet.{dead.stdout.strip()}.0badc0de.tmp.parquet"
    stale.write_bytes(b"partial")
    live = tmp_path / f".e.parquet.{os.getpid()}.0badc0de.tmp.parquet"
    live.write_bytes(b"in progress")
    assert remove_stale_temps(tmp_path) == [stale]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([live.name, "keep.txt"])
