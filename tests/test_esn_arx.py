"""The linear ARX anchor against a known linear system."""

import numpy as np
import pytest

from esn import ARX, cross_validate
from esn.arx import arx_lags_by_cv

# y(n) = c + A1 y(n-1) + A2 y(n-2) + B0 u(n) + B1 u(n-1), 2 inputs, 2 outputs (stable)
A1 = np.array([[0.5, 0.2], [-0.1, 0.6]])
A2 = np.array([[0.1, 0.0], [0.05, -0.2]])
B0 = np.array([[0.3, -0.4], [0.2, 0.1]])
B1 = np.array([[0.0, 0.5], [-0.3, 0.2]])
C = np.array([0.2, -0.1])


def _simulate(u: np.ndarray, y0: np.ndarray) -> np.ndarray:
    """Noise-free response; the two steps before the start are at rest except y(-1) = y0."""
    y = np.zeros((len(u) + 2, 2))
    y[1] = y0
    up = np.vstack([np.zeros((1, 2)), u])
    for n in range(len(u)):
        y[n + 2] = C + A1 @ y[n + 1] + A2 @ y[n] + B0 @ up[n + 1] + B1 @ up[n]
    return y[2:]


def _data(n_seq: int = 6, T: int = 80, seed: int = 0):
    rng = np.random.default_rng(seed)
    X = [rng.uniform(0.0, 1.0, (T, 2)) for _ in range(n_seq)]
    Y = [_simulate(x, rng.uniform(2.0, 3.0, 2)) for x in X]  # every trial starts far from 0
    return X, Y


def test_recovers_the_coefficients_of_a_linear_system():
    X, Y = _data()
    m = ARX(na=2, nb=2).fit(X, Y)
    expected = np.hstack([C[:, None], A1, A2, B0, B1])
    np.testing.assert_allclose(m.coef_, expected, atol=1e-10)


def test_warm_started_free_run_is_exact_and_from_rest_is_not():
    X, Y = _data(seed=1)
    m = ARX(na=2, nb=2).fit(X, Y)
    warm = m.predict(X, warmup=[y[:2] for y in Y])
    cold = m.predict(X)
    for y, w, c in zip(Y, warm, cold, strict=True):
        np.testing.assert_allclose(w, y, atol=1e-9)
        assert np.abs(c[:3] - y[:3]).max() > 0.5  # from y = 0 the first steps are far off


def test_warm_state_then_step_continues_the_warm_started_prediction():
    X, Y = _data(n_seq=3, seed=2)
    m = ARX(na=3, nb=2).fit(X, Y)
    pred = m.predict(X[:1], warmup=[Y[0][:4]])[0]
    state = m.warm_state(X[0][:4], Y[0][:4])
    steps = []
    for u in X[0][4:]:
        state, y = m.step(state, u)
        steps.append(y)
    np.testing.assert_allclose(np.array(steps), pred[4:], atol=1e-12)


def test_lags_chosen_by_cv_cover_the_true_order():
    X, Y = _data(n_seq=6, seed=3)
    best, scores = arx_lags_by_cv(X, Y, lags=(1, 2, 3), warmup=3, n_folds=3)
    assert (best.na, best.nb) in {(2, 2), (2, 3), (3, 2), (3, 3)}
    assert scores[(best.na, best.nb)] < 1e-8
    assert scores[(1, 1)] > 1e-3
    assert cross_validate(ARX(na=1, nb=1), X, Y, n_folds=3, warmup=3).mean() == pytest.approx(
        scores[(1, 1)])


def test_bad_lags_and_widths_are_refused():
    X, Y = _data(n_seq=2)
    with pytest.raises(ValueError, match="na must be an integer >= 1"):
        ARX(na=0).fit(X, Y)
    m = ARX().fit(X, Y)
    with pytest.raises(ValueError, match="warmup\\[0\\] must be a \\(K, 2\\) array"):
        m.predict(X, warmup=[np.zeros((3, 1)), np.zeros((3, 1))])
    with pytest.raises(ValueError, match="warmup has 1 sequences but X_list has 2"):
        m.predict(X, warmup=[np.zeros((3, 2))])


def test_save_load_round_trip(tmp_path):
    from esn import load_model, save_model

    X, Y = _data(n_seq=3)
    m = ARX(na=2, nb=3, ridge=1e-6).fit(X, Y)
    save_model(m, tmp_path / "arx.npz")
    back = load_model(tmp_path / "arx.npz")
    assert back.get_params() == m.get_params()
    np.testing.assert_array_equal(back.predict(X, warmup=[y[:2] for y in Y])[1],
                                  m.predict(X, warmup=[y[:2] for y in Y])[1])
