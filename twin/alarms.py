"""Residual alarms: a residual beyond k sigma of its own recent history raises an event.

Each axis of a residual channel keeps a rolling window of its recent values. After a warm-up
(at least ``warmup`` values in the window) a new value r raises an :class:`AlarmEvent` when
``|r - mean| > k * max(std, min_sigma_mm)``. A value that raised an alarm is kept out of its
axis's history, so a lasting fault keeps alarming for as long as it lasts instead of
inflating sigma and becoming the new normal within a few steps; a slow drift stays inside the
band step by step, enters the history and is followed without alarms. (With heavy-tailed
residuals the excluded tail makes sigma a little small: choose k accordingly.)

The statistics are running sums over the window in plain floats (three axes: cheaper than numpy
calls), recomputed exactly once per window length to keep round-off from accumulating.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

__all__ = ["AlarmEvent", "ResidualMonitor", "AXES"]

log = logging.getLogger(__name__)

AXES = ("x", "y", "z")


@dataclass(frozen=True, slots=True)
class AlarmEvent:
    """One residual outside its k-sigma band.

    Attributes
    ----------
    step : int
        Twin step at which it happened.
    channel : str
        Which residual: ``"simulator"`` (model - simulator) or ``"measurement"``
        (model - measurement).
    axis : str
        ``"x"``, ``"y"`` or ``"z"``.
    residual_mm, mean_mm, sigma_mm : float
        The residual, and the mean and standard deviation (after the floor) of its history, mm.
    k : float
        The threshold in sigmas.
    """

    step: int
    channel: str
    axis: str
    residual_mm: float
    mean_mm: float
    sigma_mm: float
    k: float


class ResidualMonitor:
    """Rolling per-axis k-sigma test on one 3-axis residual channel.

    Parameters
    ----------
    channel : str
        Name carried by the events.
    k : float
        Threshold in standard deviations (> 0).
    window : int
        Number of recent values kept per axis (>= 2).
    warmup : int
        Values needed in the window before anything can alarm (2 <= warmup <= window).
    min_sigma_mm : float
        Floor on the standard deviation, mm (>= 0), so a residual that has been exactly
        constant does not alarm on round-off.

    Attributes
    ----------
    counts : dict[str, int]
        Alarms raised per axis since the last :meth:`reset`.
    """

    def __init__(
        self,
        channel: str,
        *,
        k: float = 4.0,
        window: int = 200,
        warmup: int = 50,
        min_sigma_mm: float = 1e-3,
    ) -> None:
        if not k > 0.0:
            raise ValueError(f"alarm k must be > 0, got {k!r}")
        if window < 2:
            raise ValueError(f"alarm window must be >= 2 samples, got {window!r}")
        if not 2 <= warmup <= window:
            raise ValueError(f"alarm warmup must be in [2, window={window}], got {warmup!r}")
        if not min_sigma_mm >= 0.0:
            raise ValueError(f"min_sigma_mm must be >= 0, got {min_sigma_mm!r}")
        self.channel = channel
        self.k = float(k)
        self.window = int(window)
        self.warmup = int(warmup)
        self.min_sigma_mm = float(min_sigma_mm)
        self._k2 = self.k**2
        self._floor2 = self.min_sigma_mm**2
        self.reset()

    def reset(self) -> None:
        """Forget the history and the counts."""
        self._history: list[deque[float]] = [deque(maxlen=self.window) for _ in AXES]
        self._sum = [0.0, 0.0, 0.0]
        self._sumsq = [0.0, 0.0, 0.0]
        self._pushes = [0, 0, 0]
        self.counts = dict.fromkeys(AXES, 0)

    def check(
        self, step: int, residual_mm: np.ndarray | tuple[float, float, float]
    ) -> tuple[AlarmEvent, ...]:
        """Test one residual against the history, then (if it raised nothing) add it.

        Parameters
        ----------
        step : int
            Twin step, for the events.
        residual_mm : sequence of 3 floats
            The residual (x, y, z) in mm; a NaN residual (no answer yet) is ignored.

        Returns
        -------
        tuple of AlarmEvent
            Empty when nothing alarmed (or still warming up).
        """
        r = (residual_mm.tolist() if isinstance(residual_mm, np.ndarray)
             else [float(v) for v in residual_mm])
        if math.isnan(r[0] + r[1] + r[2]):
            return ()
        events: list[AlarmEvent] = []
        k2, floor2, warmup, window = self._k2, self._floor2, self.warmup, self.window
        for a in range(3):
            v = r[a]
            history = self._history[a]
            n = len(history)
            total, total_sq = self._sum[a], self._sumsq[a]
            if n >= warmup:  # |v - mean| > k sigma, tested on squares (no sqrt per step)
                mean = total / n
                var = max((total_sq - total * mean) / (n - 1), floor2)
                if (v - mean) ** 2 > k2 * var:
                    sigma = math.sqrt(var)
                    events.append(AlarmEvent(step, self.channel, AXES[a], v, mean, sigma, self.k))
                    self.counts[AXES[a]] += 1
                    log.warning(
                        "alarm at step %d: %s residual %s = %.4g mm, outside %.4g +- %g x %.4g mm",
                        step, self.channel, AXES[a], v, mean, self.k, sigma,
                    )
                    continue
            if n == window:
                old = history[0]
                total -= old
                total_sq -= old * old
            history.append(v)
            self._sum[a], self._sumsq[a] = total + v, total_sq + v * v
            self._pushes[a] += 1
            if self._pushes[a] % window == 0:  # exact sums now and then: no round-off creep
                self._sum[a] = math.fsum(history)
                self._sumsq[a] = math.fsum(h * h for h in history)
        return tuple(events) if events else ()
