"""Generic channel recordings: any columns, one trial per file or per group, clear refusals."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from studies.channels import ChannelDataError, read_trials


def _write(path, frame, bom=False):
    text = frame.to_csv(index=False)
    path.write_bytes(("\ufeff" if bom else "").encode() + text.encode())
    return path


def _frame(n=5, t0=0.0):
    t = t0 + 0.1 * np.arange(n)
    return pd.DataFrame({"time_s": t, "u1": np.arange(n), "u2": -np.arange(n),
                         "x_cm": t * 2, "y_cm": t * 3})


def test_one_trial_per_file_from_a_glob_in_file_order(tmp_path):
    for k in (2, 1):
        _write(tmp_path / f"trial0{k}.csv", _frame(3 + k))
    trials = read_trials([tmp_path / "trial*.csv"], inputs=["u1", "u2"], outputs=["x_cm", "y_cm"],
                         time="time_s")
    assert [t.name for t in trials] == ["trial01", "trial02"]
    assert trials[1].inputs.shape == (5, 2) and trials[1].outputs.shape == (5, 2)
    np.testing.assert_allclose(trials[1].outputs[:, 1], 3 * trials[1].time_s)


def test_a_group_column_splits_a_parquet_file(tmp_path):
    frame = pd.concat([_frame(4).assign(trial="a"), _frame(3).assign(trial="b")])
    frame.to_parquet(tmp_path / "all.parquet")
    trials = read_trials([tmp_path / "all.parquet"], inputs=["u1"], outputs=["x_cm"],
                         time="time_s", group="trial")
    assert [(t.name, len(t.inputs)) for t in trials] == [("all:a", 4), ("all:b", 3)]


def test_an_excel_byte_order_mark_is_read(tmp_path):
    path = _write(tmp_path / "bom.csv", _frame(), bom=True)
    [trial] = read_trials([path], inputs=["time_s", "u1"], outputs=None)
    assert trial.outputs is None and trial.inputs[0, 0] == 0.0


@pytest.mark.parametrize(
    ("edit", "kwargs", "match"),
    [
        (lambda f: f.drop(columns="u2"), {}, r"no input column 'u2'; the file has"),
        (lambda f: f.assign(x_cm=["1", "2", "abc", "4", "5"]), {}, r"row 3, column 'x_cm': 'abc'"),
        (lambda f: f.assign(u1=[0, 1, np.nan, 3, 4]), {}, r"row 3, column 'u1': an empty cell"),
        (lambda f: f.assign(time_s=[0, 0.1, 0.1, 0.3, 0.4]), {}, r"row 3, column 'time_s'"),
        (lambda f: f, {"group": "trial"}, r"no group column 'trial'"),
        (lambda f: f, {"outputs": ["u1"]}, r"given as both input and output"),
        (lambda f: f.iloc[:1], {}, r"1 samples, fewer than 2"),
    ],
)
def test_bad_recordings_are_refused_naming_file_row_and_column(tmp_path, edit, kwargs, match):
    path = _write(tmp_path / "t.csv", edit(_frame()))
    args = {"inputs": ["u1", "u2"], "outputs": ["x_cm"], "time": "time_s"} | kwargs
    with pytest.raises(ChannelDataError, match=match):
        read_trials([path], **args)


def test_a_row_with_an_extra_field_and_a_missing_file_are_refused(tmp_path):
    path = tmp_path / "ragged.csv"
    path.write_text("time_s,u1,x_cm\n0,1,2\n0.1,1,2,9\n")
    with pytest.raises(ChannelDataError, match=r"ragged.csv: not a readable csv table"):
        read_trials([path], inputs=["u1"], outputs=["x_cm"])
    with pytest.raises(ChannelDataError, match=r"no such file"):
        read_trials([tmp_path / "none*.csv"], inputs=["u1"], outputs=["x_cm"])
    (tmp_path / "a.txt").write_text("x")
    with pytest.raises(ChannelDataError, match=r"a.txt: a .txt file"):
        read_trials([tmp_path / "a.txt"], inputs=["u1"], outputs=["x_cm"])
