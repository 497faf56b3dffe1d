"""k-sigma residual alarms: silent on clean data, firing on an injected fault."""

from __future__ import annotations

import numpy as np
import pytest

from twin import ResidualMonitor


def run(monitor: ResidualMonitor, residuals: np.ndarray) -> list:
    events = []
    for k, r in enumerate(residuals):
        events += monitor.check(k, r)
    return events


def test_silent_on_clean_data() -> None:
    rng = np.random.default_rng(0)
    clean = rng.normal(0.5, 0.2, (5000, 3))  # biased, noisy, but stationary
    monitor = ResidualMonitor("simulator", k=5.0, window=200, warmup=50)
    assert run(monitor, clean) == []
    assert monitor.counts == {"x": 0, "y": 0, "z": 0}


def test_fires_on_an_injected_fault_on_its_axis() -> None:
    rng = np.random.default_rng(1)
    r = rng.normal(0.0, 0.2, (3000, 3))
    r[2000:2010, 2] += 3.0  # a 15-sigma fault on z for 10 steps
    monitor = ResidualMonitor("measurement", k=5.0, window=200, warmup=50)
    events = run(monitor, r)
    assert [e.step for e in events] == list(range(2000, 2010))
    assert {e.axis for e in events} == {"z"} and monitor.counts["z"] == 10
    first = events[0]
    assert first.channel == "measurement" and first.k == 5.0
    assert abs(first.residual_mm - first.mean_mm) > 5.0 * first.sigma_mm
    assert first.sigma_mm == pytest.approx(0.2, rel=0.15)


def test_a_lasting_fault_keeps_alarming_a_slow_drift_does_not() -> None:
    rng = np.random.default_rng(2)
    r = rng.normal(0.0, 0.1, (2000, 3))
    r[:, 1] += np.linspace(0.0, 5.0, 2000)  # 50 sigma of drift, 0.025 sigma per step
    r[1000:, 0] += 5.0
    events = run(ResidualMonitor("simulator", k=5.0, window=100, warmup=20), r)
    assert [e.step for e in events] == list(range(1000, 2000))
    assert {e.axis for e in events} == {"x"}


def test_warmup_nan_and_floor() -> None:
    monitor = ResidualMonitor("simulator", k=4.0, window=10, warmup=5, min_sigma_mm=0.01)
    assert run(monitor, np.array([[0.0, 0.0, 1e6]] + [[0.0, 0.0, 0.0]] * 3)) == []  # warming up
    assert monitor.check(4, (np.nan, 0.0, 0.0)) == ()  # no answer yet: ignored
    monitor.reset()
    const = np.zeros((20, 3))
    const[-1] = [0.03, 0.05, 1e-12]  # sigma is 0: the floor 0.01 mm decides
    events = run(monitor, const)
    assert [(e.step, e.axis) for e in events] == [(19, "y")]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"k": 0.0}, "alarm k must be > 0"), ({"window": 1}, "alarm window must be >= 2"),
     ({"warmup": 300}, r"alarm warmup must be in \[2, window=200\]"),
     ({"min_sigma_mm": -1.0}, "min_sigma_mm must be >= 0")],
)
def test_refuses_bad_parameters(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ResidualMonitor("x", **kwargs)
