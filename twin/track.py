"""Trajectory inverse: a pressure sequence that makes the tip follow a target path.

A target path is one tip position per command step, ``target_mm[k]`` (T, 3): where the tip
should be at the end of step k's hold (where a camera records it). Two ways to the commands
``p[k]``, both inside the valve's range and an optional slew limit ``|p[k] - p[k-1]| <= slew``:

- **Model-based inversion** (:func:`receding_horizon`): a forward model (inputs
  ``[pressure_mpa, theta_rad]``, outputs the tip in mm, e.g. the study's ESN) is stepped from
  rest. At each step the pressures of the next ``horizon`` steps are chosen to minimise
  ``sum_j |tip(k + j) - target(k + j)|^2`` through the model: started from the better of the
  best constant pressure on a grid and the previous plan shifted by one step, refined by a
  bounded quasi-Newton search (L-BFGS-B, box bounds from the valve and the slew limit); the
  first pressure is applied, the model advances one step and the horizon recedes.
- **Inverse ESN** (:class:`InverseESN`): an ESN fitted the other way round, from the recorded
  tip (and the angle) to the commanded pressure, as the electrostrictive-actuator study did.
  Its inputs are standardised with the training data's mean and spread.

>>> import numpy as np
>>> class Lag:                       # tip = 40 mm/MPa * pressure, first order lag 0.5
...     def initial_state(self): return np.zeros(3)
...     def step(self, s, u):
...         y = 0.5 * s + 0.5 * np.array([0.0, 0.0, -40.0 * u[0]]); return y, y
>>> target = np.array([[0.0, 0.0, -10.0]] * 8)
>>> out = receding_horizon(Lag(), 60.0, target, horizon=1)
>>> out.pressures_mpa[:2].round(4).tolist(), round(float(out.predicted_mm[-1, 2]), 4)
([0.5, 0.25], -10.0)
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Self

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize

from twin.inverse import VALVE_RANGE_MPA, InverseInputError, check_pressure_range, check_theta

__all__ = ["InverseESN", "TrackResult", "limit_pressures", "receding_horizon", "tracking_rmse_mm"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrackResult:
    """Commands for a target path and the forward model's tip along them.

    Attributes
    ----------
    pressures_mpa : ndarray, shape (T,)
        Commanded pressures, MPa.
    predicted_mm : ndarray, shape (T, 3)
        The forward model's tip at the end of each step, mm.
    """

    pressures_mpa: NDArray
    predicted_mm: NDArray


def check_path(target_mm: ArrayLike, name: str = "target path") -> NDArray:
    """A target path as a finite (T, 3) array in mm with T >= 1, or InverseInputError."""
    path = np.asarray(target_mm, dtype=float)
    if path.ndim != 2 or path.shape[1] != 3 or len(path) == 0:
        raise InverseInputError(f"{name} must have shape (T, 3) (x, y, z in mm), got "
                                f"{path.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(path), axis=1))
    if bad.size:
        raise InverseInputError(f"{name} has a non-finite position at row {int(bad[0])}")
    return path


def _check_slew(slew_mpa: float | None) -> float:
    if slew_mpa is None:
        return math.inf
    if not (math.isfinite(slew_mpa) and slew_mpa > 0):
        raise InverseInputError(f"slew limit must be > 0 MPa per step, got {slew_mpa!r}")
    return float(slew_mpa)


def limit_pressures(pressures_mpa: ArrayLike, *, pressure_range_mpa: Sequence[float]
                    = VALVE_RANGE_MPA, slew_mpa: float | None = None) -> NDArray:
    """Pressures (T,) clipped to the range and, step by step, to the slew limit (MPa/step)."""
    lo, hi = check_pressure_range(pressure_range_mpa)
    slew = _check_slew(slew_mpa)
    out = np.clip(np.asarray(pressures_mpa, dtype=float), lo, hi)
    for k in range(1, out.size):
        out[k] = np.clip(out[k], out[k - 1] - slew, out[k - 1] + slew)
    return out


def receding_horizon(
    model: Any,
    theta_deg: float,
    target_mm: ArrayLike,
    *,
    horizon: int = 2,
    pressure_range_mpa: Sequence[float] = VALVE_RANGE_MPA,
    slew_mpa: float | None = None,
    n_candidates: int = 21,
) -> TrackResult:
    """Commands for a target path by optimisation through a forward model.

    Parameters
    ----------
    model
        Forward model with ``initial_state()`` and ``step(state, u) -> (state, tip_mm (3,))``
        that leaves ``state`` untouched (``esn.ESN``, ``esn.PerAxisESN``); ``u`` is
        ``[pressure_mpa, theta_rad]``.
    theta_deg : float
        Actuator angle, degrees.
    target_mm : array_like, shape (T, 3)
        Tip wanted at the end of each step, mm.
    horizon : int
        Steps planned ahead, >= 1 (1: the one-step inverse through the model).
    pressure_range_mpa : (lo, hi)
        Valve limits, MPa.
    slew_mpa : float, optional
        Largest change between consecutive commands, MPa per step (the first command is free).
    n_candidates : int
        Grid over the feasible first pressures (held over the horizon) that seeds the plan,
        >= 3.

    Returns
    -------
    TrackResult
    """
    theta_rad = math.radians(check_theta(theta_deg))
    path = check_path(target_mm)
    lo, hi = check_pressure_range(pressure_range_mpa)
    slew = _check_slew(slew_mpa)
    if not (isinstance(horizon, int) and horizon >= 1 and n_candidates >= 3):
        raise InverseInputError(f"horizon must be an integer >= 1 and n_candidates >= 3, got "
                                f"{horizon!r}, {n_candidates!r}")
    n = len(path)
    state = model.initial_state()
    pressures, predicted = np.empty(n), np.empty((n, 3))
    plan: NDArray | None = None
    for k in range(n):
        goals = path[np.minimum(np.arange(k, k + horizon), n - 1)]

        def cost(q: NDArray, state=state, goals=goals) -> float:
            s, total = state, 0.0
            for p, goal in zip(np.broadcast_to(q, len(goals)), goals, strict=True):
                s, y = model.step(s, np.array([p, theta_rad]))
                total += float(np.sum((y - goal) ** 2))
            return total

        prev = None if k == 0 else pressures[k - 1]
        bounds = [(lo, hi) if prev is None else
                  (max(lo, prev - (j + 1) * slew), min(hi, prev + (j + 1) * slew))
                  for j in range(horizon)]
        grid = np.linspace(*bounds[0], n_candidates)
        start = np.full(horizon, grid[int(np.argmin([cost(p) for p in grid]))])
        if plan is not None:
            shifted = np.clip(np.append(plan[1:], plan[-1]), *np.array(bounds).T)
            start = min(start, shifted, key=cost)
        plan = minimize(cost, start, method="L-BFGS-B", bounds=bounds).x
        state, y = model.step(state, np.array([plan[0], theta_rad]))
        pressures[k], predicted[k] = plan[0], y
    log.debug("receding horizon: %d steps, horizon %d", n, horizon)
    return TrackResult(pressures, predicted)


def tracking_rmse_mm(tip_mm: ArrayLike, target_mm: ArrayLike) -> float:
    """Root mean square of the 3-D distance between two paths (T, 3), mm."""
    d = np.asarray(tip_mm, float) - np.asarray(target_mm, float)
    return float(np.sqrt(np.mean(np.sum(d**2, axis=1))))


class InverseESN:
    """An ESN from the tip (and angle) to the commanded pressure.

    Parameters
    ----------
    n_reservoir, spectral_radius, sparsity, leak_rate, ridge, seed
        Of the :class:`esn.ESN` (readout with an intercept, ``1_u_x``).
    pressure_range_mpa : (lo, hi)
        Valve limits the predictions are clipped to, MPa.

    Attributes
    ----------
    esn_ : esn.ESN
        The fitted network, inputs the standardised ``[x_mm, y_mm, z_mm, theta_rad]``.
    mean_, scale_ : ndarray, shape (4,)
        Standardisation of the inputs (training mean and standard deviation).
    """

    def __init__(self, *, n_reservoir: int = 300, spectral_radius: float = 0.9,
                 sparsity: float = 0.97, leak_rate: float = 1.0, ridge: float = 1e-2,
                 seed: int = 42, pressure_range_mpa: Sequence[float] = VALVE_RANGE_MPA) -> None:
        self.n_reservoir = n_reservoir
        self.spectral_radius = spectral_radius
        self.sparsity = sparsity
        self.leak_rate = leak_rate
        self.ridge = ridge
        self.seed = seed
        self.pressure_range_mpa = pressure_range_mpa

    def _inputs(self, tip_mm: NDArray, theta_deg: float) -> NDArray:
        u = np.column_stack([check_path(tip_mm, "tip_mm"),
                             np.full(len(tip_mm), math.radians(check_theta(theta_deg)))])
        return (u - self.mean_) / self.scale_

    def fit(self, tips_mm: Sequence[ArrayLike], thetas_deg: Sequence[float],
            pressures_mpa: Sequence[ArrayLike]) -> Self:
        """Fit on recorded sequences: tips (T_i, 3) mm at angles (deg) under pressures (T_i,)."""
        from esn import ESN

        if not (len(tips_mm) == len(thetas_deg) == len(pressures_mpa) > 0):
            raise InverseInputError("tips_mm, thetas_deg and pressures_mpa must hold the same "
                                    "number (>= 1) of sequences")
        raw = [np.column_stack([np.asarray(t, float),
                                np.full(len(t), math.radians(th))])
               for t, th in zip(tips_mm, thetas_deg, strict=True)]
        stacked = np.concatenate(raw)
        self.mean_ = stacked.mean(axis=0)
        self.scale_ = np.where(stacked.std(axis=0) > 0, stacked.std(axis=0), 1.0)
        X = [self._inputs(t, th) for t, th in zip(tips_mm, thetas_deg, strict=True)]
        Y = [np.asarray(p, float).reshape(-1, 1) for p in pressures_mpa]
        self.esn_ = ESN(n_reservoir=self.n_reservoir, spectral_radius=self.spectral_radius,
                        sparsity=self.sparsity, leak_rate=self.leak_rate, ridge=self.ridge,
                        readout="1_u_x", seed=self.seed).fit(X, Y)
        return self

    def predict(self, target_mm: ArrayLike, theta_deg: float, *,
                slew_mpa: float | None = None) -> NDArray:
        """Pressures (T,) MPa for a target path (T, 3) mm at ``theta_deg``, run from rest and
        clipped to the valve range and the slew limit."""
        if not hasattr(self, "esn_"):
            raise InverseInputError("InverseESN is not fitted: call fit() first")
        p = self.esn_.predict(self._inputs(np.asarray(target_mm, float), theta_deg))[0][:, 0]
        return limit_pressures(p, pressure_range_mpa=self.pressure_range_mpa, slew_mpa=slew_mpa)
