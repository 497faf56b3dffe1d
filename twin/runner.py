"""Runs the twin's model one command at a time: fast for ESNs, generic for anything else.

A runner owns the model state between steps. :class:`FastRunner` drives each ESN of the model
(one, or one per axis) through :class:`twin.fast.FastESNStepper`; :class:`GenericRunner` calls
the model's own pure ``step(state, u)`` and works for any model with that contract. Both give
the per-part states that readout adaptation needs (:meth:`part_states`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from twin.fast import FastESNStepper, is_fast_steppable

__all__ = ["FastRunner", "GenericRunner", "make_runner", "model_parts"]


def model_parts(model: Any) -> list[Any]:
    """The single-readout models inside ``model``: a PerAxisESN's ``estimators_``, or itself."""
    parts = getattr(model, "estimators_", None)
    return list(parts) if parts is not None else [model]


class GenericRunner:
    """Calls ``model.step(state, u)`` with ``u = [pressure, theta_rad]``."""

    def __init__(self, model: Any, theta_rad: float) -> None:
        self.model = model
        self.theta_rad = float(theta_rad)
        self._parts = model_parts(model)
        self.reset()

    def reset(self) -> None:
        """Back to ``model.initial_state()``."""
        self._state = self.model.initial_state()

    def warm_start(self, pressures: np.ndarray, tips: np.ndarray) -> None:
        """Continue from ``model.warm_state`` after K measured steps (pressures (K,), tips
        (K, n_out)): a run that starts wherever the actuator is."""
        u = np.column_stack([pressures, np.full(len(pressures), self.theta_rad)])
        self._state = self.model.warm_state(u, tips)
        self.u = u[-1] if len(u) else np.array((np.nan, self.theta_rad))

    def step(self, pressure: float) -> np.ndarray:
        """One command; returns the tip (n_out,) as a new array."""
        self.u = np.array((pressure, self.theta_rad))
        self._state, y = self.model.step(self._state, self.u)
        return np.array(y, dtype=float).reshape(-1)

    def part_states(self) -> list[Any]:
        """The state of each part, in :func:`model_parts` order."""
        if len(self._parts) == 1:
            return [self._state]
        return list(self._state)


class FastRunner:
    """Drives every ESN part of the model with a :class:`FastESNStepper`."""

    def __init__(self, model: Any, theta_rad: float) -> None:
        self.model = model
        self._steppers = [FastESNStepper(p, theta_rad) for p in model_parts(model)]
        self._y = np.empty(sum(p.readout_.shape[0] for p in model_parts(model)))
        self._slices = []
        col = 0
        for s in self._steppers:
            n = s.model.readout_.shape[0]
            self._slices.append(slice(col, col + n))
            col += n

    @property
    def u(self) -> np.ndarray:
        """Input vector of the last step, [pressure, theta_rad]."""
        return self._steppers[0].u

    def reset(self) -> None:
        """Back to the initial state of every part."""
        for s in self._steppers:
            s.reset()

    def warm_start(self, pressures: np.ndarray, tips: np.ndarray) -> None:
        """Continue from each part's ``warm_state`` after K measured steps (pressures (K,),
        tips (K, n_out); part k takes its own output columns)."""
        for s, sl in zip(self._steppers, self._slices, strict=True):
            u = np.column_stack([pressures, np.full(len(pressures), s.theta_rad)])
            s.set_state(s.model.warm_state(u, tips[:, sl]), last_pressure=u[-1, 0] if len(u)
                        else 0.0)

    def step(self, pressure: float) -> np.ndarray:
        """One command; returns the tip (n_out,) as a new array."""
        if len(self._steppers) == 1:
            return self._steppers[0].step(pressure).copy()
        y = self._y
        for s, sl in zip(self._steppers, self._slices, strict=True):
            y[sl] = s.step(pressure)
        return y.copy()

    def part_states(self) -> list[Any]:
        """The state of each part as the part's own state object."""
        return [s.state() for s in self._steppers]


def make_runner(model: Any, theta_rad: float, *, fast: bool = True) -> FastRunner | GenericRunner:
    """A :class:`FastRunner` when every part of ``model`` is a fitted ESN (and ``fast``)."""
    if fast and all(is_fast_steppable(p) for p in model_parts(model)):
        return FastRunner(model, theta_rad)
    return GenericRunner(model, theta_rad)
