"""What the twin's residual detectors report: faults, their end, a new normal, and dropouts.

:mod:`twin.detect` raises an :class:`AlarmEvent` when something changes, not at every step:

- ``"fault"``: a residual's CUSUM crossed its threshold (the onset of an alarm on one axis);
- ``"cleared"``: that CUSUM came back below half the threshold;
- ``"new_normal"``: an alarm lasted so long that the detector accepted the residual's new level
  as normal and learned it again (the alarm ends with it);
- ``"dropout"`` / ``"dropout_end"``: the measurement went missing (NaN) and came back; a
  dropout is not a fault, and ``statistic`` of its end event is the number of steps lost.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["AXES", "EVENT_KINDS", "AlarmEvent"]

AXES = ("x", "y", "z")

#: The kinds of :class:`AlarmEvent`.
EVENT_KINDS = ("fault", "cleared", "new_normal", "dropout", "dropout_end")


@dataclass(frozen=True, slots=True)
class AlarmEvent:
    """One change of a residual detector's state.

    Attributes
    ----------
    step : int
        Twin step at which it happened.
    channel : str
        ``"simulator"`` (model - simulator) or ``"measurement"`` (model - measurement).
    axis : str
        ``"x"``, ``"y"``, ``"z"``, or ``"xyz"`` for a dropout.
    kind : str
        One of :data:`EVENT_KINDS`.
    residual_mm : float
        The residual at this step, mm (NaN for a dropout).
    baseline_mm : float
        What the detector expected the residual to be (its learned normal), mm.
    sigma_mm : float
        The residual's spread the test was scaled by, mm.
    statistic : float
        The CUSUM statistic in sigmas (for a ``"dropout_end"``: steps lost).
    """

    step: int
    channel: str
    axis: str
    kind: str
    residual_mm: float
    baseline_mm: float
    sigma_mm: float
    statistic: float

    @property
    def label(self) -> str:
        """``"kind:channel:axis"``, as in the replay log."""
        return f"{self.kind}:{self.channel}:{self.axis}"
