"""Tracking CSV import: round trip, units, mapping; every bad input has its own message and
leaves no output file."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from studies.cli import main
from studies.importer import import_csv
from studies.schema import read_dataset

HEADER = "time_s,pressure_mpa,x_mm,y_mm,z_mm"


def _rows(n=5, t0=0.0, seed=0):
    rng = np.random.default_rng(seed)
    t = t0 + np.cumsum(rng.uniform(0.5, 4.0, n))
    p = rng.choice([0.1, 0.2, 0.35, 0.5, 0.6], n)
    xyz = rng.normal([98.0, 1.0, -12.0], 3.0, (n, 3))
    return t, p, xyz


def _write(path, header, rows):
    path.write_text(header + "\n" + "".join(",".join(map(str, r)) + "\n" for r in rows))
    return path


def _file(tmp_path, name="a.csv", seed=0):
    t, p, xyz = _rows(seed=seed)
    return _write(tmp_path / name, HEADER, [[*a, *b] for a, b in zip(np.c_[t, p], xyz,
                                                                      strict=True)])


def test_round_trip_one_file_per_sequence(tmp_path):
    files = [_file(tmp_path, "a.csv", 0), _file(tmp_path, "b.csv", 1)]
    df, meta = import_csv(files, theta_deg=[35.0, 60.0], out=tmp_path / "exp.parquet")
    back, meta_back = read_dataset(tmp_path / "exp.parquet")
    pd.testing.assert_frame_equal(back, df)
    src = pd.read_csv(files[1])
    part = back[back.sequence_id == 1]
    np.testing.assert_array_equal(part[["time_s", "pressure_mpa", "x_mm", "y_mm", "z_mm"]],
                                  src.to_numpy())  # values kept exactly
    assert (back.source == "experiment").all() and back.step.tolist() == [0, 1, 2, 3, 4] * 2
    assert back.groupby("sequence_id").theta_deg.first().tolist() == [35.0, 60.0]
    assert meta_back["sequences"][1] == {"sequence_id": 1, "file": str(files[1]), "label": ""}


def test_units_mapping_and_sequence_column(tmp_path):
    t, p, xyz = _rows(6)
    seq = ["run7", "run7", "run7", "run9", "run9", "run9"]
    rows = [[s, 1e3 * ti, 1e3 * pi, *(v / 1e3 for v in r), 120]
            for s, ti, pi, r in zip(seq, t, p, xyz, strict=True)]
    path = _write(tmp_path / "cam.csv", "Run,t [ms],Valve (kPa),X_m,y [m],tip_z (m),angle_deg",
                  rows)
    df, meta = import_csv(path, columns={"pressure": "Valve (kPa)"})
    np.testing.assert_allclose(df.time_s, t, rtol=1e-12)
    np.testing.assert_allclose(df.pressure_mpa, p, rtol=1e-12)
    np.testing.assert_allclose(df[["x_mm", "y_mm", "z_mm"]], xyz, rtol=1e-12)
    assert df.sequence_id.tolist() == [0, 0, 0, 1, 1, 1] and df.step.tolist() == [0, 1, 2] * 2
    assert [s["label"] for s in meta["sequences"]] == ["run7", "run9"]
    assert (df.theta_deg == 120.0).all()
    assert meta["units_in"] == {"time": "ms", "pressure": "kpa", "length": "m", "angle": "deg"}
    bar = _write(tmp_path / "bar.csv", "t,p,x,y,z", [[1, 6, 0.1, 0, 0], [2, 1, 0.09, 0, -0.01]])
    df, _ = import_csv(bar, theta_deg=90, pressure_unit="bar", length_unit="m")
    assert df.pressure_mpa.tolist() == [0.6, 0.1] and df.x_mm.tolist() == [100.0, 90.0]


def _case(header, rows):
    return lambda tmp: _write(tmp / "bad.csv", header, rows)


def _empty(tmp):
    (tmp / "bad.csv").write_bytes(b"")
    return tmp / "bad.csv"


GOOD = [0.5, 0.2, 98, 1, -3]
CASES = {
    "empty": (_empty, {},
              r"bad.csv: empty file \(no header, no data\)"),
    "header only": (_case(HEADER, []), {}, r"bad.csv: empty file \(a header but no data rows\)"),
    "missing column": (_case("time_s,pressure_mpa,x_mm,y_mm", [GOOD[:4]]), {},
                       r"bad.csv: line 1: missing column for z"),
    "duplicated column": (_case(HEADER + ",x_mm", [GOOD + [1]]), {},
                          r"bad.csv: line 1: duplicated column 'x_mm' \(columns 3 and 6\)"),
    "duplicated quantity": (_case(HEADER + ",x", [GOOD + [1]]), {},
                            r"bad.csv: line 1: duplicated column for x: 'x_mm' and 'x'"),
    "non-numeric": (_case(HEADER, [GOOD, [1.0, "0.3MPa", 98, 1, -3]]), {},
                    r"bad.csv: line 3 \(data row 2\), column 'pressure_mpa': non-numeric value "
                    r"'0.3MPa'"),
    "empty cell": (_case(HEADER, [GOOD, [1.0, 0.3, 98, "", -3]]), {},
                   r"line 3 \(data row 2\), column 'y_mm': empty cell"),
    "nan": (_case(HEADER, [GOOD, [1.0, 0.3, "nan", 1, -3]]), {},
            r"line 3 \(data row 2\), column 'x_mm': value 'nan' is not finite"),
    "inf": (_case(HEADER, [GOOD, [1.0, *GOOD[1:]], [2.0, 0.3, 98, 1, "-inf"]]), {},
            r"line 4 \(data row 3\), column 'z_mm': value '-inf' is not finite"),
    "time backwards": (_case(HEADER, [GOOD, [0.4, 0.3, 98, 1, -3]]), {},
                       r"line 3 \(data row 2\), column 'time_s': time 0.4 s does not increase "
                       r"\(line 2 has 0.5 s\)"),
    "time repeated in a sequence": (
        _case("seq," + HEADER, [["A", *GOOD], ["B", *GOOD], ["A", *GOOD]]), {},
        r"line 4 \(data row 3\), column 'time_s': .* of sequence 'A'"),
    "pressure out of range": (_case(HEADER, [GOOD, [1.0, 0.65, 98, 1, -3]]), {},
                              r"line 3 \(data row 2\), column 'pressure_mpa': 0.65 = 0.65 MPa "
                              r"is outside \[0.0, 0.6\] MPa"),
    "pressure out of range in kPa": (
        _case("t,p_kpa,x,y,z", [[0, 100, 1, 1, 1], [1, 700, 1, 1, 1]]), {},
        r"line 3 \(data row 2\), column 'p_kpa': 700.0 = 0.7 MPa is outside \[0.0, 0.6\] MPa"),
    "theta out of range (column)": (_case(HEADER + ",theta", [GOOD + [170]]), {"theta_deg": None},
                                    r"line 2 \(data row 1\), column 'theta': 170.0 = 170.0 deg "
                                    r"is outside \[35.0, 145.0\]"),
    "theta out of range (option)": (_case(HEADER, [GOOD]), {"theta_deg": 10.0},
                                    r"bad.csv: theta_deg must be in \[35.0, 145.0\], got 10.0"),
    "no theta": (_case(HEADER, [GOOD]), {"theta_deg": None}, r"bad.csv: no theta"),
    "theta twice": (_case(HEADER + ",theta", [GOOD + [60]]), {},
                    r"line 1, column 'theta': theta given twice"),
    "mixed units in header": (_case("t,p,x_mm,y_mm,z_m", [[0, 0.2, 1, 1, 1]]), {},
                              r"line 1, column 'z_m': mixed units: length in 'm' here but in "
                              r"'mm' in .*column 'x_mm'"),
    "header contradicts option": (_case(HEADER, [GOOD]), {"length_unit": "m"},
                                  r"column 'x_mm': mixed units: the header says 'mm' but length "
                                  r"unit 'm' was given"),
    "position out of range": (_case("t,p,x_m,y_m,z_m", [[0, 0.2, 0.1, 0, 0], [1, 0.2, 2, 0, 0]]),
                              {}, r"line 3 \(data row 2\), column 'x_m': 2.0 = 2000.0 mm is "
                                  r"outside \[-1000.0, 1000.0\] mm"),
    "ragged row": (_case(HEADER, [GOOD, GOOD[:4]]), {},
                   r"line 3 \(data row 2\): 4 fields but the header has 5"),
    "unknown mapping": (_case(HEADER, [GOOD]), {"columns": {"speed": "x_mm"}},
                        r"column mapping key 'speed' is not one of"),
    "mapped column missing": (_case(HEADER, [GOOD]), {"columns": {"time": "clock"}},
                              r"line 1: missing column 'clock' mapped to time"),
}


@pytest.mark.parametrize("name", list(CASES))
def test_each_bad_input_has_its_message_and_writes_nothing(tmp_path, name):
    make, options, message = CASES[name]
    path = make(tmp_path)
    options = {"theta_deg": 60.0, **options}
    out = tmp_path / "out" / "exp.parquet"
    with pytest.raises(ValueError, match=message):
        import_csv(path, out=out, **options)
    assert not out.parent.exists()


def test_mixed_units_across_files_write_nothing(tmp_path):
    a = _write(tmp_path / "a.csv", "t,p_mpa,x,y,z", [[0, 0.2, 1, 1, 1]])
    b = _write(tmp_path / "b.csv", "t,p_kpa,x,y,z", [[0, 200, 1, 1, 1]])
    out = tmp_path / "exp.csv"
    with pytest.raises(ValueError, match=r"b.csv: line 1, column 'p_kpa': mixed units: pressure "
                                         r"in 'kpa' here but in 'mpa' in .*a.csv"):
        import_csv([a, b], theta_deg=60, out=out)
    assert not out.exists() and not (tmp_path / "exp.csv.meta.json").exists()


def test_cli_import(tmp_path, capsys):
    a, b = _file(tmp_path, "a.csv", 0), _file(tmp_path, "b.csv", 1)
    out = tmp_path / "exp.csv"
    assert main(["import", str(a), str(b), "--theta", "35", "--theta", "145",
                 "--out", str(out)]) == 0
    assert "imported 10 steps in 2 sequences" in capsys.readouterr().out
    df, _ = read_dataset(out)
    assert df.theta_deg.unique().tolist() == [35.0, 145.0]
    bad = _write(tmp_path / "bad.csv", HEADER, [GOOD, [1.0, "x", 98, 1, -3]])
    assert main(["import", str(bad), "--theta", "35", "--out", str(tmp_path / "o.csv")]) == 2
    assert "bad.csv: line 3 (data row 2), column 'pressure_mpa'" in capsys.readouterr().err
    assert not (tmp_path / "o.csv").exists()
