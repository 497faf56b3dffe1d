"""Scores of models and of reference tables on a source, and the intervals' coverage."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from studies.scoring import score_reference, score_source
from studies.surrogates import Surrogate


def _table(tip: np.ndarray, thetas=(40.0, 90.0)) -> pd.DataFrame:
    """Two angles x two sequences x 5 steps; ``tip`` (20, 3) mm in that order."""
    rows = [(t, s, k) for t in thetas for s in (1, 2) for k in range(5)]
    df = pd.DataFrame(rows, columns=["theta_deg", "sequence_id", "step"])
    df["time_s"] = df["step"] * 2.0
    df["pressure_mpa"] = 0.1 + 0.1 * df["step"]
    df[["x_mm", "y_mm", "z_mm"]] = tip
    return df


class _Shifted:
    """Predicts the target's pressure-proportional tip plus a shift, with a band."""

    def __init__(self, shift_mm: float, half_width_mm: float | None = None) -> None:
        self.shift, self.half = shift_mm, half_width_mm

    def predict(self, X):
        return [np.outer(x[:, 0], [1.0, 2.0, 3.0]) + self.shift for x in X]

    def predict_interval(self, X):
        P = self.predict(X)
        return P, [p - self.half for p in P], [p + self.half for p in P]


class _Banded(Surrogate):
    @property
    def has_interval(self) -> bool:
        return self.model.half is not None

    def predict_interval(self, X, times, Y_true):
        if not self.has_interval:
            return self.predict(X, times, Y_true), None, None
        return self.model.predict_interval(X)


def test_a_reference_table_scores_as_a_model_predicting_it_would():
    rng = np.random.default_rng(0)
    target = _table(rng.normal(size=(20, 3)))
    reference = _table(target[["x_mm", "y_mm", "z_mm"]].to_numpy() + [0.5, -1.0, 2.0])
    pooled, by_theta, errors, preds = score_reference("ref", "fea", target, reference)
    np.testing.assert_allclose([r["rmse_mm"] for r in pooled], [0.5, 1.0, 2.0])
    assert {r["theta_deg"] for r in by_theta} == {40.0, 90.0}
    assert len(errors[0]) == 20 and len(preds) == 4  # one frame per angle and sequence
    assert np.isnan([r["interval_coverage"] for r in pooled]).all()
    with pytest.raises(ValueError, match="does not cover the fea table"):
        score_reference("ref", "fea", target, reference.iloc[:-1])


def test_the_coverage_is_the_share_of_targets_inside_the_interval():
    p = 0.1 + 0.1 * np.tile(np.arange(5), 4)
    exact = np.outer(p, [1.0, 2.0, 3.0])
    noise = np.zeros_like(exact)
    noise[::4, 0] = 1.0  # 5 of the 20 x samples are 1 mm off
    df = _table(exact + noise)
    models = [_Banded("banded", _Shifted(0.0, half_width_mm=0.5)),
              _Banded("plain", _Shifted(0.0))]
    pooled, _, _, preds = score_source(models, "bench-truth", df)
    cover = {(r["model"], r["axis"]): r["interval_coverage"] for r in pooled}
    assert cover[("banded", "x")] == pytest.approx(0.75)
    assert cover[("banded", "y")] == cover[("banded", "z")] == 1.0
    assert np.isnan(cover[("plain", "x")])
    band = pd.concat([f for f in preds if f["model"].iloc[0] == "banded"])
    np.testing.assert_allclose(band["x_hi_mm"] - band["x_lo_mm"], 1.0)
    assert "x_lo_mm" not in pd.concat([f for f in preds if f["model"].iloc[0] == "plain"])
    np.testing.assert_allclose(band["pressure_mpa"], np.tile(p[:5], 4))
