"""Self weight: the body force ``rho g`` and the equilibrium it sags the body into at rest.

Gravity is a dead load per unit reference volume, ``b = rho0 g d`` (N/m^3) along a unit
direction ``d`` (default ``-z``, the design frame's z normal to the strain-limiting layer).
`fea.solve` applies it in full before the first pressure level: `settle` finds the sagged rest
state at zero pressure (in halving steps of the body force if the full weight at once fails),
and the march of the pressure levels starts from there.

>>> [round(float(v), 3) for v in body_force_n_m3(1000.0)]
[0.0, 0.0, -9806.65]
"""

from __future__ import annotations

import logging
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fea.errors import FEAError
from fea.newton import Jacobian
from fea.problem import InvertedElementsError, TLModel
from fea.settings import SolverSettings

__all__ = ["STANDARD_GRAVITY_M_S2", "GravityError", "body_force_n_m3", "settle"]

log = logging.getLogger(__name__)

#: Standard gravity, m/s^2.
STANDARD_GRAVITY_M_S2 = 9.80665
#: Smallest fraction of the body force `settle` steps by before it gives up.
_MIN_FRACTION = 1.0 / 64


class GravityError(FEAError):
    """A density or gravity direction that is not usable; the message names it."""


def body_force_n_m3(density_kg_m3: float, direction: ArrayLike = (0.0, 0.0, -1.0),
                    g_m_s2: float = STANDARD_GRAVITY_M_S2) -> NDArray:
    """Weight per unit volume (N/m^3, shape (3,)) of a material of ``density_kg_m3``.

    Parameters
    ----------
    density_kg_m3 : float
        Mass density in the reference configuration (> 0).
    direction : array_like, shape (3,)
        Direction of gravity in the design frame (normalised here; default ``-z``).
    g_m_s2 : float
        Magnitude of the gravitational acceleration.
    """
    if not (math.isfinite(density_kg_m3) and density_kg_m3 > 0):
        raise GravityError(f"density must be a finite number > 0 kg/m^3, got {density_kg_m3!r}"
                           " (set density_kg_m3 in the material file)")
    d = np.asarray(direction, dtype=float).ravel()
    norm = float(np.linalg.norm(d)) if d.size == 3 and np.all(np.isfinite(d)) else 0.0
    if norm == 0.0:
        raise GravityError(f"gravity direction must be three finite numbers, not all zero, "
                           f"got {np.asarray(direction).tolist()}")
    if not (math.isfinite(g_m_s2) and g_m_s2 > 0):
        raise GravityError(f"g must be a finite number > 0 m/s^2, got {g_m_s2!r}")
    return density_kg_m3 * g_m_s2 * d / norm


def _full_newton(model: TLModel, x: NDArray, tol: float, settings: SolverSettings,
                 jac: Jacobian) -> NDArray | None:
    """Newton with full steps and a fresh tangent each iteration; None if it does not reach
    ``|R| <= tol`` in ``settings.max_newton`` iterations."""
    for _ in range(settings.max_newton + 1):
        try:
            r = model.residual(x)
            if np.linalg.norm(r * model.residual_scale) <= tol:
                return x
            jac.refresh(x)
        except InvertedElementsError:
            return None
        x = x - jac.solve(r)
        if not np.all(np.isfinite(x)):
            return None
    return None


def settle(model: TLModel, settings: SolverSettings) -> NDArray:
    """The free-DOF state (n_free,) in equilibrium under the model's body force at rest (zero
    pressure and prescribed displacements; the zero state if it has no body force).

    Newton with full steps from rest. A slender body bends under its weight and a first
    linear step leaves membrane forces of second order in the rotation, which can be far
    larger than the weight (a 20:1 cantilever sagging 7 % of its length: 2000 times), though
    the next steps converge quadratically; `fea.newton.newton`'s line search on ``|R|`` would
    reject that step, so this one takes it. If Newton fails, the body force is applied in
    fractions halved down to 1/64, each starting from the last converged one. Converged when
    ``|R| <= rtol`` times the whole weight's load. The model's body force is left in full.

    Raises
    ------
    RuntimeError
        If even 1/64 of the body force does not converge (the body cannot carry its weight).
    """
    x = model.zero_state()
    if model.body_force_n_m3 is None:
        return x
    model.set_body_force_scale(1.0)
    tol = settings.rtol * float(np.linalg.norm(model.residual(x) * model.residual_scale))
    jac = Jacobian(model, settings)
    done, step = 0.0, 1.0
    try:
        while done < 1.0:
            scale = min(1.0, done + step)
            model.set_body_force_scale(scale)
            found = _full_newton(model, x, tol, settings, jac)
            if found is not None:
                x, done = found, scale
                log.debug("self weight: %.3g of the body force", scale)
                continue
            step *= 0.5
            if step < _MIN_FRACTION:
                raise RuntimeError(f"self weight did not converge in {settings.max_newton} "
                                   f"Newton iterations even in steps of {2 * step:.3g} of the "
                                   f"body force, at {done:.3g} of it")
    finally:
        jac.release()
        model.set_body_force_scale(1.0)
    return x
