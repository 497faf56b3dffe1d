"""Hysteresis and relaxation forms shared by the virtual bench, the dynamic FEA response and
the settling hybrid.

One home for the forms that :mod:`studies.bench` makes its synthetic recordings with and that
:mod:`twin.dynamic` and :mod:`twin.settling` fit to recordings. Every sequence starts at rest
(0 MPa, settled, virgin material); step ``k`` is a command ``p_k`` MPa held ``h_k`` s.

- **Play operator** of radius ``r`` (rate-independent hysteresis on pressure; the mean of
  several, :func:`pi_radii`, is a Prandtl-Ishlinskii operator):
  ``y_k = max(p_k - r, min(p_k + r, y_(k-1)))``, ``y_0 = 0`` (:func:`play`,
  :func:`play_scalar`, :func:`play_operators`). Its loop between two turning points
  ``p_lo < p_hi`` (``p_hi - p_lo > 2 r``) is ``2 r`` wide in pressure.
- **First-order stage** toward a target held over a step: ``y <- c + (y - c) exp(-h / tau)``,
  exact for a target constant over the hold (:func:`decay`, :func:`relax`,
  :func:`stage_ends`); settling and creep are two such stages carrying shares of the change.
- **Mullins factor**, stiffness over the stabilised one: ``1 + (ratio - 1)(1 - d)`` with the
  softening ``d = min(1, peak / p_ref)(1 - exp(-cycles / cycles_efold))`` (``peak`` the largest
  command so far, ``cycles`` the pressure peaks passed, a rise followed by a fall)
  (:func:`mullins_factor`, :func:`mullins_history`).
- **Rate-dependent settling**: the fast time constant ``tau_s (1 + gain rate / rate_ref)``
  with ``rate = |p_k - p_(k-1)| / h_(k-1)`` MPa/s, the first step over its own hold
  (:func:`settle_tau`, :func:`pressure_rates`).

The array forms work on whole sequences (time along the axis their docstrings name); the
scalar ones (:func:`play_scalar`, and :func:`relax` on floats) are for the per-step online
paths, which have a latency budget. Floating-point order is part of the contract: the shipped
bench data regenerate bit for bit from these forms (``tests/test_bench*.py``).

>>> import numpy as np
>>> np.round(stage_ends(np.ones((2, 1)), decay(np.ones((2, 1)), 1.0), np.zeros(1)), 4).ravel()
array([0.6321, 0.8647])
>>> play_operators([0.0, 0.5, 0.25, 0.0], [0.125])[:, 0].tolist()  # p - r up, p + r down
[0.0, 0.375, 0.375, 0.125]
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["decay", "mullins_factor", "mullins_history", "pi_radii", "play", "play_operators",
           "play_scalar", "pressure_rates", "relax", "settle_tau", "stage_ends"]


def play(pressure_mpa: ArrayLike, radii_mpa: ArrayLike, state_mpa: ArrayLike) -> NDArray:
    """One step of play operators: outputs MPa after command ``pressure_mpa`` MPa.

    ``pressure_mpa``, ``radii_mpa`` (>= 0) and the previous outputs ``state_mpa`` broadcast
    together (e.g. a command (n, 1) of n sequences, radii (n_r,), state (n, n_r)).
    """
    return np.maximum(pressure_mpa - radii_mpa, np.minimum(pressure_mpa + radii_mpa, state_mpa))


def pi_radii(largest_mpa: float, n_play: int) -> NDArray:
    """Radii (n_play,) MPa of a Prandtl-Ishlinskii operator: ``largest_mpa i / n_play``,
    i = 1..n_play."""
    return largest_mpa * np.arange(1, n_play + 1) / n_play


def play_scalar(pressure_mpa: float, radius_mpa: float, state_mpa: float) -> float:
    """:func:`play` of one operator on Python floats (the online per-step paths' form)."""
    return max(pressure_mpa - radius_mpa, min(pressure_mpa + radius_mpa, state_mpa))


def play_operators(pressure_mpa: ArrayLike, radii_mpa: ArrayLike) -> NDArray:
    """Play-operator outputs (..., T, n_r) MPa of command paths (..., T) MPa from rest.

    Time is the last axis of ``pressure_mpa`` (one path (T,), or paths (n, T)); one output
    per radius of ``radii_mpa`` (n_r,) MPa (radius 0 returns the command itself). The mean
    over the last axis is the Prandtl-Ishlinskii effective pressure.
    """
    p = np.asarray(pressure_mpa, dtype=float)
    radii = np.asarray(radii_mpa, dtype=float)
    out = np.empty(p.shape + radii.shape)
    state = np.zeros(p.shape[:-1] + radii.shape)
    for k in range(p.shape[-1]):
        state = out[..., k, :] = play(p[..., k, None], radii, state)
    return out


def decay(dt_s: ArrayLike, tau_s: float | ArrayLike) -> NDArray:
    """``exp(-dt / tau)`` of a first-order stage after ``dt_s`` s, 0 where ``tau_s`` is 0
    (an instant stage); ``dt_s`` and ``tau_s`` (s, >= 0) broadcast together."""
    dt = np.asarray(dt_s, dtype=float)
    if np.ndim(tau_s) == 0:
        return np.zeros_like(dt) if tau_s == 0 else np.exp(-dt / tau_s)
    tau = np.asarray(tau_s, dtype=float)
    positive = tau > 0
    return np.where(positive, np.exp(-dt / np.where(positive, tau, 1.0)), 0.0)


def relax(state: ArrayLike, target: ArrayLike, decay_factor: ArrayLike) -> ArrayLike:
    """A first-order stage after a hold: ``target + (state - target) decay_factor``.

    ``decay_factor`` is :func:`decay` of the hold; floats or broadcasting arrays (the type
    of the inputs comes back, so the online paths can pass floats).
    """
    return target + (state - target) * decay_factor


def stage_ends(targets: ArrayLike, decays: ArrayLike, start: ArrayLike) -> NDArray:
    """A first-order stage at the end of every hold (T, ...) of a sequence of steps.

    Parameters
    ----------
    targets
        What the stage moves toward during each step (T, ...) (the stage's share of the
        step's static value, e.g. mm).
    decays
        :func:`decay` of each step's hold (T, ...), broadcasting against ``targets``.
    start
        The stage before the first step (...,), e.g. its share of the value at rest.

    Returns
    -------
    ndarray, shape (T, ...)
        Row k is the stage at the end of step k's hold (the start of step k + 1).
    """
    targets = np.asarray(targets, dtype=float)
    decays = np.asarray(decays, dtype=float)
    out = np.empty(np.broadcast_shapes(targets.shape, decays.shape))
    y = np.asarray(start, dtype=float)
    for k in range(len(out)):
        y = out[k] = relax(y, targets[k], decays[k])
    return out


def mullins_history(pressure_mpa: ArrayLike) -> tuple[NDArray, NDArray]:
    """Peak command MPa and pressure peaks passed (..., T) at every step of paths (..., T).

    Time is the last axis. ``peak`` includes the step itself; ``cycles`` counts the rises
    followed by a fall before the step (the first step rises from rest, 0 MPa).
    """
    p = np.asarray(pressure_mpa, dtype=float)
    previous = np.concatenate([np.zeros(p.shape[:-1] + (1,)), p[..., :-1]], axis=-1)
    rising = p > previous
    peaks = np.concatenate([np.zeros(p.shape[:-1] + (1,), bool),
                            rising[..., :-1] & ~rising[..., 1:]], axis=-1)
    return np.maximum.accumulate(p, axis=-1), np.cumsum(peaks, axis=-1)


def mullins_factor(peak_mpa: ArrayLike, cycles: ArrayLike, *, ratio: float,
                   cycles_efold: float, p_ref_mpa: float) -> ArrayLike:
    """Stiffness over the stabilised one (same shape as ``peak_mpa``, ``cycles``).

    ``1 + (ratio - 1)(1 - min(1, peak / p_ref)(1 - exp(-cycles / cycles_efold)))``: virgin
    material (no cycle yet) is ``ratio`` (>= 1) times stiffer, a material cycled at or above
    ``p_ref_mpa`` MPa far beyond ``cycles_efold`` cycles is the stabilised one (1).
    """
    softened = np.minimum(1.0, peak_mpa / p_ref_mpa) * (1.0 - np.exp(-cycles / cycles_efold))
    return 1.0 + (ratio - 1.0) * (1.0 - softened)


def pressure_rates(pressure_mpa: ArrayLike, hold_s: ArrayLike) -> NDArray:
    """Pressure rate (..., T) MPa/s of every step of paths (..., T) from rest, 0 MPa.

    ``|p_k - p_(k-1)| / h_(k-1)`` with the holds ``hold_s`` (..., T) s; the first step's over
    its own hold. Time is the last axis.
    """
    p = np.asarray(pressure_mpa, dtype=float)
    holds = np.asarray(hold_s, dtype=float)
    jump = np.abs(np.diff(p, axis=-1, prepend=0.0))
    return jump / np.concatenate([holds[..., :1], holds[..., :-1]], axis=-1)


def settle_tau(rate_mpa_s: ArrayLike, *, tau_s: float, gain: float,
               rate_ref_mpa_s: float) -> ArrayLike:
    """Fast settling time constant s at pressure rates ``rate_mpa_s`` MPa/s:
    ``tau_s (1 + gain rate / rate_ref_mpa_s)`` (``gain`` 0: ``tau_s`` at every rate)."""
    return tau_s * (1.0 + gain * rate_mpa_s / rate_ref_mpa_s)
