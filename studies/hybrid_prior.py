"""The hybrid model's FEA prior: the nominal curves shipped with the bench, those curves for
the material calibrated on the training recordings (:mod:`studies.calibration`), or the
calibrated dynamic FEA response fitted to them (:mod:`studies.dynamic_prior`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["calibrated_prior", "dynamic_prior", "nominal_prior", "recordings_of", "with_holds"]

Arrays = list[np.ndarray]


def nominal_prior():
    """The nominal FEA curves shipped with the bench (what it was made from), across angles."""
    from studies.schema import read_dataset
    from studies.shipped import bench_curves, bench_dataset_path

    path = bench_dataset_path()
    return bench_curves(read_dataset(path)[1], path)


def recordings_of(X: Arrays, Y: Arrays, T: Arrays):
    """Tidy recordings of sequences: inputs (T_i, 2) ``[pressure_mpa, theta_rad]`` (extra
    columns ignored), tips (T_i, 3) mm and step times (T_i,) s; a step's hold is the time to
    the next one (NaN for a sequence's last: unknown)."""
    import pandas as pd

    return pd.concat([pd.DataFrame({
        "sequence_id": i, "step": np.arange(len(x)), "time_s": t,
        "theta_deg": np.round(np.rad2deg(x[:, 1]), 6), "pressure_mpa": x[:, 0],
        "hold_s": np.append(np.diff(t), np.nan),
        "x_mm": y[:, 0], "y_mm": y[:, 1], "z_mm": y[:, 2]})
        for i, (x, y, t) in enumerate(zip(X, Y, T, strict=True))], ignore_index=True)


def with_holds(X: Arrays, T: Arrays) -> Arrays:
    """Inputs (T_i, 2) with every step's hold (s) as a third column, from the step times
    (T_i,) s (:func:`twin.dynamic.holds_of`: a sequence's last hold is the median of the
    others): the inputs of a hybrid with a dynamic prior."""
    from twin.dynamic import holds_of

    return [np.column_stack([x[:, :2], holds_of(t)]) for x, t in zip(X, T, strict=True)]


def calibrated_prior(X: Arrays, Y: Arrays, T: Arrays):
    """The nominal curves with the material's stiffness scale calibrated on the training
    recordings (:func:`studies.calibration.calibrate`, ``params=("scale",)``: no FEA solve,
    a tip offset per printed angle fitted beside it and left out of the curves).

    Inputs (T_i, 2) ``[pressure_mpa, theta_rad]``, tips (T_i, 3) mm and step times (T_i,) s
    of the training sequences; a step's hold is the time to the next one (a sequence's last
    step, whose hold is unknown, is not used). Returns the prior and the
    :class:`studies.calibration.Calibration`. The curves are :class:`fea.ResponseCurve` s on
    the nominal pressure nodes times the scale: the calibrated curve is the nominal one read at
    ``p / scale``, and PCHIP is unchanged by a scaling of its abscissa, so this is the same
    curve (to round-off) in a form a saved hybrid keeps.
    """
    from fea import TPU_95A, ResponseCurve
    from fea.surface import AngleInterpolatedCurves
    from studies.calibration import calibrate

    nominal = nominal_prior().curves
    cal = calibrate(recordings_of(X, Y, T), nominal, TPU_95A, ("scale",))
    curves = {t: ResponseCurve(t, c.pressures_mpa * cal.scale, c.tip_mm, c.cavity_volume_mm3)
              for t, c in nominal.items()}
    return AngleInterpolatedCurves(curves), cal


def dynamic_prior(X: Arrays, Y: Arrays, T: Arrays):
    """The calibrated dynamic FEA response (:func:`studies.dynamic_prior.fit_dynamic`: the
    calibrated scale, hysteresis, relaxation, rate-dependent settling and Mullins softening,
    shared by the angles, with a tip offset per printed angle) fitted to the training
    sequences (arguments as :func:`calibrated_prior`; a sequence's last step, whose hold is
    unknown, is not fitted) over the nominal curves shipped with the bench.

    Returns the response and the :class:`studies.dynamic_prior.DynamicCalibration`. The
    response's ``recording_offset_mm`` is the mean of the printed angles' offsets (the
    camera's zero error, with the prints' mean offset): subtract it from the tips a hybrid
    learns to have it predict in the frame the calibration found.
    """
    from studies.dynamic_prior import fit_dynamic

    cal = fit_dynamic(recordings_of(X, Y, T), nominal_prior())
    return cal.response, cal
