"""The twin: a fitted surrogate stepping online beside a simulator.

Every :meth:`Twin.step` feeds one pressure command to the model (inputs
``u = [pressure_mpa, theta_rad]``, outputs the tip ``[x_mm, y_mm, z_mm]``) and to the
simulator, and compares them. An asynchronous simulator may answer an older step: the twin keeps
the model's recent outputs and compares the answer with the model's output *for the same
command*, reporting the answer's lag in steps and seconds. When a measurement comes with the
command the twin also reports model - measurement and, with ``adapt=True``, updates the
model's readout by recursive least squares (:mod:`twin.adapt`). Both residual channels feed
CUSUM detectors (:mod:`twin.detect`): the measurement channel scaled by the model's predictive
spread (:class:`twin.spread.PredictiveSpread`, from CV residuals), the simulator channel by a
scale it learns at the run's start.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from twin.adapt import ReadoutAdapter
from twin.alarms import AlarmEvent
from twin.detect import LANES, DetectorSettings, ResidualDetector
from twin.errors import TwinError
from twin.runner import make_runner
from twin.simulator import Simulator
from twin.spread import PredictiveSpread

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
        What the detectors reported at this step (fault onsets, ends, dropouts).
    active : tuple of str
        ``"channel:lane"`` of every alarm on after this step (lanes: x, y, z, gain).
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
    active: tuple[str, ...] = ()


class Twin:
    """A fitted ESN or PerAxisESN running beside a simulator at one angle.

    Parameters
    ----------
    model : esn.ESN or esn.PerAxisESN, or a model with ``runner(theta_rad, fast=)``
        Fitted on inputs ``[pressure_mpa, theta_rad]`` and outputs ``[x_mm, y_mm, z_mm]``. A
        model with its own ``runner`` (:class:`twin.settling.SettlingHybrid`) is stepped by it;
        a runner with ``needs_hold`` takes each step's hold (``step(..., hold_s=)``).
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
    spread : PredictiveSpread, optional
        The model's predictive spread (model - measurement) from CV residuals on its training
        data (:func:`twin.spread.cv_residuals`); without it the detectors learn the scale of
        both channels at the run's start and score every command.
    detector : DetectorSettings, optional
        CUSUM threshold, warm-up and the rules of :mod:`twin.detect`.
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
        spread: PredictiveSpread | None = None,
        detector: DetectorSettings | None = None,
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
        spread = PredictiveSpread.unit() if spread is None else spread
        sim_spread = dataclasses.replace(PredictiveSpread.unit(),
                                         pressure_range_mpa=spread.pressure_range_mpa)
        self.detectors = {
            "simulator": ResidualDetector("simulator", sim_spread, detector),
            "measurement": ResidualDetector("measurement", spread, detector,
                                            nan_is_dropout=True),
        }
        own_runner = getattr(self.model, "runner", None)  # a model that brings its own (hold)
        self._runner = (own_runner(math.radians(self.theta_deg), fast=fast) if own_runner
                        else make_runner(self.model, math.radians(self.theta_deg), fast=fast))
        self._needs_hold = getattr(self._runner, "needs_hold", False)
        self._history = np.full((_MODEL_HISTORY, 3), np.nan)
        self.reset()

    def reset(self) -> None:
        """Start a new run: model state, simulator, step counter and alarm histories.

        An adapted readout is kept (the actuator is still the same one).
        """
        self._runner.reset()
        self.simulator.reset()
        for d in self.detectors.values():
            d.reset()
        self._history.fill(np.nan)
        self.n_steps = 0
        self.seq_step = 0

    def start_sequence(
        self, pressures_mpa: np.ndarray | None = None, measured_mm: np.ndarray | None = None,
    ) -> None:
        """A new sequence: the model restarts from rest, or from K measured samples.

        Step count, the detectors' learned normal and any adaptation carry on (unlike
        :meth:`reset`), so short sequences share one alarm warm-up; the first steps of the
        sequence are scored with the model's wider start-of-sequence spread.

        Parameters
        ----------
        pressures_mpa : array_like, shape (K,), optional
            Commands of the K samples before the sequence's first step.
        measured_mm : array_like, shape (K, 3), optional
            The tip measured at those samples, mm. With both given the model is teacher-forced
            through them (``warm_state``), so it starts where the actuator is rather than at
            rest; a real rig rarely starts at y = 0.
        """
        self._runner.reset()
        self.seq_step = 0
        if pressures_mpa is None and measured_mm is None:
            return
        if pressures_mpa is None or measured_mm is None:
            raise TwinError("start_sequence needs both pressures_mpa and measured_mm for a "
                            "warm start (or neither)")
        p = np.asarray(pressures_mpa, dtype=float).reshape(-1)
        tips = np.asarray(measured_mm, dtype=float)
        if tips.shape != (len(p), 3) or not (np.isfinite(p).all() and np.isfinite(tips).all()):
            raise TwinError(f"a warm start takes K finite pressures and a finite (K, 3) tip "
                            f"array; got {p.shape} and {tips.shape}")
        if not hasattr(self.model, "warm_state"):
            raise TwinError(f"{type(self.model).__name__} has no warm_state; start from rest")
        self._runner.warm_start(p, tips)
        self.seq_step = len(p)

    @property
    def alarm_counts(self) -> dict[str, dict[str, int]]:
        """Fault onsets per channel and axis since the last reset."""
        return {name: dict(d.counts) for name, d in self.detectors.items()}

    def step(self, pressure_mpa: float, measurement_mm: np.ndarray | None = None, *,
             hold_s: float | None = None) -> TwinStep:
        """Advance the model and the simulator by one command.

        Parameters
        ----------
        pressure_mpa : float
            Commanded pressure, MPa.
        measurement_mm : array_like, shape (3,), optional
            Measured tip (x, y, z) in mm for this command; NaN entries (a camera dropout) give
            NaN residuals and no adaptation.
        hold_s : float, optional
            How long the command was held when the tip was measured, s (on the bench: the
            step's hold). Needed by a model that settles over the hold
            (:class:`twin.settling.SettlingHybrid`); ignored by the others.

        Returns
        -------
        TwinStep
        """
        k = self.n_steps
        p = float(pressure_mpa)
        if self._needs_hold:
            if hold_s is None:
                raise TwinError(f"{type(self.model).__name__} needs each step's hold: pass "
                                "Twin.step(..., hold_s=...) (a run table's hold_s column)")
            y = self._runner.step(p, float(hold_s))
        else:
            y = self._runner.step(p)
        self._history[k % _MODEL_HISTORY] = y
        reading = self.simulator.request(k, p, self.theta_deg)
        if reading.step >= 0 and k - reading.step < _MODEL_HISTORY:
            residual_sim = self._history[reading.step % _MODEL_HISTORY] - reading.tip_mm
        else:
            residual_sim = _NAN3
        sim, measured = self.detectors["simulator"], self.detectors["measurement"]
        alarms = sim.check(k, residual_sim, p, self.seq_step)
        meas = residual_meas = None
        if measurement_mm is not None:
            meas = np.asarray(measurement_mm, dtype=float).reshape(3)
            residual_meas = y - meas
            alarms += measured.check(k, residual_meas, p, self.seq_step, y)
            if self.adapter is not None and np.isfinite(meas).all():  # a dropout teaches nothing
                self.adapter.update(self._runner.part_states(), self._runner.u, meas)
        active = ()
        if True in sim.active or True in measured.active:
            active = tuple(f"{d.channel}:{lane}" for d in (sim, measured)
                           for lane, on in zip(LANES, d.active, strict=True) if on)
        self.n_steps = k + 1
        self.seq_step += 1
        return TwinStep(
            k, p, y, reading.tip_mm, reading.step, reading.lag_steps, reading.lag_s,
            residual_sim, meas, residual_meas, alarms, active,
        )

