"""Warm start: teacher-forced on K measured steps, then free running."""

import numpy as np
import pytest
from scipy.signal import lfilter

from esn import ESN, PerAxisESN, WindowedLinear
from esn.scaled import Standardized

K = 10


def _data(n_seq: int = 8, T: int = 120, seed: int = 0):
    """A first-order lag whose trials start far from 0: y(-1) = y0 in [2, 3]; y = (y, -y)."""
    rng = np.random.default_rng(seed)
    X, Y = [], []
    for _ in range(n_seq):
        u = rng.uniform(0.0, 1.0, (T, 1))
        y0 = rng.uniform(2.0, 3.0)
        y, _ = lfilter([0.1], [1.0, -0.9], u[:, 0], zi=[0.9 * y0])
        X.append(u)
        Y.append(np.column_stack([y, -y]))
    return X, Y


def _fitted_esn():
    X, Y = _data()
    # washout=1: the first step's fed-back y(-1) = 0 is not the trial's true y(-1)
    return ESN(n_reservoir=60, feedback_scaling=0.1, spectral_radius=0.0, input_scaling=0.1,
               ridge=1e-10, readout="1_u_x", washout=1, seed=3).fit(X, Y)


def test_free_run_from_rest_is_off_and_warm_start_is_not():
    model = _fitted_esn()
    X, Y = _data(n_seq=3, seed=1)
    cold = model.predict(X)
    warm = model.predict(X, warmup=[y[:K] for y in Y])
    span = np.ptp(np.concatenate(Y))
    for y, c, w in zip(Y, cold, warm, strict=True):
        np.testing.assert_array_equal(w[:K], y[:K])  # the warm-up rows are the measured ones
        err_cold = np.abs(c[1:K] - y[1:K]).max()  # the first samples, from y = 0
        err_warm = np.abs(w[K:] - y[K:]).max()  # everything after the warm-up
        assert err_cold > 0.2 * span
        assert err_warm < 1e-3 * span


def test_warm_state_then_step_continues_predict():
    model = _fitted_esn()
    X, Y = _data(n_seq=2, seed=2)
    pred = model.predict(X, warmup=[Y[0][:K], Y[1][:3]])
    state = model.warm_state(X[0][:K], Y[0][:K])
    np.testing.assert_array_equal(state.y, Y[0][K - 1])
    out = []
    for u in X[0][K:]:
        state, y = model.step(state, u)
        out.append(y.copy())
    np.testing.assert_allclose(np.array(out), pred[0][K:], atol=1e-12)
    np.testing.assert_allclose(pred[1][3:], model.predict(X[1:], warmup=[Y[1][:3]])[0][3:],
                               atol=1e-12)


def test_empty_or_no_warmup_is_the_plain_free_run():
    model = _fitted_esn()
    X, _ = _data(n_seq=2, seed=4)
    plain = model.predict(X)
    empty = model.predict(X, warmup=[np.zeros((0, 2)), np.zeros((0, 2))])
    for p, e in zip(plain, empty, strict=True):
        np.testing.assert_array_equal(p, e)


def test_per_axis_and_standardized_warm_start_like_their_parts():
    X, Y = _data(n_seq=6, seed=5)
    template = ESN(n_reservoir=40, feedback_scaling=0.3, ridge=1e-6, readout="1_u_x", seed=1)
    per_axis = PerAxisESN([template, template]).fit(X, Y)
    warm = per_axis.predict(X[:2], warmup=[y[:K] for y in Y[:2]])
    alone = per_axis.estimators_[1].predict(X[:2], warmup=[y[:K, 1:] for y in Y[:2]])
    np.testing.assert_allclose(warm[1][:, 1:], alone[1])
    states = per_axis.warm_state(X[0][:K], Y[0][:K])
    assert [s.y.tolist() for s in states] == [[Y[0][K - 1, 0]], [Y[0][K - 1, 1]]]

    scaled = Standardized(template).fit(X, Y)
    pred = scaled.predict(X[:1], warmup=[Y[0][:K]])[0]
    state = scaled.warm_state(X[0][:K], Y[0][:K])
    state, y = scaled.step(state, X[0][K])
    np.testing.assert_allclose(y, pred[K])


def test_windowed_linear_warmup_only_fills_the_measured_rows():
    X, Y = _data(n_seq=4, seed=6)
    m = WindowedLinear(window=5).fit(X, Y)
    warm = m.predict(X, warmup=[y[:K] for y in Y])
    for w, p, y in zip(warm, m.predict(X), Y, strict=True):
        np.testing.assert_array_equal(w[:K], y[:K])
        np.testing.assert_array_equal(w[K:], p[K:])


def test_bad_warmup_is_refused_with_the_sequence_named():
    model = _fitted_esn()
    X, Y = _data(n_seq=2, seed=7)
    with pytest.raises(ValueError, match=r"warmup\[1\] has 200 steps but X_list\[1\] only 120"):
        model.predict(X, warmup=[Y[0][:2], np.zeros((200, 2))])
    with pytest.raises(ValueError, match="u_warm has 3 steps but y_warm has 2"):
        model.warm_state(X[0][:3], Y[0][:2])


def test_lstm_free_run_feeds_back_the_warm_up():
    torch = pytest.importorskip("torch")  # noqa: F841
    from esn.lstm import LSTMRegressor

    X, Y = _data(n_seq=4, T=40, seed=8)
    t = [np.arange(40.0)] * 4
    m = LSTMRegressor("A-free", hidden_sizes=(8,), epochs=2, lookback=3, seed=0).fit(
        X, Y, times=t)
    cold = m.predict(X, times=t)
    warm = m.predict(X, times=t, warmup=[y[:K] for y in Y])
    np.testing.assert_array_equal(warm[0][:K], Y[0][:K])
    assert not np.allclose(warm[0][K:], cold[0][K:])  # the measured past changed the run
    # the same as a free run whose window held the measured outputs: protocol A on [0, K]
    one_step = m.set_params(protocol="A").predict(
        [x[: K + 1] for x in X], times=[s[: K + 1] for s in t],
        y_true_past=[y[: K + 1] for y in Y])
    np.testing.assert_allclose(warm[0][K], one_step[0][K], rtol=1e-5, atol=1e-6)
