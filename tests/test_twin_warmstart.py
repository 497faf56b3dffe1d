"""Twin.start_sequence from measured samples: the twin starts where the actuator is."""

from __future__ import annotations

import math

import numpy as np
import pytest

from esn import ESN, PerAxisESN
from twin import Twin
from twin.errors import TwinError
from twin.simulator import NO_ANSWER


class _Still:
    """A simulator that never answers (the tests look at the model side only)."""

    def request(self, step, pressure_mpa, theta_deg):
        return NO_ANSWER

    def reset(self):
        pass


def _data(n_seq=6, n=60, seed=0):
    """Tip (cm) with memory and a start away from rest (the previous run's end)."""
    rng = np.random.default_rng(seed)
    X, Y = [], []
    for _ in range(n_seq):
        p = np.repeat(rng.uniform(0.1, 0.6, n // 6), 6)
        y = np.empty((n, 3))
        y[0] = [3.0, 1.0, -4.0] + rng.normal(0, 0.3, 3)  # held high at the end of the last run
        for k in range(1, n):
            y[k] = 0.9 * y[k - 1] + 0.1 * np.array([1 + 2 * p[k], 0.5 * p[k], -3 * p[k]])
        X.append(np.column_stack([p, np.full(n, math.radians(60.0))]))
        Y.append(y)
    return X, Y


@pytest.mark.parametrize("fast", [True, False])
@pytest.mark.parametrize("per_axis", [False, True])
def test_a_warm_started_twin_steps_on_exactly_as_the_warm_started_model(fast, per_axis):
    X, Y = _data()
    esn = ESN(n_reservoir=60, feedback_scaling=0.5, readout="1_u_x", ridge=1e-6, seed=1)
    model = (PerAxisESN([esn, esn, esn]) if per_axis else esn).fit(X, Y)
    K = 5
    expected = model.predict([X[0]], warmup=[Y[0][:K]])[0]
    twin = Twin(model, _Still(), 60.0, fast=fast)
    twin.start_sequence(X[0][:K, 0], Y[0][:K])
    got = np.array([twin.step(p).model_mm for p in X[0][K:, 0]])
    np.testing.assert_allclose(got, expected[K:], rtol=1e-9, atol=1e-8)

    cold = Twin(model, _Still(), 60.0, fast=fast)
    cold.start_sequence()
    first_cold = np.array([cold.step(p).model_mm for p in X[0][K : K + 3, 0]])
    err_cold = np.abs(first_cold - Y[0][K : K + 3]).max()
    err_warm = np.abs(got[:3] - Y[0][K : K + 3]).max()
    assert err_cold > 1.0 > 5 * err_warm  # from rest the model cannot know the held tip


def test_a_warm_start_needs_both_arrays_of_matching_shape():
    X, Y = _data(n_seq=2)
    twin = Twin(ESN(n_reservoir=20, seed=0).fit(X, Y), _Still(), 60.0)
    with pytest.raises(TwinError, match="both pressures_mpa and measured_mm"):
        twin.start_sequence(X[0][:3, 0])
    with pytest.raises(TwinError, match=r"finite \(K, 3\) tip array"):
        twin.start_sequence(X[0][:3, 0], Y[0][:2])
