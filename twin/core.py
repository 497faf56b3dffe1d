"""The twin: a fitted surrogate stepping online beside a simulator.

Every :meth:`Twin.step` feeds one pressure command to the model (inputs
``u = [pressure_mpa, theta_rad]``, outputs the tip ``[x_mm, y_mm, z_mm]``) and to the
simulator, and compares them. An asynchronous simulator may answer an older step: the twin keeps
the model's recent outputs and compares the answer with the model's output *for the same
command*, reporting the answer's lag in steps and seconds. When a measurement comes with the
command the twin also reports model - measurement and, with ``adapt=True``, updates the
model's readout by recursive least squares (:mod:`twin.adapt`). Both residual channels feed
k-sigma alarms (:mod:`twin.alarms`).
"""

from __future__ import annotations

import copy
import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from twin.adapt import ReadoutAdapter
from twin.alarms import AlarmEvent, ResidualMonitor
from twin.runner import make_runner
from twin.simulator import Simulator

__all__ = ["Twin", "TwinStep"]

log = logging.getLogger(__name__)

_MODEL_HISTORY = 4096  # steps of model output kept to compare with a lagging simulator
_NAN3 = np.full(3, np.nan)


@dataclass(frozen=True, slots=True)
class TwinStep:
    """What one step of the twin produced.

    Attributes
    ----------
    step : int
        Index of the step since the last reset (0-based).
    pressure_mpa : float
        The command.
    model_mm : ndarray, shape (3,)
        The model's tip (x, y, z) in mm for this command (before any adaptation on it).
    simulator_mm : ndarray, shape (3,)
        The simulator's newest answer, mm (NaN before its first answer).
    simulator_step : int
        The step that answer belongs to (-1 without one).
    lag_steps : int
        ``step - simulator_step`` (-1 without an answer).
    lag_s : float
        Age of the answered command in seconds.
    residual_sim_mm : ndarray, shape (3,)
        Model output at ``simulator_step`` minus the simulator's answer, mm (NaN without one).
    measurement_mm : ndarray, shape (3,) or None
        The measured tip, if given.
    residual_meas_mm : ndarray, shape (3,) or None
        ``model_mm - measurement_mm``, if a measurement was given.
    alarms : tuple of AlarmEvent
        Alarms raised at this step.
    """

    step: int
    pressure_mpa: float
    model_mm: np.ndarray
    simulator_mm: np.ndarray
    simulator_step: int
    lag_steps: int
    lag_s: float
    residual_sim_mm: np.ndarray
    measurement_mm: np.ndarray | None
    residual_meas_mm: np.ndarray | None
    alarms: tuple[AlarmEvent, ...]


class Twin:
    """A fitted ESN or PerAxisESN running beside a simulator at one angle.

    Parameters
    ----------
    model : esn.ESN or esn.PerAxisESN
        Fitted on inputs ``[pressure_mpa, theta_rad]`` and outputs ``[x_mm, y_mm, z_mm]``.
        With ``adapt=True`` the twin works on a deep copy, so the given model is never changed.
    simulator : Simulator
        E.g. :class:`twin.ResponseTableSimulator` or :class:`twin.LiveFEASimulator`.
    theta_deg : float
        Orientation angle of the actuator, degrees.
    adapt : bool
        Adapt the readout to measurements by recursive least squares.
    forgetting : float
        RLS forgetting factor in (0, 1] (memory about 1 / (1 - forgetting) measurements).
    adapt_delta : float
        RLS prior precision (> 0): how strongly the adapted readout is held to the fitted one.
    alarm_k : float
        Alarm threshold in standard deviations of a residual's recent history.
    window : int
        Length of that history, steps.
    warmup : int
        Residuals needed before alarms can fire (default: ``min(50, window)``).
    min_sigma_mm : float
        Floor on the alarm standard deviation, mm.
    fast : bool
        Step ESN models through :class:`twin.fast.FastESNStepper` (same numbers to round-off,
        several times faster); other models always use their own ``step``.
    """

    def __init__(
        self,
        model: Any,
        simulator: Simulator,
        theta_deg: float,
        *,
        adapt: bool = False,
        forgetting: float = 0.999,
        adapt_delta: float = 1.0,
        alarm_k: float = 4.0,
        window: int = 200,
        warmup: int | None = None,
        min_sigma_mm: float = 1e-3,
        fast: bool = True,
    ) -> None:
        if not isinstance(simulator, Simulator):
            raise ValueError(
                f"simulator must provide request(step, pressure_mpa, theta_deg) and reset(), "
                f"got {type(simulator).__name__}"
            )
        if not math.isfinite(theta_deg):
            raise ValueError(f"theta_deg must be finite, got {theta_deg!r}")
        self.model = copy.deepcopy(model) if adapt else model
        self.simulator = simulator
        self.theta_deg = float(theta_deg)
        self.adapt = adapt
        self.adapter = (
            ReadoutAdapter(self.model, forgetting=forgetting, delta=adapt_delta) if adapt else None
        )
        warmup = min(50, window) if warmup is None else warmup
        monitor = {"k": alarm_k, "window": window, "warmup": warmup, "min_sigma_mm": min_sigma_mm}
        self.monitors = {
            "simulator": ResidualMonitor("simulator", **monitor),
            "measurement": ResidualMonitor("measurement", **monitor),
        }
        self._runner = make_runner(self.model, math.radians(self.theta_deg), fast=fast)
        self._history = np.full((_MODEL_HISTORY, 3), np.nan)
        self.reset()

    def reset(self) -> None:
        """Start a new run: model state, simulator, step counter and alarm histories.

        An adapted readout is kept (the actuator is still the same one).
        """
        self._runner.reset()
        self.simulator.reset()
        for m in self.monitors.values():
            m.reset()
        self._history.fill(np.nan)
        self.n_steps = 0

    def start_sequence(self) -> None:
        """The actuator is back at rest: the model restarts from its initial state.

        Step count, alarm histories and any adaptation carry on (unlike :meth:`reset`), so
        short sequences share one alarm warm-up.
        """
        self._runner.reset()

    @property
    def alarm_counts(self) -> dict[str, dict[str, int]]:
        """Alarms per channel and axis since the last reset."""
        return {name: dict(m.counts) for name, m in self.monitors.items()}

    def step(self, pressure_mpa: float, measurement_mm: np.ndarray | None = None) -> TwinStep:
        """Advance the model and the simulator by one command.

        Parameters
        ----------
        pressure_mpa : float
            Commanded pressure, MPa.
        measurement_mm : array_like, shape (3,), optional
            Measured tip (x, y, z) in mm for this command; NaN entries (a camera dropout) give
            NaN residuals and no adaptation.

        Returns
        -------
        TwinStep
        """
        k = self.n_steps
        p = float(pressure_mpa)
        y = self._runner.step(p)
        self._history[k % _MODEL_HISTORY] = y
        reading = self.simulator.request(k, p, self.theta_deg)
        if reading.step >= 0 and k - reading.step < _MODEL_HISTORY:
            residual_sim = self._history[reading.step % _MODEL_HISTORY] - reading.tip_mm
        else:
            residual_sim = _NAN3
        alarms = self.monitors["simulator"].check(k, residual_sim)
        meas = residual_meas = None
        if measurement_mm is not None:
            meas = np.asarray(measurement_mm, dtype=float).reshape(3)
            residual_meas = y - meas
            alarms += self.monitors["measurement"].check(k, residual_meas)
            if self.adapter is not None and np.isfinite(meas).all():  # a dropout teaches nothing
                self.adapter.update(self._runner.part_states(), self._runner.u, meas)
        self.n_steps = k + 1
        return TwinStep(
            k, p, y, reading.tip_mm, reading.step, reading.lag_steps, reading.lag_s,
            residual_sim, meas, residual_meas, alarms,
        )

