"""Recursive least squares: exact ridge with forgetting 1, closed form with forgetting < 1."""

from __future__ import annotations

import numpy as np
import pytest

from esn import ESN
from twin import RecursiveLeastSquares


def ridge(Z: np.ndarray, Y: np.ndarray, delta: float, W0: np.ndarray | None = None) -> np.ndarray:
    rhs = Z.T @ Y + (0.0 if W0 is None else delta * W0.T)
    return np.linalg.solve(Z.T @ Z + delta * np.eye(Z.shape[1]), rhs).T


def test_forgetting_one_is_batch_ridge() -> None:
    rng = np.random.default_rng(0)
    Z = rng.normal(size=(500, 25))
    Y = Z @ rng.normal(size=(25, 3)) + 0.1 * rng.normal(size=(500, 3))
    rls = RecursiveLeastSquares(np.zeros((3, 25)), forgetting=1.0, delta=0.5)
    for z, y in zip(Z, Y, strict=True):
        rls.update(z, y)
    W = ridge(Z, Y, 0.5)
    assert np.abs(rls.weights - W).max() <= 1e-10 * np.abs(W).max()
    np.testing.assert_allclose(rls.P, np.linalg.inv(Z.T @ Z + 0.5 * np.eye(25)), atol=1e-12)


def test_converges_to_the_esn_ridge_readout_on_stationary_data() -> None:
    """RLS on an ESN's features from a zero prior reproduces the ESN's own ridge fit."""
    rng = np.random.default_rng(1)
    X = [np.c_[rng.uniform(0.1, 0.6, 60), np.full(60, 1.0)] for _ in range(6)]
    Y = [np.c_[np.cumsum(x[:, 0]), x[:, 0] ** 2, -x[:, 0]] for x in X]
    model = ESN(n_reservoir=40, sparsity=0.9, ridge=0.05, seed=3).fit(X, Y)
    rls = RecursiveLeastSquares(np.zeros_like(model.readout_), forgetting=1.0, delta=0.05)
    for x, y in zip(X, Y, strict=True):
        state = model.initial_state()
        for u, target in zip(x, y, strict=True):
            state, _ = model.step(state, u)
            rls.update(model.features(state, u), target)
    rel = np.abs(rls.weights - model.readout_).max() / np.abs(model.readout_).max()
    assert rel < 1e-6


def test_forgetting_one_with_a_prior_is_ridge_towards_the_prior() -> None:
    rng = np.random.default_rng(2)
    Z = rng.normal(size=(80, 12))
    Y = rng.normal(size=(80, 2))
    W0 = rng.normal(size=(2, 12))
    rls = RecursiveLeastSquares(W0.copy(), forgetting=1.0, delta=3.0)
    for z, y in zip(Z, Y, strict=True):
        rls.update(z, y)
    np.testing.assert_allclose(rls.weights, ridge(Z, Y, 3.0, W0), atol=1e-10)


def test_tracks_a_change_that_forgetting_one_averages_away() -> None:
    rng = np.random.default_rng(3)
    W_a, W_b = rng.normal(size=(1, 8)), rng.normal(size=(1, 8))
    fast = RecursiveLeastSquares(np.zeros((1, 8)), forgetting=0.9)
    slow = RecursiveLeastSquares(np.zeros((1, 8)), forgetting=1.0)
    for i in range(2000):
        z = rng.normal(size=8)
        y = (W_a if i < 1000 else W_b) @ z
        fast.update(z, y)
        slow.update(z, y)
    assert np.abs(fast.weights - W_b).max() < 1e-4
    assert np.abs(slow.weights - W_b).max() > 0.1


def test_no_covariance_windup_on_poor_excitation() -> None:
    """Data in one direction only: the other directions keep their prior (no wind-up), the
    excited one keeps a finite memory of about 1 / (1 - lambda) samples."""
    lam = 0.9
    rls = RecursiveLeastSquares(np.zeros((1, 50)), forgetting=lam, delta=1.0)
    direction = np.zeros(50)
    direction[0] = 1.0
    for _ in range(5000):
        rls.update(direction, np.ones(1))
    P = rls.P
    np.testing.assert_allclose(P[1:, 1:], np.eye(49), atol=1e-12)
    assert P[0, 0] == pytest.approx((1.0 - lam) / lam, rel=1e-9)  # the fixed point
    assert rls.weights[0, 0] == pytest.approx(1.0, abs=1e-12)
    assert np.all(rls.weights[0, 1:] == 0.0)


def test_refuses_bad_parameters() -> None:
    with pytest.raises(ValueError, match=r"forgetting must be in \(0, 1\]"):
        RecursiveLeastSquares(np.zeros((1, 3)), forgetting=1.5)
    with pytest.raises(ValueError, match="delta must be > 0"):
        RecursiveLeastSquares(np.zeros((1, 3)), delta=0.0)
    with pytest.raises(ValueError, match="float64 array of shape"):
        RecursiveLeastSquares(np.zeros(3))
