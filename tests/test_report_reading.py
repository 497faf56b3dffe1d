"""The report's header and its "reading the table" paragraphs say what the numbers say."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from geometry import MeshSettings
from studies.generalisation import CALIBRATED_FEA, REFERENCE_GAP
from studies.report_header import data_note, header
from studies.report_reading import reading_the_table, unseen_rmse
from studies.study_config import config_path, load_config

BENCH = {"path": "/x/bench.parquet", "source": "bench", "synthetic": True,
         "bench_params": {"stiffness_ratio": 1.15, "nonlinearity": 1.2}}


def _t3(rows: dict[tuple[str, str], tuple[float, float, float]]) -> pd.DataFrame:
    return pd.DataFrame([{"source": s, "model": m, **{f"rmse_mm_{a}": v[i]
                                                      for i, a in enumerate("xyz")}}
                         for (s, m), v in rows.items()])


QUICK_LIKE = _t3({
    ("bench", "ESN-fixed"): (0.8, 0.6, 1.0), ("bench", "ESN-tuned"): (0.5, 0.6, 1.0),
    ("bench", "LSTM-A"): (0.56, 1.4, 2.4),
    ("fea", "ESN-fixed"): (0.6, 1.3, 2.9), ("fea", "ESN-tuned"): (0.4, 1.3, 2.9),
    ("fea", "LSTM-A"): (0.45, 1.8, 4.4), ("fea", REFERENCE_GAP): (0.34, 1.2, 3.0),
    ("bench-truth", "ESN-tuned"): (0.2, 0.35, 1.1), ("bench-truth", "LSTM-A"): (0.3, 1.1, 2.8),
    ("bench-truth", CALIBRATED_FEA): (0.034, 0.6, 0.3),
})


@pytest.fixture(scope="module")
def quick():
    return load_config(config_path("quick"))


def test_winners_ties_and_the_untuned_axes_come_from_the_numbers(quick):
    text = reading_the_table(QUICK_LIKE, quick, "bench", BENCH)
    assert "(`bench`): x: ESN-tuned (0.500 mm); y: ESN-fixed and ESN-tuned (0.600 mm)" in text
    assert "ESN-tuned equals ESN-fixed on y and z on every source" in text
    assert "8 trials x at most 2 rounds" in text


def test_the_reference_gap_its_share_and_what_the_calibration_closes(quick):
    text = reading_the_table(QUICK_LIKE, quick, "bench", BENCH)
    assert "is 0.340 / 1.200 / 3.000 mm (x / y / z)" in text
    assert "stiffness ratio of 1.15 and a pressure nonlinearity of 1.2" in text
    # the gap over the best learned fea RMSE (0.4, 1.3, 2.9): 85 / 92 / 103 %
    assert "It is 85 / 92 / 103 % of the best learned model's `fea` RMSE" in text
    assert "on z the best model is nearer the nominal FEA than the bench truth" in text
    # 1 - calibrated / gap: 90 / 50 / 90 %
    assert "it closes 90 / 50 / 90 % of the gap" in text


def test_the_reversal_of_the_source_study_is_said_with_its_reason(quick):
    text = reading_the_table(QUICK_LIKE, quick, "bench", BENCH)
    assert "Our result reverses the source study's on `bench`, ESN-tuned beats LSTM-A on x, " \
           "y and z" in text
    assert "This quick run's LSTM has 64 units and trains for 30 epochs" in text
    full = load_config(config_path("paper"))
    text = reading_the_table(QUICK_LIKE, full, "bench", BENCH)
    assert "512 units and trains up to 400 epochs" in text
    assert "does not explain the reversal" in text and "synthetic" in text


def test_no_reversal_when_the_lstm_wins_as_in_the_source_study(quick):
    t3 = _t3({("fea", "ESN-tuned"): (3.0, 3.0, 3.0), ("fea", "LSTM-A"): (1.0, 1.0, 1.0)})
    text = reading_the_table(t3, quick, "bench", BENCH)
    assert "As in the source study, LSTM-A beats ESN-tuned" in text
    assert "reverses" not in text and "reference gap" not in text


def test_the_header_says_data_profile_and_mode(quick):
    text = header(BENCH, quick)
    assert "- **Data**: SYNTHETIC: recordings of the virtual bench" in text
    assert "source `bench`" in text and "experiment" not in text
    assert "- **Bench profile**: default: the nominal FEA warped the same way" in text
    assert "- **Mode**: QUICK. What quick mode cuts: the fixed ESN" in text
    assert "- **FEA mesh**: 4 mm P2 tetrahedra, the default design's default mesh: within 2 %" \
        in text and "3.4-6.5 % (0.1-0.6 MPa) from an edge-graded series" in text
    coarse = header(BENCH, dataclasses.replace(quick, mesh=MeshSettings(size_mm=6.0)))
    assert "- **FEA mesh**: 6 mm P2 tetrahedra; its discretisation error is not measured" in coarse
    hard = header(dict(BENCH, bench_profile="hard"), dataclasses.replace(quick, mode="full"))
    assert "- **Bench profile**: hard: the default bench plus per-print variation" in hard
    assert "- **Mode**: FULL." in hard
    real = header({"path": "lab.parquet", "source": "experiment", "synthetic": False}, quick)
    assert "- **Data**: recorded: real recordings" in real and "source `experiment`" in real
    assert "- **Bench profile**: none (real recordings)" in real


def test_every_figure_title_names_the_mode_and_synthetic_data():
    assert data_note(BENCH, "quick") == \
        "QUICK mode; data: SYNTHETIC (virtual bench, default profile), bench.parquet"
    assert data_note({"path": "lab.csv", "source": "experiment"}, None) == \
        "data: recorded (real), lab.csv"


def _by_theta(model: str, source: str, values: dict[float, tuple[float, float]]
              ) -> pd.DataFrame:
    """Per-angle rows: theta -> (rmse_mm, coverage) on every axis, 10 steps (20 at 90)."""
    return pd.DataFrame([{"model": model, "source": source, "axis": a, "theta_deg": t,
                          "rmse_mm": r, "interval_coverage": c, "n_steps": 20 if t == 90 else 10,
                          "trained_thetas_deg": "35,60"}
                         for t, (r, c) in values.items() for a in "xyz"])


def test_the_unseen_angles_pool_their_steps_and_leave_the_trained_ones_out():
    by = _by_theta("Hybrid", "bench-truth", {35.0: (9.0, 0.0), 60.0: (9.0, 0.0),
                                             90.0: (1.0, 0.9), 120.0: (2.0, 0.6)})
    rmse, n = unseen_rmse(by, "bench-truth", "Hybrid")
    assert n == 2
    np.testing.assert_allclose(rmse, np.sqrt((20 * 1.0 + 10 * 4.0) / 30))
    assert unseen_rmse(by, "fea", "Hybrid") is None
    text = reading_the_table(_t3({("bench-truth", "Hybrid"): (1.0, 1.0, 1.0)}),
                             load_config(config_path("quick")), "bench", BENCH, by)
    # coverage pooled by steps at 90 and 120: (20 * 0.9 + 10 * 0.6) / 30 = 80 %
    assert "Hybrid's covers 80 / 80 / 80 % of the `bench-truth` samples at the 2 angles" in text


def test_the_hybrid_is_compared_with_the_best_pure_esn_at_the_unseen_angles(quick):
    by = pd.concat([_by_theta("Hybrid", "bench-truth", {90.0: (1.0, 0.9)}),
                    _by_theta("ESN-tuned", "bench-truth", {90.0: (2.0, np.nan)}),
                    _by_theta("ESN-fixed", "bench-truth", {90.0: (4.0, np.nan)})])
    t3 = _t3({("bench-truth", m): (1.0, 1.0, 1.0) for m in ("Hybrid", "ESN-tuned")})
    text = reading_the_table(t3, quick, "bench", BENCH, by)
    assert "Hybrid is 1.000 / 1.000 / 1.000 mm from `bench-truth` at the 1 angles never " \
           "trained on, 50 / 50 / 50 % below the best pure ESN there (2.000 / 2.000 / " \
           "2.000 mm: ESN-tuned / ESN-tuned / ESN-tuned)" in text


def test_a_dynamic_prior_hybrid_is_said_to_share_the_bench_s_forms(quick):
    by = pd.concat([_by_theta(m, "bench-truth", {90.0: (v, np.nan)})
                    for m, v in (("Hybrid-dynamic", 0.5), ("ESN-tuned", 2.0))])
    t3 = _t3({("bench-truth", m): (1.0, 1.0, 1.0) for m in ("Hybrid-dynamic", "ESN-tuned")})
    text = reading_the_table(t3, quick, "bench", BENCH, by)
    assert "Hybrid-dynamic is 0.500 / 0.500 / 0.500 mm" in text
    assert "has the very forms the bench makes its SYNTHETIC recordings with" in text
    real = reading_the_table(t3, quick, "experiment", {**BENCH, "synthetic": False}, by)
    assert "very forms" not in real


def test_every_bench_profile_is_described_in_the_header():
    from studies.bench_params import BENCH_PROFILES
    from studies.report_header import PROFILES

    assert set(PROFILES) == set(BENCH_PROFILES)
