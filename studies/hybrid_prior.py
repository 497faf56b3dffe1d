"""The hybrid model's FEA prior: the nominal curves shipped with the bench, or those curves for
the material calibrated on the training recordings (:mod:`studies.calibration`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["calibrated_prior", "nominal_prior"]

Arrays = list[np.ndarray]


def nominal_prior():
    """The nominal FEA curves shipped with the bench (what it was made from), across angles."""
    from studies.schema import read_dataset
    from studies.shipped import bench_curves, bench_dataset_path

    path = bench_dataset_path()
    return bench_curves(read_dataset(path)[1], path)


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
    import pandas as pd

    from fea import TPU_95A, ResponseCurve
    from fea.surface import AngleInterpolatedCurves
    from studies.calibration import calibrate

    rec = pd.concat([pd.DataFrame({
        "sequence_id": i, "step": np.arange(len(x)),
        "theta_deg": np.round(np.rad2deg(x[:, 1]), 6), "pressure_mpa": x[:, 0],
        "hold_s": np.append(np.diff(t), np.nan),
        "x_mm": y[:, 0], "y_mm": y[:, 1], "z_mm": y[:, 2]})
        for i, (x, y, t) in enumerate(zip(X, Y, T, strict=True))], ignore_index=True)
    nominal = nominal_prior().curves
    cal = calibrate(rec, nominal, TPU_95A, ("scale",))
    curves = {t: ResponseCurve(t, c.pressures_mpa * cal.scale, c.tip_mm, c.cavity_volume_mm3)
              for t, c in nominal.items()}
    return AngleInterpolatedCurves(curves), cal
