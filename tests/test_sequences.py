"""Pressure sequences: counts, range, irregular holds, two-sided revisits, seeds, files."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from studies.sequences import (
    generate_sequences,
    read_sequences,
    revisit_directions,
    split_sequences,
    write_sequences,
)


@pytest.fixture(scope="module")
def seqs():
    return generate_sequences()


def test_defaults_are_shaped_like_the_study(seqs):
    assert len(seqs) == 1128
    assert seqs["sequence_id"].nunique() == 52
    assert list(seqs.columns) == ["sequence_id", "step", "time_s", "hold_s", "pressure_mpa"]
    assert seqs.groupby("sequence_id").size().min() >= 8


def test_pressures_on_the_grid_within_range(seqs):
    p = seqs["pressure_mpa"].to_numpy()
    assert p.min() == pytest.approx(0.1) and p.max() == pytest.approx(0.6)
    np.testing.assert_allclose(p / 0.05, np.round(p / 0.05), atol=1e-9)
    assert len(np.unique(p)) == 11


def test_steps_go_up_and_down_never_repeat(seqs):
    d = seqs.groupby("sequence_id")["pressure_mpa"].diff().dropna()
    assert (d != 0).all()
    assert (d > 0).mean() == pytest.approx(0.5, abs=0.1)


def test_times_follow_irregular_holds(seqs):
    for _, s in seqs.groupby("sequence_id"):
        assert s["time_s"].iloc[0] == 0.0
        np.testing.assert_allclose(np.diff(s["time_s"]), s["hold_s"].iloc[:-1], rtol=1e-12)
    h = seqs["hold_s"]
    assert h.min() >= 1.0 and h.max() <= 12.0
    assert h.std() / h.mean() > 0.4  # irregular, not a fixed period


def test_every_sequence_revisits_a_pressure_from_both_sides(seqs):
    both_levels = set()
    for _, s in seqs.groupby("sequence_id"):
        seen = revisit_directions(s["pressure_mpa"].to_numpy())
        two_sided = {p for p, d in seen.items() if d == {"up", "down"}}
        assert two_sided
        both_levels |= two_sided
    assert len(both_levels) >= 8  # across the data most levels are reached from both sides


def test_revisit_directions_closed_form():
    assert revisit_directions([0.3, 0.5, 0.3, 0.1, 0.3]) == {
        0.5: {"up"}, 0.3: {"up", "down"}, 0.1: {"down"}}


def test_seeded_reproducible():
    a = generate_sequences(n_sequences=5, n_steps=60, seed=3)
    pd.testing.assert_frame_equal(a, generate_sequences(n_sequences=5, n_steps=60, seed=3))
    assert not a.equals(generate_sequences(n_sequences=5, n_steps=60, seed=4))


@pytest.mark.parametrize("kwargs,message", [
    ({"n_steps": 100}, r"n_steps must be >= n_sequences \* min_length = 416, got 100"),
    ({"p_max_mpa": 0.8}, r"need 0 <= p_min_mpa < p_max_mpa <= 0.6 MPa"),
    ({"hold_range_s": (0.0, 3.0)}, r"hold_range_s must satisfy 0 < low <= high"),
    ({"min_length": 2}, r"min_length must be >= 3"),
])
def test_bad_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        generate_sequences(**kwargs)


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_read_from_file(tmp_path, seqs, suffix):
    path = write_sequences(seqs, tmp_path / f"s{suffix}")
    pd.testing.assert_frame_equal(read_sequences(path), seqs)


def test_read_without_hold_derives_it(tmp_path):
    csv = tmp_path / "s.csv"
    csv.write_text("sequence_id,step,time_s,pressure_mpa\n0,0,0,0.2\n0,1,2,0.4\n0,2,6,0.3\n"
                   "1,0,0,0.5\n")
    s = read_sequences(csv)
    assert s["hold_s"].tolist() == [2.0, 4.0, 3.0, 1.0]  # last: the median of its sequence


def test_read_refuses_bad_file(tmp_path):
    csv = tmp_path / "s.csv"
    csv.write_text("sequence_id,step,time_s,pressure_mpa\n0,0,0,0.2\n0,1,2,0.9\n")
    with pytest.raises(ValueError, match=r"s.csv: row 1, column 'pressure_mpa'"):
        read_sequences(csv)


def test_split_is_stratified_and_exact(seqs):
    lengths = seqs.groupby("sequence_id").size()
    strata = pd.Series(np.array([35.0, 60.0, 120.0, 145.0])[lengths.index % 4],
                       index=lengths.index)
    split = split_sequences(lengths, n_test=16, n_test_steps=334, strata=strata, seed=0)
    assert (split == "test").sum() == 16 and lengths[split == "test"].sum() == 334
    assert pd.crosstab(strata, split)["test"].tolist() == [4, 4, 4, 4]
    pd.testing.assert_series_equal(
        split, split_sequences(lengths, n_test=16, n_test_steps=334, strata=strata, seed=0))
    with pytest.raises(ValueError, match="cannot be shared out evenly"):
        split_sequences(lengths, n_test=15, strata=strata)


def test_cli_writes_the_default_table(tmp_path, capsys):
    from studies.cli import main

    out = tmp_path / "seqs.csv"
    assert main(["sequences", "--out", str(out), "--seed", "0"]) == 0
    assert "wrote 1128 steps in 52 sequences" in capsys.readouterr().out
    pd.testing.assert_frame_equal(read_sequences(out), generate_sequences(seed=0))
