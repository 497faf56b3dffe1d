"""esn.conformal: the finite-sample quantile, the noise factor against a known error and
noise, the interior groups, and the larger scale of two schemes."""

from __future__ import annotations

import numpy as np
import pytest

from esn.conformal import (
    HeldOut,
    combined_scale,
    conformal_quantile,
    interior_labels,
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


@pytest.mark.parametrize("module", ["esn.conformal", "esn.ensemble"])
def test_docstring_examples(module):
    """The walkthroughs of the calibration and the ensemble run as written."""
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(module), raise_on_error=False)
    assert result.attempted > 0 and result.failed == 0
