"""Calibration of the FEA material to recordings at the printed angles (inverse FE).

The nominal FEA gives the bending trend of the printed actuators but not their travel. This
module identifies the material from the recordings: the Mooney-Rivlin constants, in a small
reparametrisation of the nominal fit, such that the FEA's settled tip positions match the
recorded settled ones (the last sample of every pressure step held long enough), by robust
least squares over the response-curve cache.

**Parameters** (``params``):

- ``"scale"``: every constant and the bulk modulus times ``s``. Equilibrium is linear in the
  energy's scale: with ``W -> s W`` the internal force is ``s`` times the nominal one while the
  follower-pressure load stays ``p`` times the same geometric term, so the residual is
  ``R(u; s W, p) = s R(u; W, p / s)`` and the solution under ``p`` is EXACTLY the nominal one
  under ``p / s`` (``tests/test_calibration.py`` proves it with the solver). A stiffness scale
  therefore costs no solve: the calibrated curve is the nominal curve read at ``p / s``
  (:class:`ScaledCurve`). A softer material (``s < 1``) would need the nominal curves above
  their ``p_max``; the fit keeps ``s >= max recorded p / p_max`` instead of extrapolating.
- ``"nonlinear"`` (with ``"scale"``): also ``r``, the ratio of the second-order constants
  ``c20, c11, c02`` to the nominal ones (the first-order ``c10, c01`` stay). It changes the
  curve's shape, so every ``r`` tried needs real solves at the printed angles, on the mesh and
  solver settings the given curves were made with (from their metadata), each cached by content
  hash (:func:`studies.curve_sweep.sweep_curves`); the ``r`` search evaluates a 3-point
  bracket in ``log r`` and its parabola's vertex. ``r`` is kept Drucker-stable
  (:class:`fea.MooneyRivlin` refuses unstable constants). The calibrated curves at the other
  angles are solved too (``final_thetas``), so :attr:`Calibration.curves` is FEA everywhere.

A per-angle tip offset (3 numbers per printed angle) is fitted beside the material by default
(``fit_offsets``): a print's tip at rest and the camera's frame are never exactly the nominal
ones, and a material constant should not be bent to absorb them.

The result's :attr:`Calibration.n_solves` is the cost in FEA solves (one solve = one response
curve at one angle); its :attr:`Calibration.curves` answers ``tip_at(theta, p)`` at every angle
of the given curves (35..145 deg for the shipped ones) for the calibrated material.

>>> import numpy as np
>>> class Quadratic:  # a toy "FEA curve": tip z = -10 p^2 mm, p in MPa
...     def __init__(self, theta_deg): self.theta_deg, self.p_max_mpa = theta_deg, 1.0
...     def tip_at(self, p): return np.outer(np.square(p), [0.0, 0.0, -10.0])
>>> curves = {t: Quadratic(t) for t in (40.0, 60.0, 80.0)}
>>> p = np.tile([0.2, 0.4, 0.6], 2)
>>> rec = pd.DataFrame({"theta_deg": np.repeat([40.0, 80.0], 3), "pressure_mpa": p,
...                     "x_mm": 0.0, "y_mm": 0.0, "z_mm": -10 * (p / 1.25) ** 2})
>>> from fea.presets import TPU_95A
>>> cal = calibrate(rec, curves, TPU_95A, fit_offsets=False)
>>> round(cal.scale, 6), cal.n_solves, round(cal.residual_mm["3d"], 9)
(1.25, 0, 0.0)
>>> round(float(cal.curves.tip_at(60.0, [0.5])[0, 2]), 6)  # -10 (0.5 / 1.25)^2
-1.6
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from fea.material import MooneyRivlin
from studies.curves import AngleInterpolatedCurves, CurveLike
from studies.errors import StudiesError

__all__ = ["CALIBRATION_PARAMS", "Calibration", "CalibrationError", "ScaledCurve", "calibrate",
           "RestZero", "calibrated_material", "position_rmse", "rest_zero_offset",
           "rest_zeroed", "settled_rows", "significant_rest_zero"]

logger = logging.getLogger(__name__)

#: The parameter sets :func:`calibrate` knows.
CALIBRATION_PARAMS = (("scale",), ("scale", "nonlinear"))
_POSITION = ("x_mm", "y_mm", "z_mm")
#: Robust loss scale of the fit, mm: residuals well above it (tracking outliers) count
#: linearly, not squared.
_LOSS_SCALE_MM = 1.0
_SCALE_MAX = 10.0
#: Bracket of the nonlinear ratio's search, in log r (its lower end raised to stability).
_RATIO_BRACKET = (0.5, 2.0)


class CalibrationError(StudiesError):
    """Recordings or curves a calibration cannot use (the message names what and the fix)."""


@dataclass(frozen=True)
class ScaledCurve:
    """A response curve of the material scaled by ``scale``: ``curve`` read at ``p / scale``.

    Attributes
    ----------
    curve
        The curve of the unscaled material (``tip_at``, ``theta_deg``; ``p_max_mpa`` if known).
    scale
        Factor on every Mooney-Rivlin constant and the bulk modulus (> 0).
    """

    curve: CurveLike
    scale: float

    @property
    def theta_deg(self) -> float:
        return float(self.curve.theta_deg)

    @property
    def p_max_mpa(self) -> float:
        """Highest pressure this curve answers, MPa (``scale`` times the curve's)."""
        return self.scale * float(getattr(self.curve, "p_max_mpa", np.inf))

    def tip_at(self, pressure_mpa: ArrayLike) -> NDArray:
        """Tip positions (k, 3) mm at pressures (k,) MPa.

        Raises
        ------
        CalibrationError
            If a pressure is above :attr:`p_max_mpa` (the nominal curve would be read above
            its top): solve the nominal curves to a higher ``p_max``.
        """
        p = np.atleast_1d(np.asarray(pressure_mpa, dtype=float))
        if p.size and p.max() > self.p_max_mpa * (1 + 1e-12):
            raise CalibrationError(
                f"the calibrated material (scale {self.scale:.4g}) at theta {self.theta_deg:g} "
                f"deg answers pressures up to {self.p_max_mpa:.4g} MPa, got {p.max():.4g}; "
                "solve the nominal curves to a higher p_max (`spatwin fea-dataset --pmax`)")
        return self.curve.tip_at(p / self.scale)


def calibrated_material(base: MooneyRivlin, scale: float = 1.0, ratio: float = 1.0
                        ) -> MooneyRivlin:
    """``base`` with every constant and the bulk modulus times ``scale``, and the
    second-order constants ``c20, c11, c02`` also times ``ratio``.

    Raises
    ------
    fea.errors.MaterialError
        If the result is not Drucker-stable (only ``ratio`` can make it so).
    """
    s, r = float(scale), float(ratio)
    return MooneyRivlin(s * base.c10_pa, s * base.c01_pa, s * r * base.c20_pa,
                        s * r * base.c11_pa, s * r * base.c02_pa, s * base.bulk_modulus_pa)


def settled_rows(recordings: pd.DataFrame, *, min_hold_s: float = 2.0) -> pd.DataFrame:
    """The settled samples: the last of every pressure step, of the steps held ``min_hold_s``.

    Parameters
    ----------
    recordings
        Tidy recordings: ``theta_deg, pressure_mpa, x_mm, y_mm, z_mm``; with ``sequence_id``
        and ``step`` the last sample of each step is taken (else every row is one step); with
        ``hold_s`` only steps held at least ``min_hold_s`` seconds count.
    min_hold_s
        Shortest hold whose end is taken as settled, s.

    Returns
    -------
    pandas.DataFrame
        ``theta_deg, pressure_mpa, x_mm, y_mm, z_mm`` of the settled samples.
    """
    need = {"theta_deg", "pressure_mpa", *_POSITION}
    missing = need - set(recordings.columns)
    if missing:
        raise CalibrationError(f"recordings: missing column(s) {sorted(missing)}; a calibration "
                               f"needs {sorted(need)} (the tidy schema)")
    rows = recordings
    if {"sequence_id", "step"} <= set(rows.columns):
        order = ["sequence_id", "step"] + (["time_s"] if "time_s" in rows.columns else [])
        rows = rows.sort_values(order).groupby(["sequence_id", "step"], sort=True).tail(1)
    if "hold_s" in rows.columns:
        rows = rows[rows["hold_s"] >= min_hold_s]
    rows = rows[rows["pressure_mpa"] > 0]
    if rows.empty:
        raise CalibrationError(f"recordings: no settled sample (a pressure step held >= "
                               f"{min_hold_s:g} s); lower min_hold_s (--min-hold)")
    return rows[["theta_deg", "pressure_mpa", *_POSITION]].reset_index(drop=True)


@dataclass
class Calibration:
    """A calibrated material and how well it fits.

    Attributes
    ----------
    material
        The calibrated Mooney-Rivlin material (Drucker-stable).
    scale
        Factor on every constant and the bulk modulus relative to the base material.
    ratio
        Factor on the second-order constants (1.0 unless ``"nonlinear"`` was fitted).
    params
        The fitted parameters, e.g. ``("scale",)``.
    residual_mm
        RMSE of the calibrated FEA against the settled recordings, mm: ``x``, ``y``, ``z``
        and ``3d`` (root mean squared distance).
    nominal_residual_mm
        The same for the base material (no offsets fitted), mm.
    offsets_mm
        Fitted tip offset (3,) mm per printed angle (zeros if not fitted).
    n_solves
        FEA solves it cost (response curves computed, not taken from the cache).
    n_rows
        Settled samples fitted.
    curves
        :class:`AngleInterpolatedCurves` of the calibrated material at every angle of the
        given curves (without the offsets, which belong to the printed actuators).
    history
        One entry per ratio tried: ``ratio``, ``scale``, ``cost`` (the robust objective).
    """

    material: MooneyRivlin
    scale: float
    ratio: float
    params: tuple[str, ...]
    residual_mm: dict[str, float]
    nominal_residual_mm: dict[str, float]
    offsets_mm: dict[float, list[float]]
    n_solves: int
    n_rows: int
    curves: AngleInterpolatedCurves = field(repr=False)
    history: list[dict[str, float]] = field(default_factory=list)

    def record(self, **meta: Any) -> dict[str, Any]:
        """The material-file record (:func:`fea.material_file.material_record`) with the
        calibration's metadata, plus ``meta`` (e.g. the data file's hash)."""
        from fea.material_file import material_record

        return {**material_record(self.material), "calibration": {
            "params": list(self.params), "scale": self.scale, "ratio": self.ratio,
            "residual_mm": self.residual_mm, "nominal_residual_mm": self.nominal_residual_mm,
            "offsets_mm": {f"{t:g}": v for t, v in self.offsets_mm.items()},
            "n_solves": self.n_solves, "n_rows": self.n_rows, "history": self.history,
            **meta}}


def position_rmse(residual: NDArray) -> dict[str, float]:
    """``x, y, z`` RMSE and the 3D root mean squared distance (mm) of residuals (n, 3)."""
    per_axis = np.sqrt(np.mean(residual**2, axis=0))
    return {"x": float(per_axis[0]), "y": float(per_axis[1]), "z": float(per_axis[2]),
            "3d": float(np.sqrt(np.mean(np.sum(residual**2, axis=1))))}


@dataclass(frozen=True)
class _Fit:
    scale: float
    offsets: NDArray  # (n_angles, 3) mm
    cost: float
    residual: NDArray  # (n_rows, 3) mm, without the robust loss


def _fit_scale(curves: Mapping[float, CurveLike], rows: pd.DataFrame, scale0: float,
               fit_offsets: bool) -> _Fit:
    """Robust least squares of ``log s`` (and per-angle offsets) on the settled rows."""
    thetas = sorted(curves)
    groups = [rows[rows["theta_deg"] == t] for t in thetas]
    pressures = [g["pressure_mpa"].to_numpy() for g in groups]
    recorded = [g[list(_POSITION)].to_numpy() for g in groups]
    tops = [float(getattr(curves[t], "p_max_mpa", np.inf)) for t in thetas]
    s_min = max(float(p.max()) / top for p, top in zip(pressures, tops, strict=True))
    lo, hi = np.log(max(s_min, 1.0 / _SCALE_MAX)), np.log(_SCALE_MAX)
    n_off = 3 * len(thetas) if fit_offsets else 0

    def residual(x: NDArray) -> NDArray:
        s = np.exp(x[0])
        off = x[1:].reshape(-1, 3) if n_off else np.zeros((len(thetas), 3))
        return np.concatenate([
            (curves[t].tip_at(p / s) + off[i] - r).ravel()
            for i, (t, p, r) in enumerate(zip(thetas, pressures, recorded, strict=True))])

    # the warm start, nudged off the lower bound (where the solver would not leave it)
    x0 = np.concatenate([[np.clip(np.log(scale0), lo + 1e-3, hi)], np.zeros(n_off)])
    bounds = (np.r_[lo, np.full(n_off, -np.inf)], np.r_[hi, np.full(n_off, np.inf)])
    sol = least_squares(residual, x0, bounds=bounds, loss="soft_l1", f_scale=_LOSS_SCALE_MM,
                        x_scale=np.r_[0.1, np.ones(n_off)])
    if np.isclose(sol.x[0], lo) and s_min > 1.0 / _SCALE_MAX:
        logger.warning("calibrated scale at its lower bound %.4g (the nominal curves end at "
                       "%.3g MPa); solve them to a higher p_max to let it go softer",
                       np.exp(lo), min(tops))
    offsets = sol.x[1:].reshape(-1, 3) if n_off else np.zeros((len(thetas), 3))
    return _Fit(float(np.exp(sol.x[0])), offsets, float(sol.cost),
                residual(sol.x).reshape(-1, 3))


def _curves_of(curves: AngleInterpolatedCurves | Mapping[float, CurveLike]
               ) -> dict[float, CurveLike]:
    known = curves.curves if hasattr(curves, "curves") else curves
    return {float(t): c for t, c in sorted(dict(known).items())}


def _printed_angles(rows: pd.DataFrame, known: Mapping[float, CurveLike]) -> list[float]:
    thetas = sorted(float(t) for t in rows["theta_deg"].unique())
    missing = [t for t in thetas if t not in known]
    if missing:
        raise CalibrationError(
            f"recordings at {', '.join(f'{t:g}' for t in missing)} deg have no FEA curve "
            f"(curves at {', '.join(f'{t:g}' for t in known)} deg); solve the curves at the "
            "printed angles")
    return thetas


def calibrate(
    recordings: pd.DataFrame,
    curves: AngleInterpolatedCurves | Mapping[float, CurveLike],
    base_material: MooneyRivlin,
    params: Sequence[str] = ("scale",),
    *,
    min_hold_s: float = 2.0,
    fit_offsets: bool = True,
    cache_dir=None,
    executor=None,
    final_thetas: Sequence[float] | None = None,
    progress: bool = False,
) -> Calibration:
    """Calibrate the material to recordings at the printed angles (see the module doc).

    Parameters
    ----------
    recordings
        Tidy recordings (:func:`settled_rows` picks the settled samples), mm and MPa.
    curves
        The base material's FEA response curves, at least at the recorded angles, keyed by
        angle (or an :class:`AngleInterpolatedCurves`), e.g. the shipped
        ``studies/data/bench_curves.parquet`` (:func:`studies.shipped.read_curves_table`).
    base_material
        The material those curves were solved with (the warm start: ``s = 1``, ``r = 1``).
    params
        ``("scale",)`` (no solve) or ``("scale", "nonlinear")`` (solves, see the module doc).
    min_hold_s
        Shortest hold whose end counts as settled, s.
    fit_offsets
        Fit a tip offset per printed angle beside the material.
    cache_dir, executor, progress
        For ``"nonlinear"``: the curve cache (default ``.cache/fea-curves``), an executor for
        the solves (None: this process) and a progress bar.
    final_thetas
        For ``"nonlinear"``: the angles the calibrated material is solved at for
        :attr:`Calibration.curves` (default every angle of ``curves``).

    Returns
    -------
    Calibration
    """
    params = tuple(params)
    if params not in CALIBRATION_PARAMS:
        raise CalibrationError(f"params must be one of "
                               f"{', '.join(','.join(p) for p in CALIBRATION_PARAMS)}, got "
                               f"{','.join(params)!r}")
    known = _curves_of(curves)
    rows = settled_rows(recordings, min_hold_s=min_hold_s)
    printed = _printed_angles(rows, known)
    base_curves = {t: known[t] for t in printed}
    nominal_residual = np.concatenate([
        known[t].tip_at(g["pressure_mpa"].to_numpy()) - g[list(_POSITION)].to_numpy()
        for t, g in rows.groupby("theta_deg", sort=True)])
    fit = _fit_scale(base_curves, rows, 1.0, fit_offsets)
    history = [{"ratio": 1.0, "scale": fit.scale, "cost": fit.cost}]
    ratio, n_solves, family = 1.0, 0, known
    if "nonlinear" in params:
        from studies.calibration_solves import fit_ratio

        ratio, fit, family, n_solves, history = fit_ratio(
            rows, known, base_material, fit, fit_offsets=fit_offsets, printed=printed,
            final_thetas=final_thetas, cache_dir=cache_dir, executor=executor,
            progress=progress)
    material = calibrated_material(base_material, fit.scale, ratio)
    return Calibration(
        material=material, scale=fit.scale, ratio=ratio, params=params,
        residual_mm=position_rmse(fit.residual),
        nominal_residual_mm=position_rmse(nominal_residual),
        offsets_mm={t: fit.offsets[i].tolist() for i, t in enumerate(printed)},
        n_solves=n_solves, n_rows=len(rows),
        curves=AngleInterpolatedCurves({t: ScaledCurve(c, fit.scale)
                                        for t, c in family.items()}),
        history=history)


def rest_zero_offset(recordings: pd.DataFrame,
                     curves: AngleInterpolatedCurves | Mapping[float, CurveLike], *,
                     min_hold_s: float = 2.0) -> NDArray:
    """The tracker's zero error (3,) mm, estimated as a lab zeroing it at the rest pose would.

    At every printed angle the settled recordings are fitted by the FEA curve of one common
    stiffness scale plus a tip offset of that angle (the fit of :func:`calibrate`, no solve):
    the offset is the recorded rest minus the FEA rest (the curve at 0 MPa), i.e. the
    tracker's zero error plus that print's own offset. The estimate is their mean over the
    printed angles. It ASSUMES that the prints' own offsets average to zero over the printed
    angles and that the FEA rest pose is the true one; what the scaled FEA cannot follow
    (dynamics, a warp of the curve's shape) leaks into it too. Subtract it from the
    recordings with :func:`rest_zeroed`.

    Parameters
    ----------
    recordings
        Tidy recordings at the printed angles (:func:`settled_rows` picks the settled
        samples), mm and MPa.
    curves
        The nominal FEA curves at (at least) the recorded angles, keyed by angle or an
        :class:`AngleInterpolatedCurves`.
    min_hold_s
        Shortest hold whose end counts as settled, s.

    Returns
    -------
    numpy.ndarray
        The offset (3,) mm in x, y, z (recorded minus true frame, at the rest pose).
    """
    offsets = _rest_offsets(recordings, curves, min_hold_s)
    offset = offsets.mean(axis=0)
    logger.info("rest-zero offset %s mm (mean of %d printed angles' offsets)",
                np.round(offset, 3), len(offsets))
    return offset


def _rest_offsets(recordings: pd.DataFrame,
                  curves: AngleInterpolatedCurves | Mapping[float, CurveLike],
                  min_hold_s: float) -> NDArray:
    """Per printed angle (sorted) the fitted tip offset (n_angles, 3) mm of
    :func:`rest_zero_offset`."""
    known = _curves_of(curves)
    rows = settled_rows(recordings, min_hold_s=min_hold_s)
    printed = _printed_angles(rows, known)
    return _fit_scale({t: known[t] for t in printed}, rows, 1.0, fit_offsets=True).offsets


@dataclass(frozen=True)
class RestZero:
    """A rest-zero offset tested against its own uncertainty (:func:`significant_rest_zero`).

    Attributes
    ----------
    offset_mm
        What to subtract (3,) mm: the estimate on the axes where it is significant, 0 on
        the others.
    estimate_mm, stderr_mm, t
        The estimate (3,) mm (:func:`rest_zero_offset`), its standard error (3,) mm (the
        spread of the per-angle offsets over sqrt(n)) and their ratio (3,).
    critical_t
        Student-t quantile the ``|t|`` had to exceed (two-sided, n - 1 degrees of freedom).
    """

    offset_mm: NDArray
    estimate_mm: NDArray
    stderr_mm: NDArray
    t: NDArray
    critical_t: float


def significant_rest_zero(recordings: pd.DataFrame,
                          curves: AngleInterpolatedCurves | Mapping[float, CurveLike], *,
                          level: float = 0.95, min_hold_s: float = 2.0) -> RestZero:
    """:func:`rest_zero_offset`, kept only on the axes where it is significant.

    The estimate is the mean of the n printed angles' offsets; each holds the tracker's zero
    error (common to every angle) plus that print's own offset and what the scaled FEA misses
    at that angle (which differ from angle to angle). Their spread is what the estimate does
    not know, so its standard error is ``sd / sqrt(n)`` (sd over the angles, n - 1 degrees of
    freedom), and an axis is zeroed only when ``|mean| / (sd / sqrt(n))`` exceeds the
    Student-t quantile ``t(1 - (1 - level) / 2, n - 1)``: a one-sample t-test of "the offset
    common to every print is 0". A camera bias shows as a shift shared by all angles (hard
    bench: x and z, t = 6.7 and -7.6 against 3.18 for four angles at 0.95); a mean of
    offsets that scatter about 0 from angle to angle is FEA misfit and print variation,
    which zeroing would only move into every recording (default bench: t = -2.0 / 0.1 / 0.6,
    nothing zeroed; benchmarks/RESULTS.md).

    Parameters
    ----------
    recordings, curves, min_hold_s
        As for :func:`rest_zero_offset`; recordings at >= 2 printed angles.
    level
        Confidence of the test, in (0, 1).

    Returns
    -------
    RestZero
    """
    from scipy.stats import t as student_t

    if not 0.0 < level < 1.0:
        raise CalibrationError(f"rest-zero level must be in (0, 1), got {level!r}")
    offsets = _rest_offsets(recordings, curves, min_hold_s)
    n = len(offsets)
    if n < 2:
        raise CalibrationError("testing a rest-zero offset needs recordings at >= 2 printed "
                               f"angles (its spread over them), got {n}; use "
                               "rest_zero_offset without the test")
    mean = offsets.mean(axis=0)
    stderr = offsets.std(axis=0, ddof=1) / np.sqrt(n)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(stderr > 0, mean / stderr, np.inf * np.sign(mean))
    critical = float(student_t.ppf(0.5 + level / 2.0, n - 1))
    offset = np.where(np.abs(t) > critical, mean, 0.0)
    logger.info("rest-zero estimate %s mm, t %s (critical %.2f): subtracting %s mm",
                np.round(mean, 3), np.round(t, 2), critical, np.round(offset, 3))
    return RestZero(offset, mean, stderr, t, critical)


def rest_zeroed(recordings: pd.DataFrame, offset_mm: ArrayLike) -> pd.DataFrame:
    """A copy of ``recordings`` with ``offset_mm`` (3,) mm subtracted from ``x_mm, y_mm,
    z_mm`` (e.g. :func:`rest_zero_offset`'s estimate; other columns, the truth among them,
    are kept)."""
    out = recordings.copy()
    out[list(_POSITION)] = out[list(_POSITION)].to_numpy(dtype=float) - np.asarray(
        offset_mm, dtype=float)
    return out
