"""Online readout adaptation of a fitted ESN (or one ESN per axis) from measurements.

The reservoir stays fixed; only the linear readout ``y = readout_ @ z`` follows the actuator,
by recursive least squares (:class:`twin.rls.RecursiveLeastSquares`) on the features
``z = part.features(state, u)`` of each measured step, with the fitted readout as the prior.
A single ESN has one RLS for its three outputs (they share z); a per-axis model has one RLS per
axis, each on its own reservoir's features.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from twin.rls import RecursiveLeastSquares
from twin.runner import model_parts

__all__ = ["ReadoutAdapter"]


class ReadoutAdapter:
    """RLS adaptation of the readout(s) of ``model``, in place.

    Parameters
    ----------
    model : esn.ESN or esn.PerAxisESN
        Fitted; the ``readout_`` array of each part is updated in place (a float32 readout
        through a float64 copy written back after each update).
    forgetting : float
        RLS forgetting factor in (0, 1].
    delta : float
        RLS prior precision (> 0) around the fitted readout.
    """

    def __init__(self, model: Any, *, forgetting: float = 0.999, delta: float = 1.0) -> None:
        self._parts = []
        col = 0
        for part in model_parts(model):
            if not hasattr(part, "readout_") or not hasattr(part, "features"):
                raise ValueError(
                    f"adapt=True needs fitted ESN parts with readout_ and features(), got "
                    f"{type(part).__name__}"
                )
            weights = part.readout_
            if weights.dtype != np.float64:
                weights = weights.astype(np.float64)
            rls = RecursiveLeastSquares(weights, forgetting=forgetting, delta=delta)
            n_out = weights.shape[0]
            self._parts.append((part, slice(col, col + n_out), rls))
            col += n_out

    @property
    def n_updates(self) -> int:
        """Measurements taken so far."""
        return self._parts[0][2].n_updates

    def update(
        self, part_states: Sequence[Any], u: np.ndarray, measurement_mm: np.ndarray
    ) -> np.ndarray:
        """Adapt to one measured step; return the a-priori error (measurement - model), mm.

        Parameters
        ----------
        part_states : sequence
            State of each part after its step on ``u`` (see :meth:`twin.runner` ``part_states``).
        u : ndarray, shape (n_in,)
        measurement_mm : ndarray, shape (n_out,)
        """
        error = np.empty(len(measurement_mm))
        for (part, cols, rls), state in zip(self._parts, part_states, strict=True):
            error[cols] = rls.update(part.features(state, u), measurement_mm[cols])
            if rls.weights is not part.readout_:
                part.readout_[...] = rls.weights
        return error
