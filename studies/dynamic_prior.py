"""Fitting the calibrated dynamic FEA response (:mod:`twin.dynamic`) to recordings at the
printed angles: a few constants shared by every angle, by least squares.

The response (:class:`DynamicResponse`: the calibrated static FEA surface, Prandtl-Ishlinskii
play hysteresis, a power-law pressure warp, Mullins softening and a two-stage relaxation over
each hold) lives in :mod:`twin.dynamic` so that a running twin and a saved hybrid can use it;
it is re-exported here with :func:`fit_dynamic`, which finds its constants from the training
recordings (the printed angles only), and :class:`DynamicCalibration`, what the fit found.

**Honesty.** The virtual bench (:mod:`studies.bench`) makes its synthetic recordings with the
same forms, so on the bench the fit can be close to exact by construction: its figures measure
whether the constants are identifiable from four printed angles and carry across angles, not
whether the forms fit a real actuator (benchmarks/RESULTS.md).

>>> import numpy as np, pandas as pd
>>> from fea import ResponseCurve
>>> nodes = np.linspace(0.0, 0.6, 13)
>>> surface = AngleInterpolatedCurves({t: ResponseCurve(t, nodes, np.column_stack(
...     [140 - 4 * nodes**2, 0 * nodes, -30 * nodes - 20 * nodes**2]), 0 * nodes)
...     for t in (40.0, 80.0)})
>>> true = DynamicResponse(surface, DynamicParams(scale=1.2, hysteresis_mpa=0.03,
...                                               settle_tau_s=0.8, creep_fraction=0.05))
>>> rng = np.random.default_rng(0)
>>> frames = []
>>> for i in range(6):
...     p, hold = rng.uniform(0.1, 0.6, 15).round(2), rng.uniform(1, 8, 15)
...     tip = true.tip_sequence(40.0 if i % 2 else 80.0, p, None, hold_s=hold)
...     frames.append(pd.DataFrame({"sequence_id": i, "step": range(15), "time_s":
...         np.cumsum(hold) - hold, "hold_s": hold, "theta_deg": 40.0 if i % 2 else 80.0,
...         "pressure_mpa": p, "x_mm": tip[:, 0], "y_mm": tip[:, 1], "z_mm": tip[:, 2]}))
>>> cal = fit_dynamic(pd.concat(frames), surface, rate=False, mullins=False)
>>> round(cal.response.params.scale, 3), round(cal.response.params.hysteresis_mpa, 3)
(1.2, 0.03)
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.optimize import least_squares

from fea.surface import AngleInterpolatedCurves, CurveLike
from studies.calibration import CalibrationError, position_rmse
from twin.dynamic import DynamicParams, DynamicResponse, DynamicState, holds_of

__all__ = ["DynamicCalibration", "DynamicParams", "DynamicResponse", "DynamicState",
           "fit_dynamic", "holds_of", "recording_holds"]

logger = logging.getLogger(__name__)

_POSITION = ["x_mm", "y_mm", "z_mm"]
#: Robust loss scale of the fit, mm (tracking outliers count linearly above it).
_LOSS_SCALE_MM = 1.0


def recording_holds(recordings: pd.DataFrame) -> pd.DataFrame:
    """The recordings sorted by sequence and step, with ``hold_s`` (s) of every step: the
    column if present, else the time to the next step (NaN for a sequence's last: unknown)."""
    need = {"sequence_id", "step", "time_s", "theta_deg", "pressure_mpa", *_POSITION}
    missing = need - set(recordings.columns)
    if missing:
        raise CalibrationError(f"recordings: missing column(s) {sorted(missing)}; a dynamic "
                               f"calibration needs {sorted(need)} (the tidy schema)")
    rows = recordings.sort_values(["sequence_id", "step"]).reset_index(drop=True)
    if "hold_s" not in rows.columns:
        rows["hold_s"] = -rows.groupby("sequence_id")["time_s"].diff(-1)
    return rows


@dataclass
class DynamicCalibration:
    """A fitted dynamic response and how well it fits.

    Attributes
    ----------
    response
        The fitted :class:`DynamicResponse` (its ``recording_offset_mm`` the mean offset).
    offsets_mm
        Fitted tip offset (3,) mm per printed angle: the camera's zero error plus that
        print's own offset; their mean is the response's ``recording_offset_mm``.
    residual_mm
        RMSE of the fit at the printed angles, mm (``x, y, z, 3d``), every fitted sample.
    static_residual_mm
        The same for the static calibration it starts from (its scale and offsets, no
        dynamics), on the same samples.
    n_rows
        Samples fitted (steps with a known hold).
    n_evals
        Evaluations of the model the least squares took.
    wall_s
        Time of the fit, s.
    fitted
        Names of the fitted constants.
    """

    response: DynamicResponse
    offsets_mm: dict[float, list[float]]
    residual_mm: dict[str, float]
    static_residual_mm: dict[str, float]
    n_rows: int
    n_evals: int
    wall_s: float
    fitted: tuple[str, ...] = field(default=())

    def record(self) -> dict:
        """Plain data for a report or JSON."""
        return {"params": self.response.params.to_dict(),
                "recording_offset_mm": self.response.recording_offset_mm.tolist(),
                "offsets_mm": {f"{t:g}": v for t, v in self.offsets_mm.items()},
                "residual_mm": self.residual_mm, "static_residual_mm": self.static_residual_mm,
                "n_rows": self.n_rows, "n_evals": self.n_evals, "wall_s": self.wall_s,
                "fitted": list(self.fitted)}


#: The fitted constants: (name, start, lower, upper); ``scale`` starts at the static fit and
#: ``creep_tau_s`` ends at :func:`fit_dynamic`'s ``creep_tau_max_s``.
_FREE = (("exponent", 1.0, 0.5, 2.0), ("hysteresis_mpa", 0.02, 0.0, 0.2),
         ("settle_tau_s", 1.0, 0.02, 30.0), ("creep_fraction", 0.05, 0.0, 0.5),
         ("creep_tau_s", 20.0, 2.0, None))
_RATE = (("rate_gain", 0.5, 0.0, 20.0),)
_MULLINS = (("mullins_ratio", 1.1, 1.0, 2.0), ("mullins_cycles", 2.0, 0.2, 20.0))


def fit_dynamic(
    recordings: pd.DataFrame,
    curves: AngleInterpolatedCurves | Mapping[float, CurveLike],
    *,
    rate: bool = True,
    mullins: bool = True,
    n_play: int = 5,
    p_ref_mpa: float = 0.6,
    creep_tau_max_s: float = 300.0,
) -> DynamicCalibration:
    """Fit the dynamic response to recordings at the printed angles (least squares).

    The constants (:class:`DynamicParams`: scale, exponent, hysteresis, the two stages, and
    with ``rate`` the rate gain, with ``mullins`` the Mullins ratio and cycles) are shared by
    every angle; a tip offset per printed angle is fitted beside them. Every recorded sample
    whose hold is known counts (transients too: the dynamics are what is fitted), with a
    robust loss against tracking outliers. The scale starts from the static calibration
    (:func:`studies.calibration.calibrate`, settled samples), the rest from generic values.

    Parameters
    ----------
    recordings
        Tidy recordings at the printed angles (``sequence_id, step, time_s, theta_deg,
        pressure_mpa, x_mm, y_mm, z_mm``; ``hold_s`` if known, see :func:`recording_holds`),
        mm, MPa, s.
    curves
        The nominal FEA curves at (at least) the recorded angles, and at the angles the
        response will be asked about.
    rate, mullins
        Fit the rate-dependent settling, the Mullins softening.
    n_play, p_ref_mpa
        Fixed: play operators, reference pressure (MPa).
    creep_tau_max_s
        Longest creep time constant, s. A creep slower than the sequences never arrives
        within them and then acts as a displacement scale, which a static misfit can take
        (benchmarks/RESULTS.md); lower it to keep the slow stage a creep.

    Returns
    -------
    DynamicCalibration
    """
    from fea.presets import TPU_95A
    from studies.calibration import calibrate

    start = time.perf_counter()
    surface = curves if isinstance(curves, AngleInterpolatedCurves) else \
        AngleInterpolatedCurves(dict(curves))
    rows = recording_holds(recordings)
    static = calibrate(rows, surface, TPU_95A, ("scale",))
    free = _FREE + (_RATE if rate else ()) + (_MULLINS if mullins else ())
    names = ("scale",) + tuple(f[0] for f in free)
    thetas = sorted(float(t) for t in rows["theta_deg"].unique())
    groups = [g for _, g in rows.groupby("sequence_id", sort=True)]
    seq_thetas = np.array([float(g["theta_deg"].iloc[0]) for g in groups])
    which = np.searchsorted(thetas, seq_thetas)
    pressures = [g["pressure_mpa"].to_numpy(float) for g in groups]
    times = [g["time_s"].to_numpy(float) for g in groups]
    holds = [g["hold_s"].to_numpy(float) for g in groups]
    known = np.concatenate([np.isfinite(h) for h in holds])
    holds = [np.where(np.isfinite(h), h, np.nanmedian(h) if np.isfinite(h).any() else 1.0)
             for h in holds]
    recorded = np.concatenate([g[_POSITION].to_numpy(float) for g in groups])
    rows_of = np.repeat(which, [len(p) for p in pressures])
    base = DynamicParams(n_play=n_play, p_ref_mpa=p_ref_mpa)

    def residual_of(prm: DynamicParams, offsets: NDArray) -> NDArray:
        """Model minus recording (n_rows, 3) mm over the samples with a known hold."""
        tips = DynamicResponse(surface, prm).tip_sequences(seq_thetas, pressures, times, holds)
        return (np.concatenate(tips) + offsets[rows_of] - recorded)[known]

    def unpack(x: NDArray) -> tuple[DynamicParams, NDArray]:
        prm = dataclasses.replace(base, **{k: float(v) for k, v in zip(names, x, strict=False)})
        return prm, x[len(names):].reshape(-1, 3)

    static_offsets = np.array([static.offsets_mm[t] for t in thetas])
    x0 = np.r_[static.scale, [f[1] for f in free], static_offsets.ravel()]
    s_min = float(rows["pressure_mpa"].max()) / min(
        float(getattr(c, "p_max_mpa", np.inf)) for c in surface.curves.values())
    n_off = static_offsets.size
    lower = np.r_[max(s_min, 0.1), [f[2] for f in free], np.full(n_off, -np.inf)]
    upper = np.r_[10.0, [creep_tau_max_s if f[3] is None else f[3] for f in free],
                  np.full(n_off, np.inf)]
    sol = least_squares(lambda x: residual_of(*unpack(x)).ravel(),
                        np.clip(x0, lower + 1e-6, upper - 1e-6), bounds=(lower, upper),
                        loss="soft_l1", f_scale=_LOSS_SCALE_MM, x_scale="jac")
    prm, off = unpack(sol.x)
    camera = off.mean(axis=0)
    response = DynamicResponse(surface, prm, recording_offset_mm=camera)
    logger.info("dynamic calibration: %s; offset %s mm; %d evaluations", prm, camera.round(3),
                sol.nfev)
    settled = dataclasses.replace(base, scale=static.scale, settle_tau_s=1e-6)
    return DynamicCalibration(
        response=response, offsets_mm={t: off[i].tolist() for i, t in enumerate(thetas)},
        residual_mm=position_rmse(residual_of(prm, off)),
        static_residual_mm=position_rmse(residual_of(settled, static_offsets)),
        n_rows=int(known.sum()), n_evals=int(sol.nfev), wall_s=time.perf_counter() - start,
        fitted=names)
