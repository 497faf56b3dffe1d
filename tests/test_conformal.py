"""esn.conformal: the finite-sample quantile, the known noise taken out against a known error
and noise, the interior groups, the larger scale of two schemes, and the new-group interval (its
Student-t group term in closed form, its coverage on data drawn from its own model)."""

from __future__ import annotations

import numpy as np
import pytest

from esn.conformal import (
    HeldOut,
    combined_scale,
    conformal_quantile,
    gap_geometry,
    group_half_width,
    interior_labels,
    new_group_scale,
    scheme_scale,
)


def test_conformal_quantile_is_the_finite_sample_rank():
    scores = np.arange(1.0, 11.0)[:, None]  # 10 scores: rank ceil(11 * 0.9) = 10
    assert conformal_quantile(scores, 0.9)[0] == 10.0
    assert conformal_quantile(scores, 0.5)[0] == 6.0


def test_interior_labels_leave_out_the_two_ends():
    assert interior_labels([35.0, 60.0, 120.0, 145.0, 60.0]) == [60.0, 120.0]
    assert interior_labels([1, 2]) == []


def test_the_known_noise_is_taken_out_of_the_quantile_of_error_plus_noise():
    """Error ~ N(0, 0.4), noise ~ N(0, 0.3) independent, s + s0 = 1: the 90 % quantile of
    |error| is 1.645 x 0.4 = 0.658, that of |error + noise| 1.645 x 0.5 = 0.822."""
    rng = np.random.default_rng(0)
    n = 200_000
    residual = rng.normal(0.0, 0.4, (n, 1)) + rng.normal(0.0, 0.3, (n, 1))
    held = HeldOut(residual, np.zeros((n, 1)))
    q = scheme_scale(held, floor=np.ones(1), level=0.9, noise_sd=0.3)
    assert q[0] == pytest.approx(1.645 * 0.4, rel=0.02)
    assert scheme_scale(held, floor=np.ones(1), level=0.9, noise_sd=0.0)[0] == pytest.approx(
        1.645 * 0.5, rel=0.02)


@pytest.mark.parametrize("within", [0.05, 0.1, 0.3, 1.0])
def test_with_white_noise_the_interval_holds_the_noise_free_error_at_every_share(within):
    """Error ``within w`` in units of a spread w in [0.5, 2] plus white noise of 0.3: the
    interval ``q w`` holds 90 % of the noise-free error where the noise is 6x the error as
    where it is a third of it (a factor on the quantile held 0.96 at 0.05, 0.95 at 0.1)."""
    rng = np.random.default_rng(2)
    m = 200_000
    w = rng.uniform(0.5, 2.0, (m, 1))
    held = HeldOut(rng.normal(0.0, within, (m, 1)) * w + rng.normal(0.0, 0.3, (m, 1)), w - 0.1)
    q = scheme_scale(held, floor=np.full(1, 0.1), level=0.9, noise_sd=0.3)
    error = rng.normal(0.0, within, (m, 1)) * w
    assert np.mean(np.abs(error) <= q * w) == pytest.approx(0.90, abs=0.01)


def test_the_noise_free_quantile_without_noise_is_the_plain_order_statistic():
    rng = np.random.default_rng(3)
    held = HeldOut(rng.normal(0.0, 1.0, (501, 2)), rng.uniform(0.5, 2.0, (501, 2)))
    floor = np.full(2, 0.1)
    np.testing.assert_allclose(  # sqrt of the squared order statistic: equal to round-off
        scheme_scale(held, floor=floor, level=0.9, noise_sd=0.0),
        conformal_quantile(np.abs(held.residual) / (held.spread + floor), 0.9), rtol=1e-14)


def test_combined_scale_is_the_larger_per_output_with_one_floor():
    rng = np.random.default_rng(1)
    spread = np.full((4000, 2), 1.0)
    narrow = HeldOut(rng.normal(0.0, [1.0, 3.0], (4000, 2)), spread)
    wide = HeldOut(rng.normal(0.0, [2.0, 1.0], (4000, 2)), spread)
    q, floor, info = combined_scale({"k-fold": narrow, "interior": wide}, level=0.9,
                                    noise_sd=0.0)
    np.testing.assert_allclose(floor, [0.1, 0.1])  # a tenth of the median spread
    np.testing.assert_allclose(q, [info["interior"]["scale"][0], info["k-fold"]["scale"][1]])
    assert q[0] == pytest.approx(1.645 * 2.0 / 1.1, rel=0.05)
    assert info["k-fold"]["n_steps"] == 4000
    assert info["interior"]["absolute_scale"][0] == pytest.approx(1.645 * 2.0, rel=0.05)


def test_the_group_half_width_is_students_t_over_the_groups():
    """Four groups, 90 %: t(0.95, 3) = 2.35336 (tables), times sqrt(1 + 1/4)."""
    b = group_half_width(np.array([1.0, 0.5, 0.0]), 4, 0.9)
    np.testing.assert_allclose(b, 2.35336 * np.sqrt(1.25) * np.array([1.0, 0.5, 0.0]),
                               rtol=1e-5)
    assert group_half_width(2.0, 30, 0.9) == pytest.approx(1.69913 * np.sqrt(31 / 30) * 2.0,
                                                           rel=1e-5)
    np.testing.assert_array_equal(group_half_width([0.0, 0.0], 1, 0.9), [0.0, 0.0])
    with pytest.raises(ValueError, match="at least 2 groups"):
        group_half_width(0.3, 1, 0.9)


def _new_group_data(rng, n_groups, *, within, group, interp, noise, m=20_000):
    """Held-out steps of the stated model (esn.conformal docstring), spread s + s0 = w in
    [0.5, 2]: k-fold residuals ``within w + noise``, interior ones with a held-out group's
    effect against n - 1 groups and an interpolation error ``interp w`` added."""
    def held(interior):
        w = rng.uniform(0.5, 2.0, (m, 1))
        r = rng.normal(0.0, within, (m, 1)) * w + rng.normal(0.0, noise, (m, 1))
        if interior:
            r += rng.normal(0.0, interp, (m, 1)) * w
            r += rng.normal(0.0, group * np.sqrt(1.0 + 1.0 / (n_groups - 1)), (m, 1))
        return HeldOut(r, w - 0.1)

    return held(False), held(True)


@pytest.mark.parametrize("within, group, interp", [(1.0, 0.5, 0.8), (0.3, 0.5, 0.0),
                                                   (1.0, 0.0, 0.8), (0.5, 0.5, 0.5)])
def test_a_new_groups_interval_holds_90_percent_of_its_points(within, group, interp):
    """Data drawn from the stated model: a new group's effect (sd ``group``) against the mean
    of four trained groups, the within-group error and the interpolation error (both in units
    of the spread), the noise-free truth scored. Known sd: every term is exact, coverage 0.90.
    The sd estimated from the four groups each time (n - 1 = 3 degrees of freedom): over many
    new groups the t interval holds at least 90 % and not much more."""
    rng = np.random.default_rng(0)
    n, noise, floor = 4, 0.3, np.full(1, 0.1)
    kfold, interior = _new_group_data(rng, n, within=within, group=group, interp=interp,
                                      noise=noise)
    q_w, kappa, b, info = new_group_scale(kfold, interior, floor=floor, level=0.9,
                                          noise_sd=noise, group_sd=group, n_groups=n)
    q = np.hypot(q_w, kappa)  # no gaps given: G = 1
    assert info["within_scale"][0] == pytest.approx(1.645 * within, rel=0.03)
    # kappa^2 is a quantile of differences: with no interpolation error, sampling noise leaves
    # a small positive square (0.014 here), so compare squares
    target = (1.645 * interp) ** 2
    assert info["interpolation_scale"][0] ** 2 == pytest.approx(target, abs=0.02 + 0.1 * target)
    w = rng.uniform(0.5, 2.0, (200_000, 1))
    err = (rng.normal(0.0, group * np.sqrt(1.25), w.shape)
           + rng.normal(0.0, within, w.shape) * w + rng.normal(0.0, interp, w.shape) * w)
    exact = np.hypot(q * w, 1.645 / 2.353 * b)  # the group term with z, for a known sd
    assert np.mean(np.abs(err) <= exact) == pytest.approx(0.90, abs=0.01)
    covered = []
    for _ in range(300):  # new groups, each with its own estimate of the sd
        effects = rng.normal(0.0, group, n)
        q_w, kappa, b, _ = new_group_scale(kfold, interior, floor=floor, level=0.9,
                                           noise_sd=noise, group_sd=effects.std(ddof=1),
                                           n_groups=n)
        q = np.hypot(q_w, kappa)
        w = rng.uniform(0.5, 2.0, (100, 1))
        err = (rng.normal(0.0, group) - effects.mean() + rng.normal(0.0, within, w.shape) * w
               + rng.normal(0.0, interp, w.shape) * w)
        covered.append(np.mean(np.abs(err) <= np.hypot(q * w, b)))
    # t on the estimated part and z on the known parts, in quadrature, is exact where either
    # dominates and conservative between (within ~ group: 96 %; Satterthwaite would be exact)
    assert 0.89 <= np.mean(covered) <= 0.97


def test_the_gap_geometry_is_zero_at_trained_labels_and_grows_between_and_beyond():
    trained = [35.0, 60.0, 120.0, 145.0]
    np.testing.assert_array_equal(gap_geometry(trained, trained), 0.0)
    assert gap_geometry(trained, [90.0])[0] == 900.0  # the middle of the 60-deg gap
    assert gap_geometry(trained, [47.5])[0] == 12.5**2
    assert gap_geometry(trained, [150.0])[0] == 5.0 * 30.0  # beyond: (150-145)(150-120)
    with pytest.raises(ValueError, match="at least 2 trained labels"):
        gap_geometry([1.0], [0.5])


def test_an_interpolation_error_growing_with_the_gap_is_covered_at_every_gap():
    """Interpolation error of sd ``c sqrt(G) w`` (w = s + s0): the interior folds see it at
    their wide gaps (G = 1500 deg^2, a held-out 60 deg between 35 and 120), new groups at
    narrower ones. Per unit of G the interval holds 90 % at every gap; without G it is
    calibrated at the folds' gap and over-covers the narrow ones."""
    rng = np.random.default_rng(1)
    m, c, floor = 20_000, 0.02, np.full(1, 0.1)
    w = rng.uniform(0.5, 2.0, (m, 1))
    kfold = HeldOut(rng.normal(0.0, 0.5, (m, 1)) * w, w - 0.1)
    g_fold = np.full(m, 1500.0)
    r = (rng.normal(0.0, 0.5, (m, 1)) + rng.normal(0.0, c, (m, 1)) * np.sqrt(g_fold)[:, None]) * w
    interior = HeldOut(r, w - 0.1, gap=g_fold)
    kw = dict(floor=floor, level=0.9, noise_sd=0.0, group_sd=0.0, n_groups=4)
    q_w, kappa, b, _ = new_group_scale(kfold, interior, **kw)
    _, k_flat, _, _ = new_group_scale(kfold, HeldOut(r, w - 0.1), **kw)
    assert kappa[0] == pytest.approx(1.645 * c, rel=0.06)
    for g in (100.0, 400.0, 900.0):
        err = (rng.normal(0.0, 0.5, (m, 1)) + rng.normal(0.0, c * np.sqrt(g), (m, 1))) * w
        assert np.mean(np.abs(err) <= np.sqrt(q_w**2 + kappa**2 * g) * w) == \
            pytest.approx(0.90, abs=0.01)
        assert np.mean(np.abs(err) <= np.hypot(q_w, k_flat) * w) > 0.93
    with pytest.raises(ValueError, match="gap geometry > 0"):
        new_group_scale(kfold, HeldOut(r, w - 0.1, gap=np.zeros(m)), **kw)


@pytest.mark.parametrize("module", ["esn.conformal", "esn.ensemble"])
def test_docstring_examples(module):
    """The walkthroughs of the calibration and the ensemble run as written."""
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(module), raise_on_error=False)
    assert result.attempted > 0 and result.failed == 0
