"""The twin: residuals exact for a perfect model, ESN fast path, adaptation under drift."""

from __future__ import annotations

import copy
import math
import threading

import numpy as np
import pytest

from esn import ESN, PerAxisESN
from twin import DriftingActuator, LiveFEASimulator, ResponseTableSimulator, Twin

THETA = np.arange(35.0, 91.0, 5.0)
P = np.linspace(0.0, 0.75, 16)


def smooth_tip(p: np.ndarray, theta_deg: np.ndarray) -> np.ndarray:
    r = np.radians(theta_deg)
    x = 100.0 - 12.0 * p**2 * np.sin(r) ** 2
    y = 25.0 * p * np.cos(r)
    z = -40.0 * p * np.sin(r) - 15.0 * p**2
    return np.stack([x, y, z], axis=-1)


@pytest.fixture(scope="module")
def table() -> ResponseTableSimulator:
    pp, tt = np.meshgrid(P, THETA)
    return ResponseTableSimulator(THETA, P, smooth_tip(pp, tt))


def held_steps(rng: np.random.Generator, n: int, hold: int = 5) -> np.ndarray:
    """Irregular pressure steps in 0.1..0.6 MPa, each held a few samples."""
    return np.repeat(rng.uniform(0.1, 0.6, n // hold + 1), hold)[:n]


class TableModel:
    """A 'perfect model': answers from the same table (the model contract, nothing learned)."""

    def __init__(self, table: ResponseTableSimulator, theta_deg: float) -> None:
        self.table, self.theta_deg = table, theta_deg

    def initial_state(self) -> int:
        return 0

    def step(self, state: int, u: np.ndarray) -> tuple[int, np.ndarray]:
        return state + 1, self.table.tip_scalar(float(u[0]), self.theta_deg)


def fitted_esn(table: ResponseTableSimulator, theta: float, **kw) -> tuple[ESN, list, list]:
    rng = np.random.default_rng(11)
    X = [np.c_[p, np.full(p.size, math.radians(theta))] for p in
         (held_steps(rng, 100) for _ in range(12))]
    Y = [table.tip_mm(x[:, 0], theta) for x in X]
    params = {"n_reservoir": 60, "sparsity": 0.9, "spectral_radius": 0.9, "ridge": 1e-4,
              "seed": 5} | kw
    return ESN(**params).fit(X, Y), X, Y


def test_perfect_model_has_zero_residual(table: ResponseTableSimulator) -> None:
    twin = Twin(TableModel(table, 60.0), table, 60.0)
    for p in held_steps(np.random.default_rng(0), 300):
        out = twin.step(p, measurement_mm=table.tip_scalar(p, 60.0))
        assert np.all(out.residual_sim_mm == 0.0) and np.all(out.residual_meas_mm == 0.0)
        assert out.lag_steps == 0 and out.alarms == ()
    assert twin.n_steps == 300
    assert twin.alarm_counts["simulator"] == {"x": 0, "y": 0, "z": 0, "gain": 0}


def test_esn_residual_is_exactly_its_own_fit_error(table: ResponseTableSimulator) -> None:
    model, X, Y = fitted_esn(table, 60.0)
    twin = Twin(model, table, 60.0)
    for x, y in zip(X[:3], Y[:3], strict=True):
        twin.reset()
        pred = model.predict(x)[0]
        res = np.array([twin.step(p).residual_sim_mm for p in x[:, 0]])
        np.testing.assert_allclose(res, pred - y, rtol=0, atol=1e-10)


@pytest.mark.parametrize(
    "kw",
    [{}, {"leak_rate": 0.6, "bias": True, "readout": "1_u_x"}, {"feedback_scaling": 0.05},
     {"dtype": "float32"}],
)
def test_fast_path_equals_the_models_own_step(table: ResponseTableSimulator, kw: dict) -> None:
    model, X, _ = fitted_esn(table, 60.0, **kw)
    fast, slow = Twin(model, table, 60.0, fast=True), Twin(model, table, 60.0, fast=False)
    assert type(fast._runner).__name__ == "FastRunner"
    tol = 1e-3 if kw.get("dtype") == "float32" else 1e-10
    for p in X[0][:, 0]:
        np.testing.assert_allclose(fast.step(p).model_mm, slow.step(p).model_mm, atol=tol)


def test_per_axis_model_runs_fast_and_adapts_each_axis(table: ResponseTableSimulator) -> None:
    _, X, Y = fitted_esn(table, 60.0)
    model = PerAxisESN([ESN(n_reservoir=n, sparsity=0.9, ridge=1e-4, seed=s)
                        for n, s in ((50, 1), (30, 2), (40, 3))]).fit(X, Y)
    pred = model.predict(X[0])[0]
    twin = Twin(model, table, 60.0)
    got = np.array([twin.step(p).model_mm for p in X[0][:, 0]])
    np.testing.assert_allclose(got, pred, atol=1e-10)
    before = copy.deepcopy([e.readout_ for e in model.estimators_])
    adapting = Twin(model, table, 60.0, adapt=True, forgetting=0.99)
    for p in X[0][:, 0]:
        adapting.step(p, measurement_mm=table.tip_scalar(p, 60.0) + 1.0)
    for k, est in enumerate(model.estimators_):  # the caller's model is untouched
        np.testing.assert_array_equal(est.readout_, before[k])
        assert not np.array_equal(adapting.model.estimators_[k].readout_, before[k])


def test_adaptation_cuts_the_error_on_a_softening_actuator(table: ResponseTableSimulator) -> None:
    model, _, _ = fitted_esn(table, 60.0)
    commands = held_steps(np.random.default_rng(3), 2500)
    rmse = {}
    for adapt in (False, True):
        actuator = DriftingActuator(table, 60.0, max_softening=0.15, cycles_scale=25.0,
                                    noise_mm=0.05, seed=4)
        twin = Twin(model, table, 60.0, adapt=adapt, forgetting=0.98)
        res = np.array([twin.step(p, actuator.measure(p)).residual_meas_mm for p in commands])
        rmse[adapt] = float(np.sqrt(np.mean(res[-1000:] ** 2)))
    assert actuator.softening > 0.14, actuator.softening
    assert rmse[True] < 0.25 * rmse[False]


def test_alarm_on_an_injected_measurement_fault(table: ResponseTableSimulator) -> None:
    twin = Twin(TableModel(table, 60.0), table, 60.0)
    rng = np.random.default_rng(8)
    events = []
    for k, p in enumerate(held_steps(rng, 600)):
        meas = table.tip_scalar(p, 60.0) + rng.normal(0.0, 0.05, 3)
        if k >= 400:
            meas[0] += 2.0  # a slipped marker
        events += twin.step(p, meas).alarms
    first = events[0]
    assert (first.channel, first.axis, first.kind) == ("measurement", "x", "fault")
    assert 400 <= first.step <= 420  # the CUSUM crosses in 7 scored steps (holds not scored)
    assert twin.alarm_counts["measurement"]["x"] == 1
    assert twin.alarm_counts["simulator"] == {"x": 0, "y": 0, "z": 0, "gain": 0}


def test_a_lagging_simulator_is_compared_with_the_model_at_its_step(
    table: ResponseTableSimulator,
) -> None:
    gate = threading.Event()

    def slow_solve(p: float) -> np.ndarray:
        gate.wait()
        return table.tip_scalar(p, 60.0)

    with LiveFEASimulator(slow_solve, theta_deg=60.0, executor="thread") as live:
        twin = Twin(TableModel(table, 60.0), live, 60.0)
        first = [twin.step(p) for p in (0.2, 0.3, 0.4)]  # the worker is held: no answers
        assert all(o.simulator_step == -1 and np.isnan(o.residual_sim_mm).all() for o in first)
        gate.set()
        assert live.wait(timeout_s=30.0)
        out = twin.step(0.5)  # newest finished answer: step 2 (0.4 MPa); step 1 was dropped
        assert (out.simulator_step, out.lag_steps) == (2, 1) and out.lag_s >= 0.0
        np.testing.assert_array_equal(out.simulator_mm, table.tip_scalar(0.4, 60.0))
        np.testing.assert_array_equal(out.residual_sim_mm, np.zeros(3))
        assert (live.n_dropped, live.n_failed) == (1, 0)


def test_refuses_a_non_simulator_and_bad_theta(table: ResponseTableSimulator) -> None:
    with pytest.raises(ValueError, match="simulator must provide request"):
        Twin(TableModel(table, 60.0), object(), 60.0)
    with pytest.raises(ValueError, match="theta_deg must be finite"):
        Twin(TableModel(table, 60.0), table, float("nan"))


def test_package_walkthrough_doctest() -> None:
    import doctest

    import twin

    assert doctest.testmod(twin).failed == 0


def test_a_measurement_dropout_does_not_poison_the_adaptation(
    table: ResponseTableSimulator,
) -> None:
    model, X, _ = fitted_esn(table, 60.0)
    twin = Twin(model, table, 60.0, adapt=True, forgetting=0.99)
    for k, p in enumerate(X[0][:, 0]):
        meas = np.full(3, np.nan) if k % 7 == 3 else table.tip_scalar(p, 60.0)
        out = twin.step(p, meas)
        assert np.isnan(out.residual_meas_mm).all() == (k % 7 == 3)
    assert np.isfinite(twin.model.readout_).all()
    assert twin.adapter.n_updates == sum(k % 7 != 3 for k in range(len(X[0])))
