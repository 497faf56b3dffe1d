"""studies.print_spread: the prints' offsets and gains recovered from synthetic recordings of
a known response, tracking outliers dropped, and the spread of a new print's effect in closed
form."""

from __future__ import annotations

import numpy as np
import pytest

from fea.surface import AngleInterpolatedCurves
from studies.print_spread import print_spread, spread_of
from twin.dynamic import DynamicParams, DynamicResponse

THETAS = (40.0, 60.0, 80.0, 100.0)
OFFSETS = np.array([[0.3, -0.1, 0.2], [-0.2, 0.1, -0.4], [0.1, 0.0, 0.1], [-0.2, 0.0, 0.1]])
GAINS = np.array([-0.04, 0.02, 0.05, -0.03])


class _Curve:
    """A toy settled FEA curve: tip (100 - 5 p, 2 p cos(theta), -10 p) mm at p MPa."""

    def __init__(self, theta_deg: float) -> None:
        self.theta_deg, self.p_max_mpa = theta_deg, 0.6

    def tip_at(self, p):
        p = np.asarray(p, float)
        return np.column_stack([100.0 - 5.0 * p, 2.0 * p * np.cos(np.deg2rad(self.theta_deg)),
                                -10.0 * p])


def _response() -> DynamicResponse:
    surface = AngleInterpolatedCurves({t: _Curve(t) for t in THETAS})
    return DynamicResponse(surface, DynamicParams(scale=1.1, settle_tau_s=0.5))


def _recordings(response, noise_mm: float, seed: int):
    """Six sequences of 40 random steps per printed angle: the response's tips with each
    print's offset and relative travel, plus camera noise (SYNTHETIC)."""
    rng = np.random.default_rng(seed)
    X, Y, T = [], [], []
    for g, theta in enumerate(THETAS):
        for _ in range(6):
            p = rng.uniform(0.0, 0.6, 40)
            t = np.cumsum(rng.uniform(1.0, 4.0, 40))
            tip = response.tip_sequence(theta, p, t)
            u = tip - response.tip_at(theta, [0.0])[0]
            X.append(np.column_stack([p, np.full(40, np.deg2rad(theta))]))
            Y.append(tip + OFFSETS[g] + GAINS[g] * u + rng.normal(0.0, noise_mm, tip.shape))
            T.append(t)
    return X, Y, T


def test_the_prints_offsets_and_gains_are_recovered():
    response = _response()
    X, Y, T = _recordings(response, noise_mm=0.01, seed=0)
    Y[3][7] += [20.0, 0.0, 0.0]  # a tracking outlier: dropped
    spread = print_spread(X, Y, T, response)
    assert spread.thetas_deg == THETAS and spread.n_prints == 4
    np.testing.assert_allclose(spread.offsets_mm, OFFSETS, atol=0.01)
    np.testing.assert_allclose(spread.gains, GAINS, atol=0.002)
    record = spread.record()
    assert record["thetas_deg"] == list(THETAS) and len(record["gains"]) == 4


def test_the_spread_is_the_sd_of_the_offsets_and_the_gains_times_the_travel():
    """With the recovered effects the spread equals spread_of's closed form on the true ones,
    and with no gain spread it is the offsets' sample sd (n - 1)."""
    response = _response()
    X, Y, T = _recordings(response, noise_mm=0.01, seed=1)
    spread = print_spread(X, Y, T, response)
    u = [np.concatenate([response.tip_sequence(t, x[:, 0], tt) for x, tt in zip(
        X[6 * g:6 * g + 6], T[6 * g:6 * g + 6], strict=True)]) - response.tip_at(t, [0.0])[0]
        for g, t in enumerate(THETAS)]
    mean_u = np.array([v.mean(axis=0) for v in u])
    mean_u2 = np.array([(v**2).mean(axis=0) for v in u])
    np.testing.assert_allclose(spread.sd_mm, spread_of(OFFSETS, GAINS, mean_u, mean_u2),
                               atol=0.01)
    flat = spread_of(OFFSETS, np.zeros(4), mean_u, mean_u2)
    np.testing.assert_allclose(flat, OFFSETS.std(axis=0, ddof=1))
    # var(a) + 2 cov(a, b) E[u] + var(b) E[u^2], by hand on z
    da, db = OFFSETS[:, 2] - OFFSETS[:, 2].mean(), GAINS - GAINS.mean()
    by_hand = (da @ da + 2.0 * (da @ db) * mean_u[:, 2].mean()
               + (db @ db) * mean_u2[:, 2].mean()) / 3.0
    assert spread_of(OFFSETS, GAINS, mean_u, mean_u2)[2] == pytest.approx(np.sqrt(by_hand))


def test_one_printed_angle_is_refused():
    response = _response()
    X, Y, T = _recordings(response, noise_mm=0.01, seed=2)
    with pytest.raises(ValueError, match="at >= 2 printed angles"):
        print_spread(X[:6], Y[:6], T[:6], response)


def test_docstring_example():
    import doctest

    import studies.print_spread as module

    result = doctest.testmod(module, raise_on_error=False)
    assert result.attempted > 0 and result.failed == 0
