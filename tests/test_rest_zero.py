"""studies.calibration.significant_rest_zero: a tracker zero error shared by every printed
angle is subtracted, a mean of offsets that scatter from angle to angle is not; on the shipped
benches (synthetic) the default profile is left as it is and the hard one zeroed in x and z."""

from __future__ import annotations

import numpy as np
import pytest
from _settled import settled_recordings

from studies.calibration import (
    CalibrationError,
    rest_zero_offset,
    significant_rest_zero,
)
from studies.schema import read_dataset
from studies.shipped import bench_curves, bench_dataset_path, read_curves_table, shipped_curves_path


@pytest.fixture(scope="module")
def nominal():
    return read_curves_table(shipped_curves_path())


def test_a_shift_common_to_every_angle_is_zeroed_a_scatter_about_zero_is_not(nominal):
    """x: 0.8 mm on every print (+-0.05); y: +-0.4 mm from print to print, mean 0.05; z: one
    print 0.6 mm off, the others 0 (mean 0.15, t = 1.0)."""
    offsets = np.array([[0.85, 0.45, 0.0], [0.75, -0.35, 0.6], [0.8, 0.4, 0.0],
                        [0.8, -0.3, 0.0]])
    rz = significant_rest_zero(settled_recordings(nominal, 1.2, offsets), nominal)
    np.testing.assert_allclose(rz.estimate_mm, offsets.mean(axis=0), atol=1e-6)
    np.testing.assert_allclose(rz.stderr_mm, offsets.std(axis=0, ddof=1) / 2, atol=1e-6)
    assert rz.critical_t == pytest.approx(3.182, abs=1e-3)  # t(0.975, 3)
    np.testing.assert_allclose(rz.offset_mm, [0.8, 0.0, 0.0], atol=1e-6)
    assert abs(rz.t[2]) == pytest.approx(1.0, abs=1e-4)


def test_a_stricter_level_keeps_less(nominal):
    offsets = np.array([[0.5, 0, 0], [0.1, 0, 0], [0.3, 0, 0], [0.2, 0, 0]])  # t = 3.7
    seen = settled_recordings(nominal, 1.2, offsets)
    assert significant_rest_zero(seen, nominal).offset_mm[0] == pytest.approx(0.275, abs=1e-6)
    assert significant_rest_zero(seen, nominal, level=0.99).offset_mm[0] == 0.0


def test_on_the_shipped_benches_default_is_left_alone_and_hard_zeroed_in_x_and_z():
    for profile, kept in (("default", [False, False, False]), ("hard", [True, False, True])):
        path = bench_dataset_path(profile)
        df, meta = read_dataset(path)
        train = df[df["split"] == "train"]
        curves = bench_curves(meta, path)
        rz = significant_rest_zero(train, curves)
        assert (rz.offset_mm != 0).tolist() == kept, profile
        np.testing.assert_allclose(rz.estimate_mm, rest_zero_offset(train, curves))
        np.testing.assert_array_equal(rz.offset_mm[kept], rz.estimate_mm[kept])


def test_bad_level_and_a_single_printed_angle_are_refused(nominal):
    seen = settled_recordings(nominal, 1.2, np.zeros((4, 3)))
    with pytest.raises(CalibrationError, match=r"level must be in \(0, 1\)"):
        significant_rest_zero(seen, nominal, level=1.5)
    with pytest.raises(CalibrationError, match="needs recordings at >= 2 printed angles"):
        significant_rest_zero(seen[seen["theta_deg"] == 35.0], nominal)
