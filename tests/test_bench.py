"""The virtual bench: its statistics match its parameters; reproducible from the seed.

The nominal curves here are the closed-form ``ArcCurve`` (tests/_data_curves.py) so the bench
model itself is tested fast; the shipped dataset comes from real FEA curves.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest
from _data_curves import ArcCurve

from studies.bench import (
    bench_dataset,
    bench_trace,
    bench_truth,
    hysteresis_loop,
    loop_area,
    play_hysteresis,
)
from studies.bench_params import PRINTED_THETAS_DEG, BenchParams
from studies.curves import AngleInterpolatedCurves
from studies.schema import write_dataset
from studies.sequences import generate_sequences

THETAS = (35.0, 60.0, 90.0, 120.0, 145.0)
QUIET = BenchParams(hysteresis_mpa=0.0, settle_tau_s=0.0, creep_fraction=0.0, noise_mm=0.0,
                    outlier_rate=0.0)


@pytest.fixture(scope="module")
def interp():
    return AngleInterpolatedCurves({t: ArcCurve(t) for t in THETAS})


@pytest.fixture(scope="module")
def seqs():
    return generate_sequences()


@pytest.fixture(scope="module")
def paper(interp, seqs):
    return bench_dataset(interp, seqs, BenchParams(), seed=0, n_test=16, n_test_steps=334)


def test_paper_shape(paper):
    df, meta = paper
    assert len(df) == 1128 and df["sequence_id"].nunique() == 52
    assert df.groupby("theta_deg")["sequence_id"].nunique().to_dict() == {
        t: 13 for t in PRINTED_THETAS_DEG}
    per_split = df.groupby("split")
    assert per_split["sequence_id"].nunique().to_dict() == {"test": 16, "train": 36}
    assert per_split.size().to_dict() == {"test": 334, "train": 794}
    assert sorted(meta["split"]["test"]) == sorted(df.loc[df.split == "test", "sequence_id"]
                                                   .unique().tolist())
    assert df["pressure_mpa"].min() == pytest.approx(0.1)
    assert df["pressure_mpa"].max() == pytest.approx(0.6)
    assert meta["synthetic"] is True and (df["source"] == "bench").all()


def test_noise_level_matches_parameter(interp, seqs):
    for noise in (0.3, 0.1):
        df, _ = bench_dataset(interp, seqs, dataclasses.replace(BenchParams(), noise_mm=noise))
        ok = ~df["outlier"]
        err = np.concatenate([df.loc[ok, f"{a}_mm"] - df.loc[ok, f"{a}_true_mm"] for a in "xyz"])
        assert err.std() == pytest.approx(noise, rel=0.05)
        assert abs(err.mean()) < 4 * noise / np.sqrt(len(err))


def test_outliers_are_rare_and_far(interp, seqs):
    params = dataclasses.replace(BenchParams(), outlier_rate=0.05, noise_mm=0.0, outlier_mm=8.0)
    df, meta = bench_dataset(interp, seqs, params, seed=1)
    n = int(df["outlier"].sum())
    assert meta["n_outliers"] == n
    assert abs(n - 0.05 * 1128) < 4 * np.sqrt(1128 * 0.05 * 0.95)
    dist = np.linalg.norm(df[["x_mm", "y_mm", "z_mm"]].to_numpy()
                          - df[["x_true_mm", "y_true_mm", "z_true_mm"]].to_numpy(), axis=1)
    np.testing.assert_allclose(dist[df["outlier"]], 8.0, rtol=1e-12)
    assert (dist[~df["outlier"]] == 0).all()


def test_play_operator_closed_form():
    params = BenchParams(hysteresis_mpa=0.1, n_play=1)
    path = np.array([0.0, 0.3, 0.5, 0.45, 0.2, 0.35])
    # one play of radius 0.1 starting at 0: follows p - r up, holds inside the band, p + r down
    np.testing.assert_allclose(play_hysteresis(path, params), [0, 0.2, 0.4, 0.4, 0.3, 0.3])
    # rate independence: repeating values or refining a monotone stretch changes nothing
    fine = np.concatenate([np.linspace(0, 0.5, 11), np.linspace(0.5, 0.2, 7)])
    assert play_hysteresis(fine, params)[-1] == pytest.approx(0.3)


def test_loop_area_positive_and_growing(interp):
    areas = [loop_area(*hysteresis_loop(interp, 60.0, dataclasses.replace(
        BenchParams(), hysteresis_mpa=h))[["pressure_mpa", "z_mm"]].to_numpy().T)
        for h in (0.0, 0.02, 0.04, 0.08)]
    assert areas[0] == pytest.approx(0.0, abs=1e-9)
    assert all(b > a > -1e-12 for a, b in zip(areas, areas[1:], strict=False))
    assert areas[1] > 0.1  # MPa mm: a visible loop


def test_loop_area_closed_form():
    square = np.array([[0, 0], [1, 0], [1, 2], [0, 2]], dtype=float)
    assert loop_area(square[:, 0], square[:, 1]) == pytest.approx(2.0)


def test_same_pressure_from_below_moves_less(paper):
    df, _ = paper
    df = df.sort_values(["sequence_id", "step"])
    d = df.groupby("sequence_id")["pressure_mpa"].diff()
    travel = df["z_true_mm"].abs()  # rest at z = 0; the arc bends toward -z
    gaps = []
    for (_theta, _p), g in df.assign(d=d, travel=travel).dropna().groupby(["theta_deg",
                                                                          "pressure_mpa"]):
        up, down = g[g.d > 0].travel, g[g.d < 0].travel
        if len(up) >= 3 and len(down) >= 3:
            gaps.append(down.median() - up.median())
    assert len(gaps) > 10 and np.mean(np.array(gaps) > 0) > 0.9


def test_material_warp_closed_form(interp):
    params = dataclasses.replace(QUIET, stiffness_ratio=1.25, nonlinearity=1.3)
    p = np.array([0.1, 0.35, 0.6, 0.2])
    truth = bench_truth(interp, 60.0, p, np.full(4, 5.0), params)
    rest = ArcCurve(60.0).tip_at([0.0])
    expected = rest + (ArcCurve(60.0).tip_at(0.6 * (p / 0.6) ** 1.3) - rest) / 1.25
    np.testing.assert_allclose(truth, expected, rtol=1e-12, atol=1e-12)


def test_settling_is_first_order_between_steps(interp):
    params = dataclasses.replace(QUIET, settle_tau_s=2.0)
    p, hold = np.array([0.2, 0.5]), np.array([3.0, 10.0])
    static = bench_truth(interp, 60.0, p, hold, QUIET)
    offsets = np.array([0.0, 1.0, 2.0, 6.0])
    got = bench_truth(interp, 60.0, p, hold, params, step_of=np.ones(4, int), offset_s=offsets)
    start = static[0] + (ArcCurve(60.0).tip_at([0.0])[0] - static[0]) * np.exp(-3.0 / 2.0)
    expected = static[1] + (start - static[1]) * np.exp(-offsets / 2.0)[:, None]
    np.testing.assert_allclose(got, expected, rtol=1e-12)


def test_settling_and_creep_visible_in_recordings(interp, seqs):
    df, _ = bench_dataset(interp, seqs, dataclasses.replace(BenchParams(), noise_mm=0.0,
                                                            outlier_rate=0.0))
    static, _ = bench_dataset(interp, seqs, dataclasses.replace(
        BenchParams(), noise_mm=0.0, outlier_rate=0.0, settle_tau_s=0.0, creep_fraction=0.0))
    lag = (df["z_true_mm"] - static["z_true_mm"]).abs().to_numpy()
    hold = seqs["hold_s"].to_numpy()
    assert lag.max() > 0.1  # mm: the dynamics show
    assert np.median(lag[hold < 2.0]) > 2 * np.median(lag[hold > 8.0])  # short holds lag more
    trace = bench_trace(interp, 60.0, seqs[seqs.sequence_id == 0], BenchParams())
    t0 = seqs.loc[seqs.sequence_id == 0, "time_s"].to_numpy()
    within = trace[(trace.time_s > t0[1]) & (trace.time_s < t0[2])]["z_true_mm"].to_numpy()
    assert len(within) > 5 and np.all(np.diff(np.sign(np.diff(within))) == 0)  # monotone approach


def test_truth_at_any_angle_mirror_symmetric(interp, seqs):
    seq = seqs[seqs.sequence_id == 3]
    args = (seq["pressure_mpa"], seq["hold_s"], BenchParams())
    a, b = bench_truth(interp, 72.0, *args), bench_truth(interp, 108.0, *args)
    np.testing.assert_allclose(a[:, [0, 2]], b[:, [0, 2]], rtol=1e-10)
    np.testing.assert_allclose(a[:, 1], -b[:, 1], atol=1e-9)
    exact = bench_truth(AngleInterpolatedCurves({72.0: ArcCurve(72.0)}), 72.0, *args)
    dense = AngleInterpolatedCurves({t: ArcCurve(t) for t in np.arange(35.0, 146.0, 5.0)})
    # interpolated across angles: 0.5 mm off between 30-deg nodes, far closer every 5 deg
    assert np.abs(a - exact).max() < 0.5
    assert np.abs(bench_truth(dense, 72.0, *args) - exact).max() < 0.01
    with pytest.raises(ValueError, match=r"theta_deg must be within the known angles"):
        bench_truth(interp, 150.0, *args)


def test_bit_for_bit_from_the_seed(interp, seqs, tmp_path, paper):
    again = bench_dataset(interp, seqs, BenchParams(), seed=0, n_test=16, n_test_steps=334)
    pd.testing.assert_frame_equal(again[0], paper[0], check_exact=True)
    assert again[1] == paper[1]
    write_dataset(paper[0], tmp_path / "a.parquet", paper[1])
    write_dataset(again[0], tmp_path / "b.parquet", again[1])
    assert (tmp_path / "a.parquet").read_bytes() == (tmp_path / "b.parquet").read_bytes()
    other, _ = bench_dataset(interp, seqs, BenchParams(), seed=1)
    assert not np.array_equal(other["x_mm"], paper[0]["x_mm"])
    np.testing.assert_array_equal(other["x_true_mm"], paper[0]["x_true_mm"])


def test_bad_params_name_the_parameter():
    with pytest.raises(ValueError, match=r"noise_mm must be >= 0, got -0.1"):
        BenchParams(noise_mm=-0.1)
    with pytest.raises(ValueError, match=r"creep_fraction must be in \[0, 1\), got 1.0"):
        BenchParams(creep_fraction=1.0)


@pytest.mark.slow
def test_plot_png(interp, seqs, paper, tmp_path):
    from studies.plots_data import plot_bench

    path = plot_bench(paper[0], seqs, interp, BenchParams(), tmp_path / "bench.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 20_000


def test_cli_bench_regenerates_bit_for_bit(tmp_path, monkeypatch, capsys):
    from _data_curves import arc_curve

    import fea
    from studies.cli import main
    from studies.schema import read_dataset

    monkeypatch.setattr(fea, "response_curve", arc_curve)
    monkeypatch.setattr(fea.ResponseCurve, "load", ArcCurve.load)
    argv = ["bench", "--cache-dir", str(tmp_path / "cache"), "--no-progress"]
    assert main([*argv, "--out", str(tmp_path / "a.parquet")]) == 0
    assert "wrote 1128 steps in 52 sequences at 35, 60, 120, 145 deg" in capsys.readouterr().out
    assert main([*argv, "--out", str(tmp_path / "b.parquet")]) == 0  # curves from the cache
    a, meta = read_dataset(tmp_path / "a.parquet")
    b, _ = read_dataset(tmp_path / "b.parquet")
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    assert meta["synthetic"] is True and meta["regenerate"].startswith("spatwin bench --out ")
    assert "--noise-mm 0.3" in meta["regenerate"] and "--seed 0" in meta["regenerate"]
    assert a.groupby("split").size().to_dict() == {"test": 334, "train": 794}
    assert (tmp_path / "a.parquet").stat().st_size < 1_000_000


def test_shipped_dataset_is_paper_shaped_and_labelled():
    from pathlib import Path

    from studies.schema import read_dataset

    path = Path(__file__).parents[1] / "studies" / "data" / "bench.parquet"
    df, meta = read_dataset(path)
    assert path.stat().st_size < 1_000_000
    assert meta["synthetic"] is True and "NOT lab measurements" in meta["description"]
    assert meta["regenerate"].startswith("spatwin bench --out ")
    assert len(df) == 1128 and df["sequence_id"].nunique() == 52
    assert sorted(df["theta_deg"].unique()) == list(PRINTED_THETAS_DEG)
    assert df.groupby("split").size().to_dict() == {"test": 334, "train": 794}
    assert df.groupby("split")["sequence_id"].nunique().to_dict() == {"test": 16, "train": 36}
    assert set(meta["fea"]["curves"]) >= {"35", "60", "120", "145"}
    noise = (df.loc[~df.outlier, "z_mm"] - df.loc[~df.outlier, "z_true_mm"]).std()
    assert noise == pytest.approx(meta["bench_params"]["noise_mm"], rel=0.1)


def test_shipped_curves_are_the_default_fea_at_every_study_angle(tmp_path):
    # `make run` takes its FEA from these curves only if their content hash is the default
    # settings' (else it solves 23 angles): changing an FEA default means regenerating them
    from pathlib import Path

    import numpy as np

    from studies.shipped import read_curves_table
    from studies.sweep import seed_cache

    curves = read_curves_table(Path(__file__).parents[1] / "studies" / "data"
                               / "bench_curves.parquet")
    assert sorted(curves) == list(np.arange(35.0, 146.0, 5.0))
    assert seed_cache(curves, cache_dir=tmp_path) == sorted(curves)
    for theta, c in curves.items():
        assert c.meta["solver"]["mixed"] and c.meta["mesh"]["order"] == 2
        assert np.linalg.norm(c.tip_mm[-1] - c.tip_mm[0]) > 10.0, theta  # P2: no locking
