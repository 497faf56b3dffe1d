"""Inverse use of the response: the pressure (and the angle) that puts the tip at a target.

The actuator is quasi-static, so at one angle the settled tip traces a 1-D curve ``tip(p)``
over the valve's pressure range. The static inverse returns the point of that curve nearest
the target (a dense sample of the curve, then a bounded 1-D refinement around the best
sample), the distance still left and whether the target counts as *reachable* (distance below
``tolerance_mm``, default :data:`REACH_TOL_MM` = 0.5 mm) or only *approached*. Nothing is ever
extrapolated: a target beyond the curve's end gets the end point and its distance.

The response comes from the FEA curves (a :class:`twin.ResponseTableSimulator`, interpolated in
pressure and angle) or from a fitted forward model (:func:`model_tip_curve`: the model's tip
after holding each pressure for ``settle_steps`` steps from rest). The design inverse
(:func:`design_search`) searches angle and pressure together over the table's surface.

>>> import numpy as np
>>> from twin import ResponseTableSimulator
>>> p = np.linspace(0.0, 0.6, 7)
>>> tip = np.stack([np.stack([140 + 0 * p, 0 * p, -40 * p], axis=1)] * 2)  # straight down
>>> table = ResponseTableSimulator([60.0, 90.0], p, tip)
>>> answer = static_inverse(table, 60.0, [140.0, 1.0, -12.0])   # 1 mm beside the path
>>> round(answer.pressure_mpa, 6), round(answer.distance_mm, 6), answer.reachable
(0.3, 1.0, False)
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import PchipInterpolator
from scipy.optimize import minimize, minimize_scalar

from geometry.design import THETA_RANGE_DEG
from twin.errors import TwinError

__all__ = [
    "InverseInputError",
    "InverseResult",
    "REACH_TOL_MM",
    "THETA_RANGE_DEG",
    "VALVE_RANGE_MPA",
    "check_pressure_range",
    "check_target",
    "check_theta",
    "confirm_tip_mm",
    "design_search",
    "model_inverse",
    "model_tip_curve",
    "nearest_pressure",
    "static_inverse",
    "workspace",
]

log = logging.getLogger(__name__)

#: Pressures the valve can command, MPa.
VALVE_RANGE_MPA = (0.1, 0.6)
#: Physical span of pressures a search may use (rest to the valve's top), MPa.
PRESSURE_SPAN_MPA = (0.0, 0.6)
#: A target closer than this to the tip path is reachable, mm (the camera resolves ~0.3 mm).
REACH_TOL_MM = 0.5

_N_GRID = 601  # samples of the pressure range before the 1-D refinement
_THETA_STEP_DEG = 1.0  # grid of the design search before the 2-D refinement
_P_STEP_MPA = 0.005


class InverseInputError(TwinError):
    """A target, angle or pressure range an inverse cannot take; the message names it."""


@dataclass(frozen=True)
class InverseResult:
    """The answer of an inverse: where the tip gets nearest the target.

    Attributes
    ----------
    theta_deg : float
        Actuator angle, degrees (given, or found by :func:`design_search`).
    pressure_mpa : float
        Pressure whose settled tip is nearest the target, MPa.
    tip_mm : ndarray, shape (3,)
        That tip, mm.
    target_mm : ndarray, shape (3,)
        The target, mm.
    distance_mm : float
        ``|tip_mm - target_mm|``, mm.
    reachable : bool
        ``distance_mm <= tolerance_mm``; otherwise the target is only approached.
    tolerance_mm : float
        The reachability tolerance used, mm.
    at_limit : bool
        The answer sits on an end of the pressure (or angle) range: the target lies beyond it.
    """

    theta_deg: float
    pressure_mpa: float
    tip_mm: NDArray
    target_mm: NDArray
    distance_mm: float
    reachable: bool
    tolerance_mm: float
    at_limit: bool

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict (mm, MPa, degrees)."""
        return {
            "theta_deg": self.theta_deg,
            "pressure_mpa": self.pressure_mpa,
            "tip_mm": [float(v) for v in self.tip_mm],
            "target_mm": [float(v) for v in self.target_mm],
            "distance_mm": self.distance_mm,
            "reachable": self.reachable,
            "tolerance_mm": self.tolerance_mm,
            "at_limit": self.at_limit,
        }


def check_target(target_mm: ArrayLike, name: str = "target") -> NDArray:
    """The target as a finite (3,) array in mm, or :class:`InverseInputError`."""
    t = np.asarray(target_mm, dtype=float).ravel()
    if t.size != 3 or not np.all(np.isfinite(t)):
        got = np.asarray(target_mm).tolist()
        raise InverseInputError(f"{name} must be three finite numbers X,Y,Z in mm, got {got}")
    return t


def check_theta(theta_deg: float) -> float:
    """The angle in degrees, refused outside :data:`THETA_RANGE_DEG`."""
    lo, hi = THETA_RANGE_DEG
    if not (math.isfinite(theta_deg) and lo <= theta_deg <= hi):
        raise InverseInputError(f"theta must be in [{lo:g}, {hi:g}] deg, got {theta_deg!r}")
    return float(theta_deg)


def check_pressure_range(pressure_range_mpa: Sequence[float]) -> tuple[float, float]:
    """``(lo, hi)`` in MPa with ``0 <= lo < hi <= 0.6`` (the valve's top), or an error."""
    lo, hi = (float(v) for v in pressure_range_mpa)
    span_lo, span_hi = PRESSURE_SPAN_MPA
    if not (math.isfinite(lo) and math.isfinite(hi) and span_lo <= lo < hi <= span_hi):
        raise InverseInputError(
            f"pressure range must be LO:HI with {span_lo:g} <= LO < HI <= {span_hi:g} MPa, "
            f"got {lo!r}:{hi!r}")
    return lo, hi


def _result(theta: float, p: float, tip: NDArray, target: NDArray, tol: float,
            at_limit: bool) -> InverseResult:
    d = float(np.linalg.norm(tip - target))
    return InverseResult(float(theta), float(p), np.asarray(tip, float), target, d,
                         d <= tol, tol, at_limit)


def nearest_pressure(
    tip_of: Callable[[NDArray], NDArray],
    target_mm: NDArray,
    pressure_range_mpa: tuple[float, float],
) -> tuple[float, NDArray]:
    """The pressure in a range whose tip is nearest a target, and that tip.

    Parameters
    ----------
    tip_of : callable
        ``tip_of(p)`` with ``p`` (k,) MPa returns tips (k, 3) mm.
    target_mm : ndarray, shape (3,)
    pressure_range_mpa : (lo, hi)

    Returns
    -------
    (float, ndarray (3,))
        The global minimiser over a dense sample (601 pressures), refined by a bounded scalar
        search between the neighbouring samples (to 1e-7 MPa).
    """
    lo, hi = pressure_range_mpa
    grid = np.linspace(lo, hi, _N_GRID)
    dist2 = np.sum((tip_of(grid) - target_mm) ** 2, axis=1)
    i = int(np.argmin(dist2))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    found = minimize_scalar(lambda q: float(np.sum((tip_of(np.array([q]))[0] - target_mm) ** 2)),
                            bounds=(a, b), method="bounded", options={"xatol": 1e-7})
    p = float(found.x) if found.fun < dist2[i] else float(grid[i])
    return p, tip_of(np.array([p]))[0]


def static_inverse(
    table: Any,
    theta_deg: float,
    target_mm: ArrayLike,
    *,
    pressure_range_mpa: Sequence[float] = VALVE_RANGE_MPA,
    tolerance_mm: float = REACH_TOL_MM,
) -> InverseResult:
    """The pressure whose settled FEA tip at ``theta_deg`` is nearest ``target_mm``.

    Parameters
    ----------
    table : twin.ResponseTableSimulator
        FEA response curves over angle and pressure.
    theta_deg : float
        Actuator angle, degrees (inside the table's span).
    target_mm : array_like, shape (3,)
    pressure_range_mpa : (lo, hi)
        Pressures allowed, MPa (default the valve's 0.1-0.6).
    tolerance_mm : float
        Reachability tolerance, mm.
    """
    theta = check_theta(theta_deg)
    target = check_target(target_mm)
    lo, hi = check_pressure_range(pressure_range_mpa)
    p, tip = nearest_pressure(lambda q: table.tip_mm(q, theta), target, (lo, hi))
    at_limit = min(p - lo, hi - p) < 1e-6
    log.debug("static inverse theta=%g: p=%.5f MPa, %.3f mm left", theta, p,
              np.linalg.norm(tip - target))
    return _result(theta, p, tip, target, tolerance_mm, at_limit)


def model_tip_curve(model: Any, theta_deg: float, pressures_mpa: ArrayLike, *,
                    settle_steps: int = 30) -> NDArray:
    """Settled tips (k, 3) mm of a forward model holding each pressure (k,) MPa from rest.

    The model takes inputs ``[pressure_mpa, theta_rad]`` per step (the study's convention);
    each pressure is one constant sequence of ``settle_steps`` steps and the last output is
    kept. All pressures run as one batch.
    """
    p = np.atleast_1d(np.asarray(pressures_mpa, dtype=float))
    theta_rad = math.radians(theta_deg)
    seqs = [np.column_stack([np.full(settle_steps, q), np.full(settle_steps, theta_rad)])
            for q in p]
    return np.stack([y[-1] for y in model.predict(seqs)]).astype(float)


def model_inverse(
    model: Any,
    theta_deg: float,
    target_mm: ArrayLike,
    *,
    pressure_range_mpa: Sequence[float] = VALVE_RANGE_MPA,
    tolerance_mm: float = REACH_TOL_MM,
    settle_steps: int = 30,
    n_samples: int = 51,
) -> InverseResult:
    """:func:`static_inverse` through a fitted forward model instead of the FEA table.

    The model's settled curve (:func:`model_tip_curve`) is sampled at ``n_samples`` pressures
    over the range and interpolated in pressure (PCHIP) for the search.
    """
    theta = check_theta(theta_deg)
    target = check_target(target_mm)
    lo, hi = check_pressure_range(pressure_range_mpa)
    nodes = np.linspace(lo, hi, n_samples)
    curve = PchipInterpolator(nodes, model_tip_curve(model, theta, nodes,
                                                     settle_steps=settle_steps), axis=0)
    p, tip = nearest_pressure(curve, target, (lo, hi))
    return _result(theta, p, tip, target, tolerance_mm, min(p - lo, hi - p) < 1e-6)


def workspace(table: Any, thetas_deg: ArrayLike, pressures_mpa: ArrayLike) -> NDArray:
    """Tips (n_theta, n_p, 3) mm over a grid of angles (deg) and pressures (MPa)."""
    th, pp = np.meshgrid(np.asarray(thetas_deg, float), np.asarray(pressures_mpa, float),
                         indexing="ij")
    return table.tip_mm(pp.ravel(), th.ravel()).reshape(*th.shape, 3)


def design_search(
    table: Any,
    target_mm: ArrayLike,
    *,
    pressure_range_mpa: Sequence[float] = VALVE_RANGE_MPA,
    theta_range_deg: Sequence[float] = THETA_RANGE_DEG,
    tolerance_mm: float = REACH_TOL_MM,
) -> InverseResult:
    """The angle and pressure whose settled FEA tip is nearest ``target_mm``.

    The table's surface tip(theta, p) is sampled every 1 deg and 0.005 MPa; the best sample
    is refined by a bounded quasi-Newton search (L-BFGS-B) over both.

    Parameters
    ----------
    table : twin.ResponseTableSimulator
    target_mm : array_like, shape (3,)
    pressure_range_mpa, theta_range_deg : (lo, hi)
        Bounds of the search (MPa, degrees).
    tolerance_mm : float
        Reachability tolerance, mm.
    """
    target = check_target(target_mm)
    p_lo, p_hi = check_pressure_range(pressure_range_mpa)
    t_lo, t_hi = (check_theta(t) for t in theta_range_deg)
    if not t_lo < t_hi:
        raise InverseInputError(f"theta range must be LO < HI, got {t_lo:g}:{t_hi:g}")
    thetas = np.linspace(t_lo, t_hi, int(round((t_hi - t_lo) / _THETA_STEP_DEG)) + 1)
    pressures = np.linspace(p_lo, p_hi, int(round((p_hi - p_lo) / _P_STEP_MPA)) + 1)
    tips = workspace(table, thetas, pressures)
    j, i = np.unravel_index(np.argmin(np.sum((tips - target) ** 2, axis=2)), tips.shape[:2])
    scale = np.array([t_hi - t_lo, p_hi - p_lo])  # search in unit box coordinates

    def cost(z: NDArray) -> float:
        theta, p = np.array([t_lo, p_lo]) + z * scale
        return float(np.sum((table.tip_mm(p, theta)[0] - target) ** 2))

    z0 = (np.array([thetas[j], pressures[i]]) - [t_lo, p_lo]) / scale
    found = minimize(cost, z0, method="L-BFGS-B", bounds=[(0.0, 1.0)] * 2,
                     options={"ftol": 1e-14, "gtol": 1e-10})
    z = found.x if found.fun <= cost(z0) else z0
    theta, p = np.array([t_lo, p_lo]) + z * scale
    tip = table.tip_mm(p, theta)[0]
    at_limit = bool(np.any(np.minimum(z, 1.0 - z) < 1e-6))
    return _result(theta, p, tip, target, tolerance_mm, at_limit)


def confirm_tip_mm(theta_deg: float, pressure_mpa: float, *, design: Any = None,
                   material: Any = None, mesh: Any = None, solver: Any = None,
                   cache_dir: str | None = None) -> NDArray:
    """A fresh FEA tip (3,) mm of ``design`` at ``theta_deg`` ramped from rest to
    ``pressure_mpa``.

    One quasi-static solve up to the pressure (the default design, mesh and solver settings
    and the TPU 95A material unless given; ~25-40 s on the default mesh). ``design``: a
    :class:`geometry.SPADesign` whose angle is replaced by ``theta_deg``.
    """
    import dataclasses

    from fea import TPU_95A, SolverSettings
    from geometry import MeshSettings, SPADesign
    from twin.live import fea_tip_mm

    design = dataclasses.replace(design or SPADesign(), theta_deg=float(theta_deg))
    return fea_tip_mm(float(pressure_mpa), design=design, material=material or TPU_95A,
                      mesh_settings=mesh or MeshSettings(),
                      solver_settings=solver or SolverSettings(), cache_dir=cache_dir)
