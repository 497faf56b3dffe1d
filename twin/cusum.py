"""The CUSUM's settings and its in-control run length (the false-alarm rate it is built for).

For independent unit-normal innovations a two-sided CUSUM with reference k and threshold h
raises a false alarm every :func:`cusum_arl0` steps on average (Siegmund's approximation);
:class:`DetectorSettings` holds k, h and the rules of :class:`twin.detect.ResidualDetector`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from twin.errors import TwinError

__all__ = ["DetectorSettings", "cusum_arl0"]


def cusum_arl0(k: float, h: float) -> float:
    """Mean steps between false alarms of a two-sided CUSUM on independent N(0, 1) values.

    Siegmund's approximation with reference ``k`` and threshold ``h`` (both in sigmas).

    >>> round(cusum_arl0(0.5, 5.0))  # Montgomery's table for the two-sided CUSUM: 465
    469
    """
    b = h + 1.166
    one_sided = (math.exp(2 * k * b) - 2 * k * b - 1) / (2 * k * k)
    return one_sided / 2.0


@dataclass(frozen=True)
class DetectorSettings:
    """Parameters of :class:`ResidualDetector` (sigmas are of the standardised innovation).

    Attributes
    ----------
    k : float
        CUSUM reference (> 0), sigmas: half the shift it is tuned to find fastest.
    h : float
        Decision threshold (> 0), sigmas.
    clip : float
        Influence limit of one step (> k), sigmas.
    warmup_steps : int
        Scored steps (>= 10) that set a run's normal and scale before anything can alarm.
    memory_steps : int
        Memory (>= 1) of the normal, in visits of a pressure bin.
    new_normal_steps : int
        Scored steps (>= 1) of one alarm after which its level is accepted as the new normal.
    max_repeats : int
        Repeats (>= 0) of a command after which the steps are a hold and not scored.
    min_sigma_mm : float
        Floor of the spread, mm (> 0).
    gain_size : float
        The relative change of the actuator's travel (in (0, 1)) that the ``"gain"`` lane is
        tuned to: its steps are the log-likelihood ratio of that change against none.
    gain_h : float
        Threshold (> 0) of the ``"gain"`` lane, in nats of log-likelihood ratio.
    """

    k: float = 0.5
    h: float = 12.0
    clip: float = 2.5
    warmup_steps: int = 60
    memory_steps: int = 500
    new_normal_steps: int = 200
    max_repeats: int = 2
    min_sigma_mm: float = 1e-3
    gain_size: float = 0.07
    gain_h: float = 12.0

    def __post_init__(self) -> None:
        rules = {"k": self.k > 0, "h": self.h > 0, "clip": self.clip > self.k,
                 "warmup_steps": self.warmup_steps >= 10, "memory_steps": self.memory_steps >= 1,
                 "new_normal_steps": self.new_normal_steps >= 1,
                 "max_repeats": self.max_repeats >= 0, "min_sigma_mm": self.min_sigma_mm > 0,
                 "gain_size": 0 < self.gain_size < 1, "gain_h": self.gain_h > 0}
        limits = {"k": "> 0", "h": "> 0", "clip": f"> k = {self.k}", "warmup_steps": ">= 10",
                  "memory_steps": ">= 1", "new_normal_steps": ">= 1",
                  "max_repeats": ">= 0", "min_sigma_mm": "> 0 mm", "gain_size": "in (0, 1)",
                  "gain_h": "> 0"}
        bad = [f"detector {f.name} must be {limits[f.name]}, got {getattr(self, f.name)!r}"
               for f in fields(self) if not rules[f.name]]
        if bad:
            raise TwinError("; ".join(bad))

    @property
    def arl0_steps(self) -> float:
        """:func:`cusum_arl0` of these settings (one axis, independent unit-normal z)."""
        return cusum_arl0(self.k, self.h)
