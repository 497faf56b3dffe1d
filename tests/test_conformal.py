"""esn.conformal: the finite-sample quantile, the noise factor against a known error and
noise, the interior groups, the larger scale of two schemes, and the new-group interval (its
Student-t group term in closed form, its coverage on data drawn from its own model)."""

from __future__ import annotations

import numpy as np
import pytest

from esn.conformal import (
    HeldOut,
    combined_scale,
    conformal_quantile,
    group_half_width,
    interior_labels,
    new_group_scale,
    noise_factor,
    scheme_scale,
)


def test_conformal_quantile_is_the_finite_sample_rank():
    scores = np.arange(1.0, 11.0)[:, None]  # 10 scores: rank ceil(11 * 0.9) = 10
    assert conformal_quantile(scores, 0.9)[0] == 10.0
    assert conformal_quantile(scores, 0.5)[0] == 6.0


def test_interior_labels_leave_out_the_two_ends():
    assert interior_labels([35.0, 60.0, 120.0, 145.0, 60.0]) == [60.0, 120.0]
    assert interior_labels([1, 2]) == []


def test_the_noise_factor_turns_the_quantile_of_error_plus_noise_into_the_errors():
    """Error ~ N(0, 0.4), noise ~ N(0, 0.3) independent: the 90 % quantile of |error| is
    1.645 x 0.4 = 0.658, that of |error + noise| 1.645 x 0.5 = 0.822."""
    rng = np.random.default_rng(0)
    n = 200_000
    residual = rng.normal(0.0, 0.4, (n, 1)) + rng.normal(0.0, 0.3, (n, 1))
    held = HeldOut(residual, np.zeros((n, 1)))
    assert noise_factor(held, 0.3)[0] == pytest.approx(0.8, rel=0.01)
    q = scheme_scale(held, floor=np.ones(1), level=0.9, noise_sd=0.3)  # s + s0 = 1
    assert q[0] == pytest.approx(1.645 * 0.4, rel=0.02)
    assert scheme_scale(held, floor=np.ones(1), level=0.9, noise_sd=0.0)[0] == pytest.approx(
        1.645 * 0.5, rel=0.02)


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
    q, b, info = new_group_scale(kfold, interior, floor=floor, level=0.9, noise_sd=noise,
                                 group_sd=group, n_groups=n)
    # the noise factor is a first-order correction (esn.conformal.noise_factor): a few %
    # high where the noise is as large as the within-group error
    assert info["within_scale"][0] == pytest.approx(1.645 * within, rel=0.1)
    assert info["interpolation_scale"][0] == pytest.approx(1.645 * interp, abs=0.05 + 0.04 * interp)
    w = rng.uniform(0.5, 2.0, (200_000, 1))
    err = (rng.normal(0.0, group * np.sqrt(1.25), w.shape)
           + rng.normal(0.0, within, w.shape) * w + rng.normal(0.0, interp, w.shape) * w)
    exact = np.hypot(q * w, 1.645 / 2.353 * b)  # the group term with z, for a known sd
    assert np.mean(np.abs(err) <= exact) == pytest.approx(0.90, abs=0.01)
    covered = []
    for _ in range(300):  # new groups, each with its own estimate of the sd
        effects = rng.normal(0.0, group, n)
        q, b, _ = new_group_scale(kfold, interior, floor=floor, level=0.9, noise_sd=noise,
                                  group_sd=effects.std(ddof=1), n_groups=n)
        w = rng.uniform(0.5, 2.0, (100, 1))
        err = (rng.normal(0.0, group) - effects.mean() + rng.normal(0.0, within, w.shape) * w
               + rng.normal(0.0, interp, w.shape) * w)
        covered.append(np.mean(np.abs(err) <= np.hypot(q * w, b)))
    # t on the estimated part and z on the known parts, in quadrature, is exact where either
    # dominates and conservative between (within ~ group: 96 %; Satterthwaite would be exact)
    assert 0.89 <= np.mean(covered) <= 0.97


@pytest.mark.parametrize("module", ["esn.conformal", "esn.ensemble"])
def test_docstring_examples(module):
    """The walkthroughs of the calibration and the ensemble run as written."""
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(module), raise_on_error=False)
    assert result.attempted > 0 and result.failed == 0
