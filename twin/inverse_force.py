"""Force inverse: the pressure at which the held tip pushes with a target force.

The blocked-force FEA (`fea.blocked`) gives the force the held tip face exerts on its holder
along a pressure ramp, ``F(p)``. The force inverse returns the pressure in the valve's range
whose blocked force is nearest the target: a magnitude (N; matched to ``|F(p)|``) or a vector
``(Fx, Fy, Fz)`` (N; matched to ``F(p)``), through :func:`twin.inverse.nearest_pressure` on the
curve's monotone interpolation, never extrapolated. The answer says how far from the target
it is, whether that is within ``tolerance_n`` (default :data:`FORCE_TOL_N`, 0.05 N) and
whether it sits at an end of the range (the target lies beyond it).

>>> import numpy as np
>>> from fea.blocked import BlockedForce
>>> p = np.linspace(0.0, 0.6, 7)
>>> curve = BlockedForce(90.0, p, np.outer(p, [0.0, 0.0, -100.0]), np.zeros((7, 3)),
...                      np.zeros((7, 3)))
>>> answer = force_inverse(curve, 25.0)        # 25 N of push: 100 N/MPa
>>> round(answer.pressure_mpa, 6), round(answer.error_n, 6), answer.reachable
(0.25, 0.0, True)
>>> force_inverse(curve, 80.0).at_limit        # beyond 0.6 MPa: the top, and how far off
True
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import PchipInterpolator

from twin.inverse import (
    VALVE_RANGE_MPA,
    InverseInputError,
    check_pressure_range,
    nearest_pressure,
)

__all__ = ["FORCE_TOL_N", "ForceInverseResult", "check_force", "confirm_force_n",
           "force_inverse"]

log = logging.getLogger(__name__)

#: A target force closer than this is reached, N (a small load cell's resolution).
FORCE_TOL_N = 0.05


@dataclass(frozen=True)
class ForceInverseResult:
    """The answer of a force inverse.

    Attributes
    ----------
    theta_deg : float
        The actuator's angle, degrees (the curve's).
    pressure_mpa : float
        Pressure whose blocked force is nearest the target, MPa.
    force_n : ndarray, shape (3,)
        The blocked force there, N.
    target_n : ndarray, shape (1,) or (3,)
        The target: a magnitude or a vector, N.
    error_n : float
        Distance of the force (its magnitude, for a magnitude target) from the target, N.
    reachable : bool
        ``error_n <= tolerance_n``.
    tolerance_n : float
    at_limit : bool
        The answer is at an end of the pressure range: the target lies beyond it.
    hold : str
        The tip components the curve's holder held.
    """

    theta_deg: float
    pressure_mpa: float
    force_n: NDArray
    target_n: NDArray
    error_n: float
    reachable: bool
    tolerance_n: float
    at_limit: bool
    hold: str

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict (N, MPa, degrees)."""
        return {
            "theta_deg": self.theta_deg,
            "pressure_mpa": self.pressure_mpa,
            "force_n": [float(v) for v in self.force_n],
            "force_magnitude_n": float(np.linalg.norm(self.force_n)),
            "target_n": [float(v) for v in self.target_n],
            "error_n": self.error_n,
            "reachable": self.reachable,
            "tolerance_n": self.tolerance_n,
            "at_limit": self.at_limit,
            "hold": self.hold,
        }


def check_force(target_n: ArrayLike, name: str = "force") -> NDArray:
    """A target force: one finite magnitude > 0 or three finite components (N), as an array
    of shape (1,) or (3,); :class:`twin.inverse.InverseInputError` otherwise."""
    t = np.atleast_1d(np.asarray(target_n, dtype=float)).ravel()
    if t.size not in (1, 3) or not np.all(np.isfinite(t)) or (t.size == 1 and t[0] <= 0):
        got = np.asarray(target_n).tolist()
        raise InverseInputError(f"{name} must be a magnitude > 0 N or three finite numbers "
                                f"FX,FY,FZ in N, got {got}")
    return t


def force_inverse(
    curve: Any,
    target_n: ArrayLike,
    *,
    pressure_range_mpa: Sequence[float] = VALVE_RANGE_MPA,
    tolerance_n: float = FORCE_TOL_N,
) -> ForceInverseResult:
    """The pressure whose blocked tip force is nearest ``target_n``.

    Parameters
    ----------
    curve : fea.blocked.BlockedForce
        Blocked force along a ramp reaching at least the range's top.
    target_n : float or array_like, shape (3,)
        Magnitude (> 0) or vector of the target force, N.
    pressure_range_mpa : (lo, hi)
        Pressures allowed, MPa (default the valve's 0.1-0.6).
    tolerance_n : float
        A target within this is reached, N.

    Raises
    ------
    InverseInputError
        For a bad target or range, or a curve that stops below the range's top.
    """
    target = check_force(target_n)
    lo, hi = check_pressure_range(pressure_range_mpa)
    if curve.p_max_mpa < hi * (1 - 1e-12):
        raise InverseInputError(
            f"the blocked-force curve reaches {curve.p_max_mpa:g} MPa only, below the range's "
            f"top {hi:g} MPa: compute it to {hi:g} (spatwin fea --blocked --pmax {hi:g}) or "
            f"lower --pressure-range")
    force = PchipInterpolator(curve.pressures_mpa, curve.force_n, axis=0)
    if target.size == 1:
        def value(q):
            return np.linalg.norm(force(q), axis=1)[:, None]
    else:
        value = force
    p, hit = nearest_pressure(value, target, (lo, hi))
    error = float(np.linalg.norm(hit - target))
    log.debug("force inverse theta=%g: p=%.5f MPa, %.4g N off", curve.theta_deg, p, error)
    return ForceInverseResult(float(curve.theta_deg), p, force(np.array([p]))[0], target, error,
                              error <= tolerance_n, float(tolerance_n),
                              min(p - lo, hi - p) < 1e-6, str(curve.meta.get("hold", "xyz")))


def confirm_force_n(curve: Any, pressure_mpa: float) -> NDArray:
    """A fresh blocked-force FEA solve (3,) N from rest to ``pressure_mpa``, with the curve's
    design, material, mesh, solver settings, holding and body force (its metadata); ~1-2 min
    on the default mesh."""
    from fea import MooneyRivlin, SolverSettings
    from fea.blocked import blocked_force
    from geometry import MeshSettings, SPADesign, mesh_design

    meta = curve.meta
    if not all(meta.get(k) for k in ("design", "material", "mesh", "solver")):
        raise InverseInputError("the blocked-force curve does not say its design, material, "
                                "mesh and solver (metadata): it cannot be confirmed")
    material = MooneyRivlin.from_dict(meta["material"])
    spa = mesh_design(SPADesign(**meta["design"]), MeshSettings(**meta["mesh"]))
    fresh = blocked_force(spa, material, [pressure_mpa * 1e6],
                          SolverSettings(**meta["solver"]), hold=meta.get("hold", "xyz"),
                          hold_at_mm=meta.get("hold_at_mm", 0.0),
                          body_force_n_m3=meta.get("body_force_n_m3"))
    return fresh.force_n[-1]
