"""A lean per-step path through a fitted ESN at a fixed angle, for the twin's loop.

:meth:`esn.ESN.step` is pure and general: it allocates new arrays and goes through scipy's
sparse-matrix dispatch at every call, which costs tens of microseconds at N = 2065 — more than
the twin's whole budget. In the twin the angle input is constant, so its input term folds into
a constant vector once; the recurrent product then runs through scipy's compiled CSR kernel
into preallocated buffers. The arithmetic is that of :meth:`esn.ESN.step` (same terms, same
order of the leak), so the outputs agree to round-off; the readout is read from
``model.readout_`` at every step, so an in-place online adaptation is seen at once.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.sparse import _sparsetools

__all__ = ["FastESNStepper", "is_fast_steppable"]

_N_INPUTS = 2  # u = [pressure_mpa, theta_rad]
_FITTED = ("W_", "W_in_", "W_fb_", "readout_", "n_inputs_")
_PARAMS = ("leak_rate", "bias", "readout")


def is_fast_steppable(model: Any) -> bool:
    """Whether ``model`` is a fitted ESN this stepper understands (sparse W, dense state)."""
    return all(hasattr(model, a) for a in _FITTED + _PARAMS) and hasattr(model.W_, "indptr")


class FastESNStepper:
    """Steps one fitted :class:`esn.ESN` on inputs ``[pressure, theta_rad]`` with theta fixed.

    The state lives inside two alternating feature buffers ``z = [1?; u; x]``, so the readout
    is one contiguous matrix-vector product ``readout_ @ z`` and nothing is allocated per step.

    Parameters
    ----------
    model : esn.ESN
        Fitted with two inputs (pressure, angle in rad).
    theta_rad : float
        The fixed angle input.

    Attributes
    ----------
    y : ndarray, shape (n_out,)
        Output of the last step (fed back when the model has feedback); reused by the next step.
    """

    def __init__(self, model: Any, theta_rad: float) -> None:
        if model.n_inputs_ != _N_INPUTS:
            raise ValueError(
                f"the model must have {_N_INPUTS} inputs [pressure_mpa, theta_rad], "
                f"got {model.n_inputs_}"
            )
        self.model = model
        dtype = model.W_in_.dtype
        W = model.W_
        self._n = W.shape[0]
        self._csr = (W.indptr, W.indices, W.data.astype(dtype, copy=False))
        # the pressure column, the feedback columns and the constant (angle and bias inputs)
        # side by side: one dense product [w_p | W_fb | const] @ [p; y; 1] per step
        fb = model.W_fb_ if model.W_fb_ is not None else np.zeros((self._n, 0), dtype)
        const = model.W_in_[:, 1] * dtype.type(theta_rad)
        if model.bias:
            const = const + model.W_in_[:, _N_INPUTS]
        self._w_in = np.ascontiguousarray(np.column_stack([model.W_in_[:, 0], fb, const]),
                                          dtype)
        self._v = np.ones(self._w_in.shape[1], dtype=dtype)  # [pressure; y; 1]
        self.theta_rad = float(theta_rad)
        self._leak = float(model.leak_rate)
        self._head = int(model.readout == "1_u_x") + _N_INPUTS
        n_features = self._head + self._n
        if model.readout_.shape[1] != n_features:
            raise ValueError(
                f"readout_ has {model.readout_.shape[1]} columns, expected {n_features} "
                f"(readout={model.readout!r}, N={self._n})"
            )
        self._z = [np.zeros(n_features, dtype=dtype), np.zeros(n_features, dtype=dtype)]
        for z in self._z:
            z[self._head - 1] = theta_rad
            if self._head > _N_INPUTS:
                z[0] = 1.0
        self._pre = np.empty(self._n, dtype=dtype)
        self._tmp = np.empty(self._n, dtype=dtype)
        self.reset()

    def reset(self) -> None:
        """Back to the model's initial state (x = 0, y = 0)."""
        state = self.model.initial_state()
        self._cur = 0
        self._z[0][self._head :] = state.x
        self.y = np.array(state.y)

    def set_state(self, state: Any, *, last_pressure: float = 0.0) -> None:
        """Continue from ``state`` (the model's own state object, e.g. from ``warm_state``);
        ``last_pressure`` is the input of the step that produced it."""
        self._cur = 0
        self._z[0][self._head :] = state.x
        self._z[0][self._head - _N_INPUTS] = last_pressure
        self.y = np.array(state.y, dtype=self._v.dtype)

    @property
    def x(self) -> np.ndarray:
        """Reservoir state after the last step, shape (N,) (a view, overwritten by later steps)."""
        return self._z[self._cur][self._head :]

    @property
    def u(self) -> np.ndarray:
        """The input vector of the last step, [pressure, theta_rad] (a view)."""
        return self._z[self._cur][self._head - _N_INPUTS : self._head]

    def state(self) -> Any:
        """The current state as the model's own state object (copies, for ``model.features``)."""
        return type(self.model.initial_state())(self.x.copy(), self.y.copy())

    def step(self, pressure: float) -> np.ndarray:
        """One time step at ``pressure``; returns y (n_out,), a buffer reused by the next step."""
        head = self._head
        x_old = self._z[self._cur][head:]
        self._cur ^= 1
        z = self._z[self._cur]
        x = z[head:]
        pre, tmp, v = self._pre, self._tmp, self._v
        v[0] = pressure
        v[1:-1] = self.y[: v.size - 2]
        np.dot(self._w_in, v, out=pre)
        _sparsetools.csr_matvec(self._n, self._n, *self._csr, x_old, pre)
        if self._leak == 1.0:
            np.tanh(pre, out=x)
        else:
            np.tanh(pre, out=pre)
            np.multiply(pre, self._leak, out=x)
            np.multiply(x_old, 1.0 - self._leak, out=tmp)
            x += tmp
        z[head - _N_INPUTS] = pressure
        return np.dot(self.model.readout_, z, out=self.y)
