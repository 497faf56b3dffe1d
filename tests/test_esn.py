"""The ESN estimator against invariants, closed forms and independent reference code."""

from __future__ import annotations

import logging

import numpy as np
import pytest
import scipy.linalg

from esn import (
    ESN,
    ESNState,
    NotFittedError,
    PerAxisESN,
    WindowedLinear,
    clone,
    cross_validate,
    kfold_sequences,
    max_abs_error,
    nrmse,
    rmse,
)
from esn.ridge import RidgeAccumulator


# ---------------------------------------------------------------------- data
def narma10(n_steps: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """NARMA-10: u ~ U[0, 0.5]; returns (u(n), y(n+1)) so the target depends on u(n)."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(0.0, 0.5, n_steps + 51)
    y = np.zeros(n_steps + 51)
    for t in range(9, n_steps + 50):
        y[t + 1] = (0.3 * y[t] + 0.05 * y[t] * y[t - 9 : t + 1].sum()
                    + 1.5 * u[t - 9] * u[t] + 0.1)
    return u[50:-1, None], y[51:, None]


def sequences(n_seq: int = 12, n_in: int = 2, n_out: int = 3, seed: int = 0):
    """Short sequences of random lengths with a nonlinear response with memory."""
    rng = np.random.default_rng(seed)
    X, Y = [], []
    for length in rng.integers(8, 40, n_seq):
        u = rng.uniform(0.0, 1.0, (length, n_in))
        state = np.zeros(n_out)
        ys = []
        for row in u:
            state = 0.7 * state + 0.3 * np.tanh(row.sum() * np.arange(1, n_out + 1) / n_out)
            ys.append(state ** 2)
        X.append(u)
        Y.append(np.array(ys))
    return X, Y


def reference_features(model: ESN, u_seq: np.ndarray, y_seq: np.ndarray) -> np.ndarray:
    """Teacher-forced feature rows of one sequence, with dense numpy and a plain loop."""
    W = model.W_.toarray()
    x = np.zeros(model.n_reservoir)
    y_prev = np.zeros(y_seq.shape[1])
    rows = []
    for u, y in zip(u_seq, y_seq, strict=True):
        u_in = np.r_[u, 1.0] if model.bias else u
        pre = model.W_in_ @ u_in + W @ x
        if model.W_fb_ is not None:
            pre += model.W_fb_ @ y_prev
        x = (1 - model.leak_rate) * x + model.leak_rate * np.tanh(pre)
        rows.append(np.r_[[1.0] * (model.readout == "1_u_x"), u, x])
        y_prev = y
    return np.array(rows)


# ---------------------------------------------------------------------- reservoir
def test_echo_state_property_two_initial_states_converge():
    X, Y = sequences(n_seq=2)
    m = ESN(n_reservoir=80, spectral_radius=0.9, sparsity=0.9).fit(X, Y)
    rng = np.random.default_rng(1)
    a = ESNState(rng.uniform(-1, 1, 80), np.zeros(3))
    b = ESNState(rng.uniform(-1, 1, 80), np.zeros(3))
    gap0 = np.linalg.norm(a.x - b.x)
    for u in rng.uniform(0, 1, (300, 2)):
        a, _ = m.step(a, u)
        b, _ = m.step(b, u)
    assert np.linalg.norm(a.x - b.x) < 1e-8 * gap0


@pytest.mark.parametrize(
    ("n", "sparsity", "rho"),
    [(50, 0.8, 0.95), (120, 0.97, 1.3), (320, 0.99, 0.5),  # 320 > 300: the ARPACK path
     pytest.param(1000, 0.97, 0.95, marks=pytest.mark.slow)],
)
def test_spectral_radius_and_sparsity_as_asked(n, sparsity, rho):
    m = ESN(n_reservoir=n, sparsity=sparsity, spectral_radius=rho, seed=3).fit(
        np.zeros((5, 1)), np.zeros((5, 1))
    )
    radius = np.abs(scipy.linalg.eigvals(m.W_.toarray())).max()
    assert radius == pytest.approx(rho, rel=1e-6)
    assert m.W_.nnz == round((1 - sparsity) * n * n)


def test_nilpotent_draw_is_kept_and_reported(caplog):
    """N = 5 at sparsity 0.96 keeps one weight: off the diagonal the matrix is nilpotent."""
    seen = set()
    for seed in range(20):
        with caplog.at_level(logging.WARNING, logger="esn.reservoir"):
            caplog.clear()
            m = ESN(n_reservoir=5, sparsity=0.96, spectral_radius=0.9, seed=seed).fit(
                np.zeros((3, 1)), np.zeros((3, 1))
            )
        diagonal = m.W_.diagonal().any()
        seen.add(bool(diagonal))
        if diagonal:
            assert np.abs(m.W_.diagonal()).max() == pytest.approx(0.9)
            assert not caplog.records
        else:
            assert m.raw_spectral_radius_ == 0.0
            assert "nilpotent" in caplog.text
    assert seen == {True, False}


# ---------------------------------------------------------------------- readout
@pytest.mark.parametrize(
    "params",
    [
        dict(n_reservoir=30),  # rows > features: normal equations
        dict(n_reservoir=400, sparsity=0.99),  # rows < features: kernel form
        dict(n_reservoir=40, feedback_scaling=0.5, leak_rate=0.3, bias=True,
             readout="1_u_x", washout=5, ridge=1e-3),
    ],
)
def test_ridge_readout_equals_direct_least_squares(params):
    X, Y = sequences()
    m = ESN(**params).fit(X, Y)
    Z = np.concatenate(
        [reference_features(m, x, y)[m.washout :] for x, y in zip(X, Y, strict=True)]
    )
    T = np.concatenate([y[m.washout :] for y in Y])
    F = Z.shape[1]
    aug_Z = np.vstack([Z, np.sqrt(m.ridge) * np.eye(F)])
    aug_T = np.vstack([T, np.zeros((F, T.shape[1]))])
    W_ref = np.linalg.lstsq(aug_Z, aug_T, rcond=None)[0].T
    np.testing.assert_allclose(m.readout_, W_ref, rtol=1e-6, atol=1e-9)


def test_ridge_accumulator_block_order_and_forms_agree():
    rng = np.random.default_rng(0)
    Z, Y = rng.normal(size=(60, 20)), rng.normal(size=(60, 2))
    one = RidgeAccumulator(20, 2)
    one.add(Z, Y)
    blocks = RidgeAccumulator(20, 2)
    for lo, hi in ((40, 50), (0, 15), (15, 40), (50, 60)):  # kernel form until 20 rows seen
        blocks.add(Z[lo:hi], Y[lo:hi])
    np.testing.assert_allclose(blocks.solve(0.5), one.solve(0.5), rtol=1e-10)
    few = RidgeAccumulator(20, 2)
    few.add(Z[:12], Y[:12])  # kernel form only
    ref = np.linalg.solve(Z[:12].T @ Z[:12] + 0.5 * np.eye(20), Z[:12].T @ Y[:12]).T
    np.testing.assert_allclose(few.solve(0.5), ref, rtol=1e-9)


def test_batch_fit_equals_fit_on_concatenated_features():
    """Fitting a list = one ridge solve on the row-wise concatenation of every sequence's
    teacher-forced feature rows (each sequence from the initial state, its first ``washout``
    rows dropped). Hence the order of the sequences does not matter, and a batched prediction
    equals predicting each sequence alone."""
    X, Y = sequences()
    kw = dict(n_reservoir=50, feedback_scaling=0.3, washout=3)
    m = ESN(**kw).fit(X, Y)
    perm = np.random.default_rng(2).permutation(len(X))
    m_perm = ESN(**kw).fit([X[i] for i in perm], [Y[i] for i in perm])
    np.testing.assert_allclose(m_perm.readout_, m.readout_, rtol=1e-9, atol=1e-12)
    batched = m.predict(X)
    for x, p in zip(X, batched, strict=True):
        np.testing.assert_allclose(m.predict(x)[0], p, rtol=1e-12, atol=1e-12)
    m_one = ESN(**kw).fit(X[0], Y[0])
    m_list = ESN(**kw).fit([X[0]], [Y[0]])
    np.testing.assert_array_equal(m_one.readout_, m_list.readout_)


def test_washout_longer_than_all_sequences_is_refused():
    X, Y = sequences(n_seq=3)
    with pytest.raises(ValueError, match="washout=100 leaves no training steps"):
        ESN(washout=100).fit(X, Y)


# ---------------------------------------------------------------------- running
@pytest.mark.parametrize("feedback", [0.0, 0.4])
def test_step_reproduces_predict_and_readout_relation(feedback):
    X, Y = sequences()
    m = ESN(n_reservoir=60, feedback_scaling=feedback, leak_rate=0.5, bias=True,
            readout="1_u_x").fit(X, Y)
    pred = m.predict(X[4])[0]
    state = m.initial_state()
    x0 = state.x.copy()
    for n, u in enumerate(X[4]):
        new, y = m.step(state, u)
        np.testing.assert_allclose(y, pred[n], rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(m.readout_ @ m.features(new, u), y, rtol=1e-10, atol=1e-12)
        state = new
    m.step(m.initial_state(), X[4][0])
    np.testing.assert_array_equal(m.initial_state().x, x0)  # pure: nothing kept in the model


def test_feedback_is_teacher_forced_in_fit_and_free_in_predict():
    """With feedback, the training features use the true previous targets: replacing the
    targets changes the reservoir drive (not only the readout)."""
    X, Y = sequences()
    m = ESN(n_reservoir=40, feedback_scaling=1.0).fit(X, Y)
    Y2 = [2.0 * y + 1.0 for y in Y]
    Z1 = reference_features(m, X[0], Y[0])
    Z2 = reference_features(m, X[0], Y2[0])
    assert np.abs(Z1 - Z2)[1:].max() > 1e-3
    assert np.abs(Z1 - Z2)[0].max() == 0.0  # step 0 sees the initial y = 0 in both


def test_same_seed_same_output_other_seed_differs():
    X, Y = sequences()
    p1 = ESN(seed=7).fit(X, Y).predict(X)
    p2 = ESN(seed=7).fit(X, Y).predict(X)
    p3 = ESN(seed=8).fit(X, Y).predict(X)
    for a, b in zip(p1, p2, strict=True):
        np.testing.assert_array_equal(a, b)
    assert max(np.abs(a - c).max() for a, c in zip(p1, p3, strict=True)) > 1e-6


def test_narma10_beats_windowed_linear_baseline():
    """NARMA-10 (3000 training, 1000 test steps, 100-step washout): the ESN reaches
    NRMSE < 0.25 (measured 0.18) and less than 60 % of the best windowed linear model
    (window 10/20/30; measured 0.53)."""
    u, y = narma10(4000, seed=0)
    m = ESN(n_reservoir=200, spectral_radius=0.95, input_scaling=0.5, sparsity=0.9,
            ridge=1e-8, bias=True, readout="1_u_x", washout=100, seed=1)
    m.fit(u[:3000], y[:3000])
    esn_err = nrmse(y[3100:], m.predict(u[3000:])[0][100:])[0]
    base_err = min(
        nrmse(y[3100:], WindowedLinear(window=w).fit(u[:3000], y[:3000]).predict(u[3000:])[0][
            100:])[0]
        for w in (10, 20, 30)
    )
    assert esn_err < 0.25
    assert esn_err < 0.6 * base_err


def actuator(p: np.ndarray) -> np.ndarray:
    """A toy forward response with memory: first-order lag of p^1.5."""
    out = np.zeros_like(p)
    for n in range(len(p)):
        out[n] = 0.6 * (out[n - 1] if n else 0.0) + 0.4 * p[n] ** 1.5
    return out


def test_inverse_use_predicts_input_from_output():
    """Fit output -> input: a pressure-like input recovered from a lagged response."""
    rng = np.random.default_rng(5)
    P = [np.repeat(rng.uniform(0.1, 0.6, (8, 1)), 6, axis=0) for _ in range(12)]  # steps
    tip = [actuator(p) for p in P]
    inverse = ESN(n_reservoir=100, spectral_radius=0.8, ridge=1e-6).fit(tip[:9], P[:9])
    assert nrmse(P[9:], inverse.predict(tip[9:]))[0] < 0.15


def test_float32_matches_float64():
    X, Y = sequences()
    p64 = ESN(n_reservoir=60, feedback_scaling=0.3).fit(X, Y).predict(X)
    m32 = ESN(n_reservoir=60, feedback_scaling=0.3, dtype="float32").fit(X, Y)
    p32 = m32.predict(X)
    assert m32.readout_.dtype == np.float32 and p32[0].dtype == np.float32
    assert m32.W_.dtype == np.float32 and m32.initial_state().x.dtype == np.float32
    scale = np.concatenate(Y).std()
    assert max(np.abs(a - b).max() for a, b in zip(p64, p32, strict=True)) < 1e-3 * scale


def test_astype_float32_copy_of_a_fitted_model():
    X, Y = sequences()
    m64 = ESN(n_reservoir=60, feedback_scaling=0.3).fit(X, Y)
    p64 = m64.predict(X)
    m32 = m64.astype("float32")
    assert m32 is not m64 and m32.dtype == "float32" and m64.W_.dtype == np.float64
    assert {a.dtype for a in (m32.W_, m32.W_in_, m32.W_fb_, m32.readout_)} == {np.dtype("float32")}
    p32 = m32.predict(X)
    assert p32[0].dtype == np.float32
    scale = np.concatenate(Y).std()
    assert max(np.abs(a - b).max() for a, b in zip(p64, p32, strict=True)) < 1e-3 * scale
    np.testing.assert_array_equal(m64.predict(X)[0], p64[0])  # the original is untouched
    with pytest.raises(ValueError, match="dtype"):
        m64.astype("float16")
    per_axis = PerAxisESN([ESN(n_reservoir=n) for n in (40, 30, 20)]).fit(X, Y)
    cast = per_axis.astype("float32")
    assert all(e.readout_.dtype == np.float32 for e in cast.estimators_)
    assert all(e.readout_.dtype == np.float64 for e in per_axis.estimators_)


# ---------------------------------------------------------------------- conventions
def test_not_fitted_errors():
    m = ESN()
    for call in (lambda: m.predict(np.zeros((3, 1))), m.initial_state,
                 lambda: m.step(None, np.zeros(1))):
        with pytest.raises(NotFittedError, match="not fitted yet"):
            call()
    with pytest.raises(NotFittedError):
        PerAxisESN([ESN()]).predict(np.zeros((3, 1)))


def test_get_params_set_params_round_trip():
    m = ESN(n_reservoir=33, ridge=1e-3, readout="1_u_x")
    params = m.get_params()
    assert params["n_reservoir"] == 33 and params["readout"] == "1_u_x"
    assert len(params) == 12
    other = ESN().set_params(**params)
    assert other.get_params() == params
    c = clone(m, seed=5)
    assert c.seed == 5 and c.n_reservoir == 33 and c is not m
    with pytest.raises(ValueError, match="no parameter 'units'"):
        m.set_params(units=3)
    X, Y = sequences(n_seq=2)
    m.fit(X, Y)
    assert m.get_params() == params  # fitting does not overwrite hyperparameters
    assert "n_reservoir=33" in repr(m)


@pytest.mark.parametrize(
    ("params", "message"),
    [
        (dict(sparsity=1.0), r"sparsity must be in \[0, 1\), got 1.0"),
        (dict(leak_rate=0.0), r"leak_rate must be in \(0, 1\]"),
        (dict(n_reservoir=0), "n_reservoir must be an integer >= 1"),
        (dict(ridge=-1.0), "ridge must be a finite number >= 0"),
        (dict(readout="x"), "readout must be one of"),
        (dict(dtype="float16"), "dtype must be one of"),
    ],
)
def test_invalid_parameters_are_named(params, message):
    with pytest.raises(ValueError, match=message):
        ESN(**params).fit(np.zeros((4, 1)), np.zeros((4, 1)))


def test_bad_inputs_are_named():
    m = ESN(n_reservoir=10)
    with pytest.raises(ValueError, match=r"sequence 1: X_list\[1\] has 5 time steps"):
        m.fit([np.zeros((4, 1)), np.zeros((5, 1))], [np.zeros((4, 1)), np.zeros((6, 1))])
    with pytest.raises(ValueError, match=r"X_list\[0\] has a non-finite value at time step 2"):
        m.fit(np.array([[0.0], [1.0], [np.nan]]), np.zeros((3, 1)))
    m.fit(np.zeros((4, 2)), np.zeros((4, 1)))
    with pytest.raises(ValueError, match="X_list has 3 features, the model was fitted with 2"):
        m.predict(np.zeros((4, 3)))


# ---------------------------------------------------------------------- per axis
def test_per_axis_matches_separate_models():
    X, Y = sequences()
    specs = [dict(n_reservoir=30, seed=1), dict(n_reservoir=50, feedback_scaling=0.3, seed=2),
             dict(n_reservoir=20, sparsity=0.8, leak_rate=0.5, ridge=1e-3, seed=3)]
    pa = PerAxisESN([ESN(**s) for s in specs]).fit(X, Y)
    separate = [ESN(**s).fit(X, [y[:, [k]] for y in Y]) for k, s in enumerate(specs)]
    for i, p in enumerate(pa.predict(X)):
        for k, m in enumerate(separate):
            np.testing.assert_allclose(p[:, k], m.predict(X[i])[0][:, 0], rtol=1e-12)
    state = pa.initial_state()
    for u in X[0][:5]:
        state, y = pa.step(state, u)
        np.testing.assert_allclose(pa.readout_ @ pa.features(state, u), y, rtol=1e-12)
    assert pa.estimators[0] is not pa.estimators_[0]  # templates stay unfitted


def test_paper_table1_has_n_plus_two_weights_per_axis():
    X, Y = sequences(n_seq=6)  # 2 inputs: pressure and theta in the study
    pa = PerAxisESN.paper_table1().fit(X, Y)
    assert [e.readout_.shape[1] for e in pa.estimators_] == [2067, 102, 102]
    assert [e.spectral_radius for e in pa.estimators_] == [0.5, 0.550113, 0.855145]
    assert {e.seed for e in pa.estimators_} == {123}


# ---------------------------------------------------------------------- metrics, baseline, cv
def test_metrics_closed_form():
    y = np.array([[0.0, 1.0], [2.0, 1.0], [4.0, 1.0]])
    p = np.array([[1.0, 1.0], [2.0, 1.0], [1.0, 4.0]])
    np.testing.assert_allclose(rmse(y, p), [np.sqrt(10 / 3), np.sqrt(3)])
    np.testing.assert_allclose(max_abs_error([y[:1], y[1:]], [p[:1], p[1:]]), [3.0, 3.0])
    np.testing.assert_allclose(nrmse(y, p)[0], np.sqrt(10 / 3) / np.std([0.0, 2.0, 4.0]))
    with pytest.raises(ValueError, match="y_true has shape"):
        rmse(y, p[:2])


def test_windowed_linear_recovers_an_fir_filter_exactly():
    rng = np.random.default_rng(0)
    taps = np.array([0.5, -0.2, 0.1])
    X = [rng.normal(size=(50, 1)) for _ in range(3)]
    Y = [np.convolve(x[:, 0], taps)[:50, None] + 0.3 for x in X]  # zero before the start
    b = WindowedLinear(window=3).fit(X, Y)
    np.testing.assert_allclose(b.coef_[0], [0.3, *taps], atol=1e-10)
    with pytest.raises(ValueError, match="window must be an integer >= 1, got 0"):
        WindowedLinear(window=0).fit(X, Y)


def test_kfold_by_sequence_partitions_and_cross_validate():
    folds = kfold_sequences(11, 4, seed=1)
    vals = np.concatenate([v for _, v in folds])
    assert sorted(vals.tolist()) == list(range(11))
    for train, val in folds:
        assert not set(train) & set(val) and len(train) + len(val) == 11
    with pytest.raises(ValueError, match=r"n_folds must be an integer in \[2, n_sequences=3\]"):
        kfold_sequences(3, 5)
    X, Y = sequences()
    cv = cross_validate(ESN(n_reservoir=20), X, Y, n_folds=3)
    assert cv.rmse.shape == (3, 3) and cv.nrmse.shape == (3, 3)
    assert cv.mean("rmse") == pytest.approx(cv.rmse.mean())


@pytest.mark.parametrize("module", ["esn", "esn.io", "esn.metrics", "esn.model"])
def test_docstring_examples(module):
    """The walkthroughs in the docstrings (incl. the inverse-use example) run as written."""
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(module), raise_on_error=False)
    assert result.attempted > 0 and result.failed == 0
