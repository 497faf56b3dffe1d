"""The shared hysteresis and relaxation forms (twin.lag) against closed-form cases: a
first-order stage's step response, a play operator's loop width, the Mullins factor's limits,
and the batch forms against the online ones."""

from __future__ import annotations

import doctest

import numpy as np
import pytest

import twin.lag
from twin.lag import (
    decay,
    mullins_factor,
    mullins_history,
    pi_radii,
    play,
    play_operators,
    play_scalar,
    pressure_rates,
    relax,
    settle_tau,
    stage_ends,
)


def test_doctests() -> None:
    assert doctest.testmod(twin.lag).failed == 0


def test_a_first_order_stage_steps_as_one_minus_exp_of_minus_t_over_tau() -> None:
    """A unit target held over many holds of any length: the stage at the end of hold k is
    ``1 - exp(-t_k / tau)``, t_k the time since the command."""
    rng = np.random.default_rng(1)
    holds = rng.uniform(0.05, 2.0, 30)
    tau = 1.7
    ends = stage_ends(np.ones((30, 3)), decay(holds, tau)[:, None], np.zeros(3))
    closed = 1.0 - np.exp(-np.cumsum(holds) / tau)
    np.testing.assert_allclose(ends, np.repeat(closed[:, None], 3, axis=1), rtol=1e-12)


def test_a_stage_from_any_start_decays_toward_its_target() -> None:
    y = stage_ends(np.full(1, 5.0), decay([2.0], 4.0), np.array(1.0))
    assert y[0] == pytest.approx(5.0 + (1.0 - 5.0) * np.exp(-0.5))
    assert relax(1.0, 5.0, float(np.exp(-0.5))) == pytest.approx(y[0], rel=1e-15)
    assert isinstance(relax(1.0, 5.0, 0.5), float)  # floats in, a float out (online paths)


def test_decay_of_an_instant_stage_is_zero() -> None:
    assert decay(np.array([0.0, 3.0]), 0.0).tolist() == [0.0, 0.0]
    np.testing.assert_allclose(decay(np.array([2.0, 2.0]), np.array([0.0, 2.0])),
                               [0.0, np.exp(-1.0)])
    assert decay(np.array([0.0]), 1.0)[0] == 1.0  # no time, no change


@pytest.mark.parametrize("radius", [0.0, 0.03, 0.1])
def test_a_play_operators_loop_is_two_radii_wide(radius: float) -> None:
    """On a slow cycle up to 0.6 MPa and back (after the first rise from rest wiped the
    state), the output is ``p - r`` going up and ``p + r`` coming down: at the same output
    the two branches are ``2 r`` apart in pressure."""
    up = np.linspace(0.0, 0.6, 601)
    down = up[::-1][1:]
    out = play_operators(np.concatenate([up, down]), [radius])[:, 0]
    rising, falling = out[:601], out[601:]
    inside = up > radius  # the first rise has lifted the output off 0
    np.testing.assert_allclose(rising[inside], up[inside] - radius, atol=1e-12)
    below_top = down < 0.6 - 2 * radius  # the fall has turned the output around
    np.testing.assert_allclose(falling[below_top], down[below_top] + radius, atol=1e-12)
    level = 0.3  # the pressures at which each branch reads this output
    width = np.interp(level, falling[::-1], down[::-1]) - np.interp(level, rising, up)
    assert width == pytest.approx(-2 * radius, abs=1e-9)


def test_radius_zero_is_the_command_and_only_the_order_of_the_commands_matters() -> None:
    p = np.array([0.2, 0.5, 0.1, 0.4])
    np.testing.assert_array_equal(play_operators(p, [0.0])[:, 0], p)
    fine = np.concatenate([np.linspace(0.0, 0.5, 50), np.linspace(0.5, 0.1, 50)])
    assert play_operators(fine, [0.05])[-1, 0] == play_operators([0.5, 0.1], [0.05])[-1, 0]


def test_the_play_forms_agree() -> None:
    """The batch form over paths (n, T), the array step and the scalar step, exactly."""
    rng = np.random.default_rng(2)
    paths = rng.uniform(0.0, 0.6, (4, 25)).round(3)
    radii = np.array([0.0, 0.02, 0.05])
    batch = play_operators(paths, radii)
    assert batch.shape == (4, 25, 3)
    for i, path in enumerate(paths):
        np.testing.assert_array_equal(batch[i], play_operators(path, radii))
        state, scalars = np.zeros(3), [0.0, 0.0, 0.0]
        for k, p in enumerate(path):
            state = play(p, radii, state)
            scalars = [play_scalar(float(p), float(r), y) for r, y in zip(radii, scalars,
                                                                        strict=True)]
            np.testing.assert_array_equal(batch[i, k], state)
            np.testing.assert_array_equal(batch[i, k], scalars)


def test_the_mullins_factor_runs_from_virgin_to_stabilised() -> None:
    constants = {"ratio": 1.4, "cycles_efold": 2.0, "p_ref_mpa": 0.6}
    assert mullins_factor(0.6, 0, **constants) == pytest.approx(1.4)  # virgin: no cycle yet
    assert mullins_factor(0.6, 200, **constants) == pytest.approx(1.0)  # stabilised
    assert mullins_factor(0.9, 200, **constants) == pytest.approx(1.0)  # beyond p_ref: same
    # cycled far below p_ref: softened in proportion to the peak only
    assert mullins_factor(0.15, 200, **constants) == pytest.approx(1.0 + 0.4 * 0.75)
    assert mullins_factor(0.6, 2, **constants) == pytest.approx(1.0 + 0.4 * np.exp(-1.0))
    assert mullins_factor(0.6, 5, ratio=1.0, cycles_efold=2.0, p_ref_mpa=0.6) == 1.0


def test_the_mullins_history_counts_the_peaks_passed() -> None:
    peak, cycles = mullins_history([0.2, 0.4, 0.3, 0.5, 0.1, 0.1])
    assert peak.tolist() == [0.2, 0.4, 0.4, 0.5, 0.5, 0.5]
    assert cycles.tolist() == [0, 0, 1, 1, 2, 2]  # a fall after a rise passes a peak
    paths = np.array([[0.2, 0.4, 0.3, 0.5], [0.5, 0.1, 0.6, 0.6]])
    peaks, counts = mullins_history(paths)
    for i, path in enumerate(paths):
        np.testing.assert_array_equal(peaks[i], mullins_history(path)[0])
        np.testing.assert_array_equal(counts[i], mullins_history(path)[1])


def test_settling_slows_with_the_pressure_rate() -> None:
    rates = pressure_rates([0.2, 0.6, 0.5], [4.0, 1.0, 2.0])
    np.testing.assert_allclose(rates, [0.2 / 4.0, 0.4 / 4.0, 0.1 / 1.0])  # over the last hold
    taus = settle_tau(rates, tau_s=0.8, gain=2.0, rate_ref_mpa_s=0.1)
    np.testing.assert_allclose(taus, 0.8 * (1.0 + 2.0 * rates / 0.1))
    assert settle_tau(5.0, tau_s=0.8, gain=0.0, rate_ref_mpa_s=0.1) == 0.8
    both = pressure_rates(np.array([[0.2, 0.6, 0.5], [0.1, 0.1, 0.3]]),
                          np.array([[4.0, 1.0, 2.0], [1.0, 2.0, 3.0]]))
    np.testing.assert_array_equal(both[0], rates)


def test_a_prandtl_ishlinskii_operators_radii_are_evenly_spaced_up_to_the_largest() -> None:
    np.testing.assert_allclose(pi_radii(0.05, 5), [0.01, 0.02, 0.03, 0.04, 0.05])
    assert pi_radii(0.0, 3).tolist() == [0.0, 0.0, 0.0]
