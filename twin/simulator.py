"""What the twin asks of a simulator, and what a simulator answers.

A simulator receives every command with :meth:`Simulator.request` and returns the newest answer
it has. A synchronous simulator (the response table) answers the same step at once; an
asynchronous one (live FEA) may answer an older step, or nothing yet, and says how old the
answer is.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["SimulatorReading", "Simulator", "NO_ANSWER"]


@dataclass(frozen=True, slots=True)
class SimulatorReading:
    """The newest simulator answer available when a step was requested.

    Attributes
    ----------
    tip_mm : ndarray, shape (3,)
        Tip position (x, y, z) in mm for the command of ``step``; NaN when there is no answer yet.
    step : int
        The step whose command this answers; -1 when there is no answer yet.
    lag_steps : int
        Requested step minus ``step`` (0 for a synchronous simulator; -1 without an answer).
    lag_s : float
        Seconds from the submission of the answered command to this request (NaN without one).
    """

    tip_mm: np.ndarray
    step: int
    lag_steps: int
    lag_s: float

    @property
    def available(self) -> bool:
        """Whether the reading holds an answer."""
        return self.step >= 0


NO_ANSWER = SimulatorReading(np.full(3, np.nan), -1, -1, float("nan"))


@runtime_checkable
class Simulator(Protocol):
    """The interface :class:`twin.Twin` drives."""

    def request(self, step: int, pressure_mpa: float, theta_deg: float) -> SimulatorReading:
        """Hand over the command of ``step``; return the newest answer. Must not block."""
        ...

    def reset(self) -> None:
        """Forget pending and finished answers (a new run starts at step 0)."""
        ...
