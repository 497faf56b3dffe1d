"""The response-table simulator: exact at the FEA nodes, smooth and shape-preserving between."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from twin import ResponseTableSimulator
from twin.pchip import evaluate_piecewise, hermite_coefficients, pchip_slopes

THETA = np.arange(35.0, 91.0, 5.0)  # half the 23-angle sweep; the mirror gives the rest
P = np.array([0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6])


def smooth_tip(p: np.ndarray, theta_deg: np.ndarray) -> np.ndarray:
    """A bending-like response: x shortens, y changes sign at 90 deg, z bends most at 90 deg."""
    r = np.radians(theta_deg)
    x = 100.0 - 12.0 * p**2 * np.sin(r) ** 2
    y = 25.0 * p * np.cos(r)
    z = -40.0 * p * np.sin(r) - 15.0 * p**2
    return np.stack([x, y, z], axis=-1)


@pytest.fixture(scope="module")
def table() -> ResponseTableSimulator:
    pp, tt = np.meshgrid(P, THETA)
    return ResponseTableSimulator(THETA, P, smooth_tip(pp, tt))


class FakeCurve:
    """Duck-typed fea.ResponseCurve: nodes plus the monotone interpolant."""

    def __init__(self, theta_deg: float, pressures_mpa: np.ndarray) -> None:
        self.theta_deg = theta_deg
        self.pressures_mpa = pressures_mpa
        self.tip_mm = smooth_tip(pressures_mpa, np.full(pressures_mpa.size, theta_deg))
        self.meta = {"theta_deg": theta_deg}

    def tip_at(self, p: np.ndarray) -> np.ndarray:
        return PchipInterpolator(self.pressures_mpa, self.tip_mm)(p)


@pytest.mark.parametrize("n", [2, 3, 9])
def test_pchip_equals_scipy(n: int) -> None:
    rng = np.random.default_rng(n)
    x = np.sort(rng.uniform(0.0, 1.0, n))
    y = rng.normal(size=(n, 4, 3))
    y[:, 0, 0] = np.cumsum(np.abs(y[:, 0, 0]))  # one monotone set
    y[: n // 2, 1, 1] = 0.0  # flat stretch
    xq = np.linspace(x[0], x[-1], 203)
    c = hermite_coefficients(x, y, pchip_slopes(x, y))
    np.testing.assert_allclose(
        evaluate_piecewise(x, c, xq), PchipInterpolator(x, y)(xq), rtol=0, atol=1e-12
    )


def test_reproduces_fea_nodes_exactly(table: ResponseTableSimulator) -> None:
    pp, tt = np.meshgrid(P, THETA)
    got = table.tip_mm(pp.ravel(), tt.ravel()).reshape(THETA.size, P.size, 3)
    np.testing.assert_allclose(got, smooth_tip(pp, tt), rtol=0, atol=1e-12)
    for t in THETA:
        assert np.abs(table.curve_at(t) - smooth_tip(P, np.full(P.size, t))).max() < 1e-12


def test_at_simulated_angles_equals_the_curve_interpolant(table: ResponseTableSimulator) -> None:
    pq = np.linspace(0.0, 0.6, 97)
    for t in (35.0, 60.0, 90.0):
        curve = PchipInterpolator(P, smooth_tip(P, np.full(P.size, t)))
        np.testing.assert_allclose(table.tip_mm(pq, t), curve(pq), rtol=0, atol=1e-12)


def test_mirror_symmetry_fills_the_other_half(table: ResponseTableSimulator) -> None:
    assert table.theta_range_deg == (35.0, 145.0)
    rng = np.random.default_rng(3)
    p, t = rng.uniform(0.0, 0.6, 200), rng.uniform(35.0, 145.0, 200)
    a, b = table.tip_mm(p, t), table.tip_mm(p, 180.0 - t)
    np.testing.assert_allclose(a[:, [0, 2]], b[:, [0, 2]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(a[:, 1], -b[:, 1], rtol=0, atol=1e-12)


def test_smooth_in_theta_bounded_second_differences(table: ResponseTableSimulator) -> None:
    h = 0.05
    theta = np.arange(35.0, 145.0 + h / 2, h)
    true_curvature = np.abs(np.diff(smooth_tip(0.6, theta), 2, axis=0)).max(axis=0) / h**2
    for p in (0.1, 0.35, 0.6):
        tip = table.tip_mm(np.full(theta.size, p), theta)
        second = np.abs(np.diff(tip, 2, axis=0)).max(axis=0) / h**2
        # C1 (no kinks: a kink would give a second difference ~ jump / h) and curvature of the
        # order of the true one
        assert np.all(second <= 3.0 * true_curvature + 1e-9), (p, second, true_curvature)


def test_no_overshoot_between_angles_or_pressures(table: ResponseTableSimulator) -> None:
    fine = np.linspace(0.0, 1.0, 41)
    nodes = table.theta_deg
    for p in (0.05, 0.3, 0.6):
        at_nodes = table.tip_mm(np.full(nodes.size, p), nodes)
        for j in range(nodes.size - 1):
            th = nodes[j] + fine * (nodes[j + 1] - nodes[j])
            v = table.tip_mm(np.full(th.size, p), th)
            lo = np.minimum(at_nodes[j], at_nodes[j + 1]) - 1e-12
            hi = np.maximum(at_nodes[j], at_nodes[j + 1]) + 1e-12
            assert np.all((v >= lo) & (v <= hi))
    for t in (40.0, 72.5):
        at_nodes = table.curve_at(t)
        for i in range(P.size - 1):
            v = table.tip_mm(P[i] + fine * (P[i + 1] - P[i]), t)
            lo = np.minimum(at_nodes[i], at_nodes[i + 1]) - 1e-12
            hi = np.maximum(at_nodes[i], at_nodes[i + 1]) + 1e-12
            assert np.all((v >= lo) & (v <= hi))


def test_scalar_fast_path_equals_vectorised(table: ResponseTableSimulator) -> None:
    rng = np.random.default_rng(5)
    p, t = rng.uniform(0.0, 0.6, 300), rng.choice([35.0, 47.3, 60.0, 121.0], 300)
    got = np.array([table.tip_scalar(a, b) for a, b in zip(p, t, strict=True)])
    np.testing.assert_allclose(got, table.tip_mm(p, t), rtol=0, atol=1e-12)
    reading = table.request(7, 0.3, 60.0)
    assert (reading.step, reading.lag_steps, reading.lag_s) == (7, 0, 0.0)
    np.testing.assert_array_equal(reading.tip_mm, table.tip_scalar(0.3, 60.0))


def test_from_curves_keeps_each_curves_nodes() -> None:
    grids = [P, np.array([0.0, 0.15, 0.3, 0.45, 0.6]), np.linspace(0.0, 0.65, 14)]
    curves = [FakeCurve(t, g) for t, g in zip([40.0, 65.0, 90.0], grids, strict=True)]
    table = ResponseTableSimulator.from_curves(curves)
    assert table.pressure_range_mpa == (0.0, 0.6)  # the smallest common range
    for c in curves:
        keep = c.pressures_mpa <= 0.6
        np.testing.assert_allclose(
            table.tip_mm(c.pressures_mpa[keep], c.theta_deg), c.tip_mm[keep], rtol=0, atol=1e-12
        )
    assert table.meta["curves"][0] == {"theta_deg": 40.0}


def test_save_load_roundtrip(table: ResponseTableSimulator, tmp_path) -> None:
    path = table.save(tmp_path / "sub" / "table.npz")
    again = ResponseTableSimulator.load(path)
    np.testing.assert_array_equal(again.theta_deg, table.theta_deg)
    np.testing.assert_array_equal(again.tip_mm(0.33, 100.0), table.tip_mm(0.33, 100.0))
    assert list(path.parent.iterdir()) == [path]  # no temp file left


def test_refuses_out_of_range_and_bad_shapes(table: ResponseTableSimulator) -> None:
    with pytest.raises(ValueError, match=r"pressure_mpa must be in \[0, 0.6\] MPa"):
        table.tip_scalar(0.7, 60.0)
    with pytest.raises(ValueError, match=r"pressure_mpa must be in"):
        table.tip_mm([0.1, -0.2], 60.0)
    with pytest.raises(ValueError, match=r"theta_deg must be in \[35, 145\] deg"):
        table.tip_mm(0.1, 150.0)
    with pytest.raises(ValueError, match="tip_mm must have shape"):
        ResponseTableSimulator(THETA, P, np.zeros((THETA.size, P.size, 2)))
    with pytest.raises(ValueError, match="strictly increasing"):
        ResponseTableSimulator(THETA, P[::-1], np.zeros((THETA.size, P.size, 3)))
    with pytest.raises(ValueError, match="at least 2 distinct angles"):
        ResponseTableSimulator([90.0], P, np.zeros((1, P.size, 3)))
