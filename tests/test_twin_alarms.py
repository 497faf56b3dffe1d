"""The CUSUM residual detector: its false-alarm rate is the computed one, it finds a shift in the
predicted number of steps, and its rules for rests, holds, dropouts and a new normal hold."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin import DetectorSettings, PredictiveSpread, ResidualDetector, cusum_arl0

P_LEVELS = np.round(np.arange(0.1, 0.61, 0.05), 2)


def commands(rng: np.random.Generator, n: int) -> np.ndarray:
    """Irregular steps on the valve grid, never the same command twice in a row."""
    return P_LEVELS[np.cumsum(rng.integers(1, P_LEVELS.size, n)) % P_LEVELS.size]


def run(det: ResidualDetector, residuals: np.ndarray, pressures: np.ndarray, start: int = 0):
    events = []
    for k, (r, p) in enumerate(zip(residuals, pressures, strict=True)):
        events += det.check(start + k, r, float(p), start + k)
    return events


def test_mean_steps_to_a_false_alarm_is_the_computed_arl0() -> None:
    settings = DetectorSettings(k=0.5, h=3.0, warmup_steps=40)
    rng = np.random.default_rng(0)
    lengths = []
    for _ in range(150):
        det = ResidualDetector("simulator", PredictiveSpread.unit(), settings)
        p = commands(rng, 600)
        r = rng.normal(0.0, 0.3, (600, 3)) + 1.0  # biased and noisy, but stationary
        events = run(det, r, p)
        first = min(e.step for e in events if e.kind == "fault")
        lengths.append((first - settings.warmup_steps + 1) * 3)  # three axes race
    expected = cusum_arl0(0.5, 3.0)
    assert abs(np.mean(lengths) / expected - 1.0) < 0.25, (np.mean(lengths), expected)


def test_silent_on_clean_data_with_outliers_and_finds_a_shift_in_time() -> None:
    rng = np.random.default_rng(1)
    p = commands(rng, 3000)
    r = rng.normal(0.0, 0.2, (3000, 3)) * (1.0 + p)[:, None]  # spread grows with pressure
    r[rng.random(3000) < 0.01, 0] += 8.0  # tracking outliers
    det = ResidualDetector("measurement", PredictiveSpread.unit(), nan_is_dropout=True)
    assert run(det, r[:2000], p[:2000]) == [] and det.n_outliers >= 10
    r[2000:, 2] += 2.0 * 0.2 * (1.0 + p[2000:])  # a 2-sigma shift on z
    events = run(det, r[2000:], p[2000:], start=2000)
    first = events[0]
    assert (first.kind, first.axis) == ("fault", "z")
    s = DetectorSettings()
    assert first.step - 2000 <= 2 * (s.h + 1.166) / (2.0 - s.k)  # ~9 steps predicted
    assert det.counts["z"] == 1 and det.counts["x"] == det.counts["y"] == 0


def test_a_rest_is_not_scored_and_does_not_lock_the_normal() -> None:
    """300 steps at 0 MPa (outside the spread's commands) between two runs of commands: the
    second run is scored against the normal of the first (the k-sigma monitor alarmed here)."""
    rng = np.random.default_rng(2)
    spread = PredictiveSpread.from_residuals(rng.normal(0.0, 0.3, (3000, 3)),
                                             commands(rng, 3000), np.full(3000, 5))
    det = ResidualDetector("measurement", spread, nan_is_dropout=True)
    p = commands(rng, 200)
    assert run(det, rng.normal(0.0, 0.3, (200, 3)), p) == []
    rest = np.full((300, 3), 0.01)  # a near-constant residual at rest
    assert run(det, rest, np.zeros(300), start=200) == [] and det.status == "rest"
    assert run(det, rng.normal(0.0, 0.3, (400, 3)), commands(rng, 400), start=500) == []
    assert det.status == "scored"


def test_holds_are_not_scored() -> None:
    det = ResidualDetector("simulator", PredictiveSpread.unit(), DetectorSettings(max_repeats=2))
    rng = np.random.default_rng(3)
    run(det, rng.normal(0.0, 0.1, (100, 3)), commands(rng, 100))
    statuses = []
    for k in range(5):
        det.check(100 + k, (0.0, 0.0, 0.0), 0.33, 100 + k)  # one command held for 5 steps
        statuses.append(det.status)
    assert statuses == ["scored", "scored", "scored", "rest", "rest"]


def test_a_lasting_fault_becomes_the_new_normal() -> None:
    settings = DetectorSettings(new_normal_steps=50, warmup_steps=20)
    det = ResidualDetector("measurement", PredictiveSpread.unit(), settings)
    rng = np.random.default_rng(4)
    p = commands(rng, 600)
    r = rng.normal(0.0, 0.1, (600, 3))
    r[200:, 1] += 1.0  # a 10-sigma step that stays
    kinds = [(e.kind, e.axis, e.step) for e in run(det, r, p)]
    full = math.ceil(settings.h / (settings.clip - settings.k))  # clipped steps to cross h
    assert kinds[0] == ("fault", "y", 200 + full)
    assert kinds[1] == ("new_normal", "y", kinds[0][2] + 49)
    assert len(kinds) == 2  # warmed up again on the new level: quiet


def test_a_dropout_is_reported_as_such_and_not_as_a_fault() -> None:
    det = ResidualDetector("measurement", PredictiveSpread.unit(), nan_is_dropout=True)
    rng = np.random.default_rng(5)
    p = commands(rng, 300)
    r = rng.normal(0.0, 0.1, (300, 3))
    r[150:160] = np.nan
    events = run(det, r, p)
    assert [(e.kind, e.axis, e.step) for e in events] == [("dropout", "xyz", 150),
                                                          ("dropout_end", "xyz", 160)]
    assert events[1].statistic == 10.0 and sum(det.counts.values()) == 0
    sim = ResidualDetector("simulator", PredictiveSpread.unit())
    assert sim.check(0, (math.nan,) * 3, 0.3, 0) == ()  # no answer yet: silent


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"k": 0.0}, "detector k must be > 0"), ({"h": -1.0}, "detector h must be > 0"),
     ({"clip": 0.4}, r"detector clip must be > k = 0.5"),
     ({"warmup_steps": 5}, "detector warmup_steps must be >= 10"),
     ({"memory_steps": 0}, "detector memory_steps must be >= 1"),
     ({"gain_size": 1.0}, r"detector gain_size must be in \(0, 1\)"),
     ({"gain_h": 0.0}, "detector gain_h must be > 0")],
)
def test_refuses_bad_settings(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        DetectorSettings(**kwargs)


def test_spread_refuses_mismatched_inputs() -> None:
    with pytest.raises(ValueError, match="one row per step"):
        PredictiveSpread.from_residuals(np.zeros((10, 3)), np.zeros(9), np.zeros(10))


def test_sequences_too_short_to_teach_the_normal_do_not_break_it() -> None:
    """Every step is a sequence start (no step teaches the normal): scored against 0, no crash."""
    rng = np.random.default_rng(6)
    spread = PredictiveSpread.from_residuals(rng.normal(0.0, 0.1, (2000, 3)),
                                             commands(rng, 2000), np.arange(2000) % 20)
    det = ResidualDetector("measurement", spread, nan_is_dropout=True)
    for k, p in enumerate(commands(rng, 200)):
        det.check(k, rng.normal(0.0, 0.1, 3), float(p), 0, (100.0, 0.0, -40.0 * p))
    assert det.status == "scored" and det.baseline_mm == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("travel", [1 / 1.1, 1.1], ids=["stiffer", "softer"])
def test_a_change_of_travel_is_found_by_the_gain_lane_in_the_predicted_steps(travel) -> None:
    """The tip's travel from rest scales by ``travel`` from step 1000 on: the gain lane (the
    log-likelihood ratio of a ``gain_size`` change, pooled over the axes) fires no later than
    any single axis, within twice the steps its mean increment predicts."""
    rng = np.random.default_rng(7)
    n, sd_mm = 1300, 1.0
    p = commands(rng, n)
    rest = np.array([100.0, 0.0, 5.0])
    model = rest + np.c_[10.0 * p, np.zeros(n), -40.0 * p]  # displacement from rest, mm
    r = rng.normal(0.0, sd_mm, (n, 3))
    r[1000:] += (1.0 - travel) * (model[1000:] - rest)  # model - measurement after the change
    spread = PredictiveSpread.from_residuals(rng.normal(0.0, sd_mm, (4000, 3)),
                                             commands(rng, 4000), np.full(4000, 9))
    det = ResidualDetector("measurement", spread, nan_is_dropout=True)
    events = []
    for k in range(n):
        events += det.check(k, r[k], float(p[k]), 9, model[k])
    onsets = {e.axis: e.step for e in reversed(events) if e.kind == "fault"}  # the first
    assert min(onsets.values()) >= 1000 and onsets["gain"] == min(onsets.values()), onsets
    s = DetectorSettings()
    w = np.linalg.norm(model[1000:] - rest, axis=1) / sd_mm  # displacement over spread
    shift, tuned = abs(1.0 - travel) * w, s.gain_size * w
    mean_llr = np.mean(tuned * (shift - tuned / 2))  # nats per step
    assert onsets["gain"] - 1000 <= 2 * s.gain_h / mean_llr, (onsets, s.gain_h / mean_llr)
