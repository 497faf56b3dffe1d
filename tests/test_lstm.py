"""The LSTM comparator (esn.lstm): data preparation, protocols, parameter count, persistence.

Tiny configurations only (a few hidden units, few epochs); the paper-sized case lives in
benchmarks/bench_lstm.py.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from esn.estimator import NotFittedError
from esn.lstm import LSTMRegressor
from esn.lstm_data import MinMaxScaler, interpolate, lagged_features, uniform_grid
from esn.lstm_net import LSTMStack, first_step, n_trainable


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """Tiny networks gain nothing from threads on a shared 2-core machine."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _rmse(pred: list[np.ndarray], true: list[np.ndarray]) -> float:
    return float(
        np.sqrt(np.mean(np.concatenate([(p - t) ** 2 for p, t in zip(pred, true, strict=True)])))
    )


def _lag_data(
    n_seq: int, n_steps: int, *, tau_s: float = 3.0, irregular: bool = False, seed: int = 0
) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]]:
    """First-order lag y' = (u - y) / tau under piecewise-constant u, sampled exactly.

    The input u(n) is held during (t(n-1), t(n)] and y(n) is recorded at t(n), so
    y(n) = u(n) + (y(n-1) - u(n)) exp(-h(n) / tau) with the hold time h(n); y = 0 at rest.
    """
    rng = np.random.default_rng(seed)
    xs, ys, ts = [], [], []
    for _ in range(n_seq):
        hold = rng.uniform(0.5, 2.0, n_steps) if irregular else np.ones(n_steps)
        u = rng.uniform(0.0, 1.0, n_steps)
        u[0] = 0.0  # every sequence starts at rest, so y_start_ is the true output before it
        y = np.empty(n_steps)
        prev = 0.0
        for n in range(n_steps):
            prev = u[n] + (prev - u[n]) * np.exp(-hold[n] / tau_s)
            y[n] = prev
        xs.append(u[:, None])
        ys.append(y[:, None])
        ts.append(np.cumsum(hold))
    return xs, ys, ts


# ---------------------------------------------------------------- data preparation, exact
def test_uniform_grid_covers_the_last_time_without_extra_points():
    np.testing.assert_array_equal(uniform_grid(np.array([0.0, 1.0, 2.0]), 1.0), [0, 1, 2])
    np.testing.assert_allclose(
        uniform_grid(np.array([0.1 * k for k in range(4)]), 0.1), [0.0, 0.1, 0.2, 0.3]
    )
    np.testing.assert_array_equal(uniform_grid(np.array([1.0, 3.1]), 1.0), [1, 2, 3, 4])
    with pytest.raises(ValueError, match="dt_s must be > 0"):
        uniform_grid(np.array([0.0, 1.0]), 0.0)


def test_interpolation_is_exact_on_piecewise_linear_data():
    t = np.array([0.0, 0.4, 1.0, 2.5])
    v = np.column_stack([3 * t - 1, np.array([0.0, 2.0, -1.0, 5.0])])
    grid = uniform_grid(t, 0.5)  # 0, 0.5, ..., 2.5
    got = interpolate(t, v, grid)
    np.testing.assert_allclose(got[:, 0], 3 * grid - 1, atol=1e-12)  # linear column: exact
    # second column by hand: at 0.5 between (0.4, 2) and (1.0, -1): 2 - 3 * 0.1 / 0.6 = 1.5
    np.testing.assert_allclose(got[:, 1], [0.0, 1.5, -1.0, 1.0, 3.0, 5.0], atol=1e-12)
    # mapping back: exact at times on the grid (0, 1, 2.5) and for the linear column anywhere
    back = interpolate(grid, got, t)
    np.testing.assert_allclose(back[[0, 2, 3]], v[[0, 2, 3]], atol=1e-12)
    np.testing.assert_allclose(back[:, 0], v[:, 0], atol=1e-12)
    # ... but the kink at 0.4 s, between grid points, is smoothed: 1.2 instead of 2
    np.testing.assert_allclose(back[1, 1], 1.5 - (1.5 - 0.0) * 0.1 / 0.5, atol=1e-12)
    # held constant past the last sample
    np.testing.assert_array_equal(interpolate(t, v, np.array([9.0])), v[-1:])


def test_lagged_features_hand_made():
    u = np.array([[1.0, 10.0], [2.0, 20.0], [3.0, 30.0], [4.0, 40.0]])
    y = np.array([[-1.0], [-2.0], [-3.0], [-4.0]])
    got = lagged_features(u, y, lookback=2, u_pad=np.array([0.0, 0.5]), y_pad=np.array([9.0]))
    # [u(k-2), y(k-2), u(k-1), y(k-1), u(k)], padding before the start
    expected = np.array(
        [
            [0.0, 0.5, 9.0, 0.0, 0.5, 9.0, 1.0, 10.0],
            [0.0, 0.5, 9.0, 1.0, 10.0, -1.0, 2.0, 20.0],
            [1.0, 10.0, -1.0, 2.0, 20.0, -2.0, 3.0, 30.0],
            [2.0, 20.0, -2.0, 3.0, 30.0, -3.0, 4.0, 40.0],
        ]
    )
    np.testing.assert_array_equal(got, expected)
    # the paper window: 5 * (2 inputs + 1 output) + 2 current inputs = 17 features
    assert lagged_features(u, y, lookback=5, u_pad=u[0], y_pad=y[0]).shape == (4, 17)


def test_minmax_scaler_maps_training_range_to_unit_interval():
    s = MinMaxScaler.fit([np.array([[0.0, 5.0], [2.0, 5.0]]), np.array([[-2.0, 5.0]])])
    np.testing.assert_array_equal(s.data_min, [-2.0, 5.0])
    np.testing.assert_array_equal(s.data_max, [2.0, 5.0])
    z = s.transform(np.array([[-2.0, 5.0], [2.0, 5.0], [6.0, 7.0]]))
    np.testing.assert_array_equal(z, [[0.0, 0.0], [1.0, 0.0], [2.0, 2.0]])  # constant col: shift
    np.testing.assert_allclose(s.inverse_transform(z), [[-2, 5], [2, 5], [6, 7]])
    back = MinMaxScaler.from_dict(s.to_dict())
    np.testing.assert_array_equal(back.data_min, s.data_min)
    np.testing.assert_array_equal(back.data_max, s.data_max)


def test_scaling_is_fitted_on_training_sequences_only():
    xs, ys, ts = _lag_data(8, 10)
    xs = [x * (i + 1) for i, x in enumerate(xs)]  # every sequence has its own range
    m = LSTMRegressor("A", hidden_sizes=(4,), epochs=1, batch_size=16, validation_fraction=0.25)
    m.fit(xs, ys, ts)
    val = m.validation_sequences_
    assert len(val) == 2
    train = [i for i in range(8) if i not in val]
    np.testing.assert_array_equal(m.x_scaler_.data_max, [max(xs[i].max() for i in train)])
    np.testing.assert_array_equal(m.y_scaler_.data_min, [min(ys[i].min() for i in train)])
    before = m.x_scaler_
    m.predict([100 * xs[0]], [ts[0]], y_true_past=[ys[0]])  # out of range: no refit
    assert m.x_scaler_ is before


# ---------------------------------------------------------------- the network
def test_paper_configuration_has_the_studys_1085953_weights():
    """Why 17 features and 1 output per network.

    Keras counts one bias per gate: an LSTM(H) on F features has 4 H (F + H + 1) weights and
    a dense layer to n_out outputs 513 n_out, so 2048 (F + 513) + 513 n_out = 1,085,953. As
    1,085,953 = 2048 * 530 + 513, this needs 513 (n_out - 1) = 0 mod 2048, i.e. n_out = 1
    (gcd(513, 2048) = 1), and then F = 17 = 5 * (2 inputs + 1 output) + 2 current inputs:
    ONE NETWORK PER AXIS with the window flattened into one time step. One joint network
    (F = 5 * (2 + 3) + 2 = 27, n_out = 3) would have 1,107,459. torch's nn.LSTM carries a
    second bias vector (4 H (F + H) + 8 H): 2048 more, 1,088,001; we freeze it at zero, which
    leaves the same functions and Keras's count.
    """
    h, f = 512, 17
    assert 4 * h * (f + h + 1) + (h + 1) * 1 == 1_085_953
    assert 4 * h * (27 + h + 1) + (h + 1) * 3 == 1_107_459
    stack = LSTMStack(f, (h,), 1, torch.Generator().manual_seed(0))
    assert n_trainable(stack) == 1_085_953
    assert sum(p.numel() for p in stack.parameters()) == 4 * h * (f + h) + 8 * h + h + 1
    assert sum(p.numel() for p in stack.parameters()) == 1_088_001

    # one time step from zero states: only the input, cell and output gates and the dense layer
    # get a gradient, 3 * 512 * (17 + 1) + 513 = 28,161 weights; the rest never matter
    stack(torch.rand(8, 1, f, generator=torch.Generator().manual_seed(1))).square().sum().backward()
    live = sum(int((p.grad != 0).sum()) for p in stack.parameters() if p.grad is not None)
    assert live == 3 * h * (f + 1) + h + 1 == 28_161

    rng = np.random.default_rng(0)
    xs = [rng.uniform(size=(4, 2)) for _ in range(2)]  # u = [pressure, theta]
    ys = [rng.uniform(size=(4, 3)) for _ in range(2)]  # y = [x, y, z]
    m = LSTMRegressor("A", epochs=1).fit(xs, ys)  # the defaults are the paper's protocol A
    assert (m.hidden_sizes_, m.lookback, m.learning_rate, m.batch_size) == ((512,), 5, 0.01, 1)
    assert m.n_features_ == 17
    assert [n_trainable(s) for s in m.net_.stacks] == [1_085_953] * 3
    joint = LSTMRegressor("A", epochs=1, per_axis=False, batch_size=8).fit(xs, ys)
    assert joint.n_features_ == 27 and n_trainable(joint.net_) == 1_107_459


def test_protocol_b_is_six_stacked_layers():
    xs, ys, ts = _lag_data(2, 5, irregular=True)
    m = LSTMRegressor("B", epochs=1).fit(xs, ys, ts)
    assert [layer.hidden_size for layer in m.net_.stacks[0].layers] == [512, 256, 128, 64, 32, 8]
    assert m.n_features_ == 2  # [u, hold time]
    assert m.predict(xs, ts)[1].shape == (5, 1)


def test_single_step_shortcut_equals_torch_lstm():
    stack = LSTMStack(5, (7,), 1, torch.Generator().manual_seed(1))
    layer = stack.layers[0]
    with torch.no_grad():
        layer.bias_hh_l0.normal_(generator=torch.Generator().manual_seed(2))
    x = torch.rand(3, 1, 5, generator=torch.Generator().manual_seed(3))
    torch.testing.assert_close(first_step(layer, x), layer(x)[0], atol=1e-6, rtol=0)


# ---------------------------------------------------------------- protocols
def test_teacher_forced_equals_free_running_when_the_past_is_predicted_exactly():
    """A model is perfect on data it generated itself: feeding its free-running predictions
    back as the 'true past' must reproduce them step by step, on every sequence, which holds
    the two code paths (batched windows vs. the closed loop) to the same window alignment."""
    xs, ys, _ = _lag_data(3, 12)
    dt = 0.5
    ts = [dt * np.arange(12) for _ in xs]  # times on the grid: mapping back is the identity
    m = LSTMRegressor("A-free", hidden_sizes=(8,), epochs=2, batch_size=4, dt_s=dt, seed=3)
    m.fit(xs, ys, ts)
    free = m.predict(xs, ts)
    teacher = m.set_params(protocol="A").predict(xs, ts, y_true_past=free)
    for a, b in zip(teacher, free, strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-5)
    other = m.predict(xs, ts, y_true_past=ys)  # a different past gives different outputs
    assert _rmse(other, free) > 1e-3


def test_tiny_lstm_learns_a_first_order_lag():
    """y' = (u - y) / tau, tau = 1 s, unit steps, u ~ U(0, 1): outputs span about 0..1.

    Stated errors on 4 unseen sequences: one-step-ahead (A) RMSE < 0.01, closed loop (A-free)
    RMSE < 0.02 (measured 0.0044 / 0.0043), against > 0.15 for always predicting the previous
    output."""
    xs, ys, ts = _lag_data(12, 30, tau_s=1.0, seed=1)
    m = LSTMRegressor("A", hidden_sizes=(16,), lookback=2, batch_size=16, epochs=40, seed=0)
    m.fit(xs[:8], ys[:8], ts[:8])
    one_step = _rmse(m.predict(xs[8:], ts[8:], y_true_past=ys[8:]), ys[8:])
    free = _rmse(m.set_params(protocol="A-free").predict(xs[8:], ts[8:]), ys[8:])
    persistence = _rmse([y[:-1] for y in ys[8:]], [y[1:] for y in ys[8:]])
    assert persistence > 0.15
    assert one_step < 0.01
    assert free < 0.02


def test_protocol_b_learns_the_lag_from_raw_irregular_steps():
    """Holds of 0.5..2 s, tau = 1 s: the network must use the hold-time input and its memory.
    Stated error on 4 unseen sequences: RMSE < 0.06 (measured 0.038) against > 0.2 for the
    previous output."""
    xs, ys, ts = _lag_data(12, 30, tau_s=1.0, irregular=True, seed=1)
    m = LSTMRegressor("B", hidden_sizes=(16,), batch_size=2, epochs=100, seed=0)
    m.fit(xs[:8], ys[:8], ts[:8])
    persistence = _rmse([y[:-1] for y in ys[8:]], [y[1:] for y in ys[8:]])
    assert persistence > 0.2
    assert _rmse(m.predict(xs[8:], ts[8:]), ys[8:]) < 0.06


def test_early_stopping_keeps_the_best_validation_epoch():
    xs, ys, ts = _lag_data(8, 15, seed=2)
    m = LSTMRegressor(
        "A",
        hidden_sizes=(4,),
        lookback=2,
        batch_size=8,
        epochs=40,
        patience=3,
        validation_fraction=0.25,
        learning_rate=0.05,
        per_axis=False,
    ).fit(xs, ys, ts)
    val = m.history_["val_loss"]
    best = m.best_epoch_[0]
    assert best == int(np.argmin(val))
    assert len(val) in (40, best + 3 + 1)


# ---------------------------------------------------------------- estimator contract
def test_same_seed_same_model_and_seed_matters():
    xs, ys, ts = _lag_data(3, 8)
    kw = dict(hidden_sizes=(4,), epochs=2, batch_size=4, lookback=2)
    a = LSTMRegressor("A", seed=1, **kw).fit(xs, ys, ts).predict(xs, ts, y_true_past=ys)
    b = LSTMRegressor("A", seed=1, **kw).fit(xs, ys, ts).predict(xs, ts, y_true_past=ys)
    c = LSTMRegressor("A", seed=2, **kw).fit(xs, ys, ts).predict(xs, ts, y_true_past=ys)
    for p, q in zip(a, b, strict=True):
        np.testing.assert_array_equal(p, q)
    assert _rmse(a, c) > 0


@pytest.mark.parametrize("protocol", ["A", "A-free", "B"])
def test_save_load_round_trip_predicts_identically(tmp_path, protocol):
    xs, ys, ts = _lag_data(3, 8, irregular=True)
    m = LSTMRegressor(protocol, hidden_sizes=(4, 3), epochs=2, batch_size=2, lookback=2)
    m.fit(xs, ys, ts)
    kw = {"y_true_past": ys} if protocol == "A" else {}
    m.save(tmp_path / "model")
    assert sorted(p.name for p in (tmp_path / "model").iterdir()) == ["config.json", "weights.pt"]
    loaded = LSTMRegressor.load(tmp_path / "model")
    assert loaded.get_params() == m.get_params()
    for p, q in zip(m.predict(xs, ts, **kw), loaded.predict(xs, ts, **kw), strict=True):
        np.testing.assert_array_equal(p, q)


def test_get_set_params_and_errors():
    m = LSTMRegressor("A", hidden_sizes=(4,), epochs=1)
    assert m.get_params()["lookback"] == 5
    assert m.set_params(lookback=2) is m and m.lookback == 2
    xs, ys, ts = _lag_data(2, 6)
    with pytest.raises(NotFittedError, match="not fitted"):
        m.predict(xs, ts, y_true_past=ys)
    with pytest.raises(ValueError, match="protocol must be one of"):
        LSTMRegressor("C").fit(xs, ys, ts)
    with pytest.raises(ValueError, match="batch_size must be >= 1, got 0"):
        LSTMRegressor(batch_size=0).fit(xs, ys, ts)
    with pytest.raises(ValueError, match="times\\[1\\] must be strictly increasing"):
        m.fit(xs, ys, [ts[0], ts[1][::-1]])
    m.fit(xs, ys, ts)
    with pytest.raises(ValueError, match="needs y_true_past"):
        m.predict(xs, ts)
    with pytest.raises(ValueError, match="feeds back its own predictions"):
        m.set_params(protocol="A-free").predict(xs, ts, y_true_past=ys)
    with pytest.raises(ValueError, match="refit"):
        m.set_params(protocol="B").predict(xs, ts)
    with pytest.raises(ValueError, match="expected 1"):
        m.set_params(protocol="A-free").predict([np.ones((6, 2))], [ts[0]])
