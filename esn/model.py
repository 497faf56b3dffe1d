"""The Echo State Network estimator: a leaky tanh reservoir with a ridge readout.

Update, for input u(n) (n_in,), reservoir state x(n) (N,) and output y(n) (n_out,)::

    x~(n) = tanh(W_in [u(n); 1?] + W x(n-1) + W_fb y(n-1))
    x(n)  = (1 - a) x(n-1) + a x~(n)
    y(n)  = readout_ @ z(n),   z(n) = [1?; u(n); x(n)]

Every sequence starts from :meth:`ESN.initial_state` (x = 0, y = 0). In :meth:`ESN.fit` the
feedback y(n-1) is the true previous target (teacher forcing); in :meth:`ESN.predict` and
:meth:`ESN.step` it is the model's own previous output (free running). A warm start
(:mod:`esn.warmstart`) teacher-forces the first K steps on measured outputs, then runs free:
``predict(X, warmup=Y_measured_first_K)``, or :meth:`ESN.warm_state` for stepping. Without
feedback the outputs never enter the reservoir, and a warm start only copies the K measured
values into the prediction.

The sequences of a call are run together as the columns of one (N, B) block, longest first, so
the recurrent update is one sparse matrix times a dense block per time step (see
:class:`esn.sequences.SequenceBatch`).
"""

from __future__ import annotations

import copy
import logging
from collections.abc import Iterator, Sequence
from typing import NamedTuple, Self

import numpy as np

from esn.estimator import ParamsMixin, RegressorMixin, check_is_fitted
from esn.reservoir import make_weights
from esn.ridge import RidgeAccumulator
from esn.sequences import SequenceBatch, as_inputs, as_sequences, check_pairs
from esn.spmv import CSRKernel
from esn.warmstart import check_warmup, fill_warmup

__all__ = ["ESN", "ESNState"]

log = logging.getLogger(__name__)

_CHUNK_ELEMENTS = 4_000_000  # feature rows materialised at once: T_chunk * B * F <= this
_READOUTS = ("u_x", "1_u_x")
_DTYPES = ("float64", "float32")


class ESNState(NamedTuple):
    """What one time step needs from the past.

    Attributes
    ----------
    x : ndarray (N,)
        Reservoir state x(n).
    y : ndarray (n_out,)
        Last output y(n), fed back at the next step when ``feedback_scaling != 0``.
    """

    x: np.ndarray
    y: np.ndarray


class ESN(ParamsMixin, RegressorMixin):
    """Echo State Network regressor for many sequences of different lengths.

    Parameters
    ----------
    n_reservoir : int
        Number of reservoir units N, >= 1.
    spectral_radius : float
        Spectral radius the random recurrent matrix is rescaled to, >= 0.
    sparsity : float
        Fraction of zero entries of W, in [0, 1) (0.97 keeps 3 % of the N^2 weights).
    input_scaling : float
        Input weights are uniform in [-input_scaling, input_scaling].
    feedback_scaling : float
        Feedback weights are uniform in [-feedback_scaling, feedback_scaling]; 0 disables
        output feedback.
    leak_rate : float
        Leaking rate a, in (0, 1].
    ridge : float
        Ridge (Tikhonov) regularisation of the readout, >= 0.
    bias : bool
        Feed a constant 1 into the reservoir through its own input weight column.
    readout : {"u_x", "1_u_x"}
        Readout features: [u; x] (N + n_in weights per output) or [1; u; x].
    washout : int
        Time steps at the start of each sequence left out of the readout fit, >= 0.
    seed : int
        Seed of all random weights.
    dtype : {"float64", "float32"}
        Precision of the weights and states (the readout is solved in float64).

    Attributes
    ----------
    readout_ : ndarray (n_out, n_features)
        Trained readout; ``y = readout_ @ features(state, u)``. May be replaced (e.g. by an
        online RLS update) as long as the shape is kept.
    W_ : scipy.sparse.csr_array (N, N)
        Recurrent weights.
    W_in_ : ndarray (N, n_in + bias)
        Input weights (last column for the bias input when ``bias``).
    W_fb_ : ndarray (N, n_out) or None
        Feedback weights, None without feedback.
    raw_spectral_radius_ : float
        Spectral radius of W before rescaling (0 means a nilpotent draw, left unscaled).
    n_inputs_, n_outputs_, n_features_ : int

    Examples
    --------
    Inverse use is the same estimator fitted the other way round (output -> input):

    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> p = [rng.uniform(0.1, 0.6, (30, 1)) for _ in range(4)]      # pressure, MPa
    >>> tip = [np.cumsum(q, axis=0) * 0.1 for q in p]               # a response with memory
    >>> forward = ESN(n_reservoir=50, ridge=1e-6).fit(p, tip)
    >>> inverse = ESN(n_reservoir=50, ridge=1e-6).fit(tip, p)       # tip -> pressure
    >>> len(inverse.predict(tip)), inverse.predict(tip)[0].shape
    (4, (30, 1))
    """

    def __init__(
        self,
        *,
        n_reservoir: int = 100,
        spectral_radius: float = 0.95,
        sparsity: float = 0.97,
        input_scaling: float = 1.0,
        feedback_scaling: float = 0.0,
        leak_rate: float = 1.0,
        ridge: float = 0.1,
        bias: bool = False,
        readout: str = "u_x",
        washout: int = 0,
        seed: int = 42,
        dtype: str = "float64",
    ) -> None:
        self.n_reservoir = n_reservoir
        self.spectral_radius = spectral_radius
        self.sparsity = sparsity
        self.input_scaling = input_scaling
        self.feedback_scaling = feedback_scaling
        self.leak_rate = leak_rate
        self.ridge = ridge
        self.bias = bias
        self.readout = readout
        self.washout = washout
        self.seed = seed
        self.dtype = dtype

    # ------------------------------------------------------------------ validation
    def _check_params(self) -> np.dtype:
        def bad(name: str, allowed: str) -> ValueError:
            return ValueError(f"{name} must be {allowed}, got {getattr(self, name)!r}")

        def is_int(v: object) -> bool:
            return isinstance(v, int | np.integer) and not isinstance(v, bool)

        if not is_int(self.n_reservoir) or self.n_reservoir < 1:
            raise bad("n_reservoir", "an integer >= 1")
        for name in ("spectral_radius", "input_scaling", "feedback_scaling", "ridge"):
            v = getattr(self, name)
            if not (isinstance(v, int | float | np.number) and np.isfinite(v) and v >= 0):
                raise bad(name, "a finite number >= 0")
        if not 0.0 <= self.sparsity < 1.0:
            raise bad("sparsity", "in [0, 1)")
        if not 0.0 < self.leak_rate <= 1.0:
            raise bad("leak_rate", "in (0, 1]")
        if self.readout not in _READOUTS:
            raise bad("readout", f"one of {_READOUTS}")
        if not is_int(self.washout) or self.washout < 0:
            raise bad("washout", "an integer >= 0")
        if not is_int(self.seed):
            raise bad("seed", "an integer")
        if str(np.dtype(self.dtype)) not in _DTYPES:
            raise bad("dtype", f"one of {_DTYPES}")
        return np.dtype(self.dtype)

    @property
    def _n_head(self) -> int:
        """Features before the reservoir state: the optional constant and the inputs."""
        return int(self.readout == "1_u_x") + self.n_inputs_

    # ------------------------------------------------------------------ fitting
    def fit(
        self,
        X_list: np.ndarray | Sequence[np.ndarray],
        Y_list: np.ndarray | Sequence[np.ndarray],
    ) -> Self:
        """Draw the reservoir and train the readout by ridge regression.

        Parameters
        ----------
        X_list : (T, n_in) array or list of (T_i, n_in) arrays
            Input sequences (a single array is one sequence).
        Y_list : (T, n_out) array or list of (T_i, n_out) arrays
            Target sequences, the same lengths as the inputs.

        Returns
        -------
        self
        """
        X, Y = self._draw(X_list, Y_list)
        acc = RidgeAccumulator(self.n_features_, self.n_outputs_)
        for _, _, _, Z, targets in self._teacher_forced(X, Y):
            acc.add(Z.reshape(-1, self.n_features_), targets.reshape(-1, self.n_outputs_))
        if acc.n_rows == 0:
            raise ValueError(
                f"washout={self.washout} leaves no training steps: the longest sequence has "
                f"{max(len(y) for y in Y)} steps"
            )
        self.readout_ = acc.solve(self.ridge).astype(self.W_in_.dtype)
        log.debug("fitted ESN N=%d on %d rows", self.n_reservoir, acc.n_rows)
        return self

    def _draw(
        self, X_list: np.ndarray | Sequence[np.ndarray], Y_list: np.ndarray | Sequence[np.ndarray],
    ) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Check the parameters and the data, draw the weights; returns the sequences."""
        dtype = self._check_params()
        X = as_sequences(X_list, "X_list", dtype)
        Y = as_sequences(Y_list, "Y_list", dtype)
        check_pairs(X, Y)
        self.n_inputs_ = X[0].shape[1]
        self.n_outputs_ = Y[0].shape[1]
        w = make_weights(
            n_reservoir=self.n_reservoir, n_inputs=self.n_inputs_, n_outputs=self.n_outputs_,
            spectral_radius=self.spectral_radius, sparsity=self.sparsity,
            input_scaling=self.input_scaling, feedback_scaling=self.feedback_scaling,
            bias=self.bias, seed=self.seed, dtype=dtype,
        )
        self.W_, self.W_in_, self.W_fb_ = w.W, w.W_in, w.W_fb
        self.raw_spectral_radius_ = w.raw_spectral_radius
        self.n_features_ = self._n_head + self.n_reservoir
        return X, Y

    def _teacher_forced(
        self, X: list[np.ndarray], Y: list[np.ndarray], breaks: Sequence[int] = ()
    ) -> Iterator[tuple[SequenceBatch, int, int, np.ndarray, np.ndarray]]:
        """Run the training sequences teacher-forced, block by block (see :meth:`_run`).

        ``breaks``: time steps at which a block ends in any case.

        Yields
        ------
        batch : SequenceBatch
        t1 : int
            End of the block (time step).
        b : int
            Sequences running in the block (the first b batch columns).
        Z : (steps, b, n_features) features of the block's steps after the washout
        targets : (steps, b, n_out) their targets
        """
        batch = SequenceBatch([len(x) for x in X])
        targets = batch.pad(Y)
        teacher = batch.pad(Y, shift=1) if self.W_fb_ is not None else None
        for t0, t1, b, Z, _ in self._run(batch, batch.pad(X), teacher, breaks=breaks):
            skip = min(max(0, self.washout - t0), t1 - t0)  # washout steps in this block
            yield batch, t1, b, Z[skip:], targets[t0 + skip : t1, :b]

    def normal_equations(
        self, X_list: Sequence[np.ndarray], Y_list: Sequence[np.ndarray],
        groups: Sequence[int], checkpoints: Sequence[int] = (),
    ) -> Iterator[tuple[int, list[list]]]:
        """Draw the weights as :meth:`fit` does; yield the readout's normal equations per group.

        Lets a cross-validation run the reservoir once for all folds: the readout of a fold
        solves ``(sum of ZZ over its training groups + ridge I) W^T = (sum of YZ)^T``, which
        is :meth:`fit`'s readout on those sequences. The equations are additive over time
        steps too, so they are also yielded part-way (a cheap early estimate for pruning).
        The weights stay drawn; ``readout_`` is not set.

        Parameters
        ----------
        X_list, Y_list : lists of (T_i, n_in) / (T_i, n_out) arrays
        groups : sequence of int
            Group index in [0, n_groups) of each sequence.
        checkpoints : sequence of int
            Time steps after which to yield too.

        Yields
        ------
        steps : int
            Time steps of every sequence run so far (the last yield: all).
        equations : list, per group, of [ZZ (F, F), YZ (n_out, F), YY (n_out,), rows]
            float64 sums over the steps after the washout (YY: of the squared targets); the
            same arrays every yield, updated in place as the run goes on.
        """
        groups = np.asarray(groups)
        X, Y = self._draw(X_list, Y_list)
        if groups.shape != (len(X),) or groups.min() < 0:
            raise ValueError(f"groups must give a group index >= 0 for each of the {len(X)} "
                             f"sequences, got {groups.tolist()}")
        F, n_out = self.n_features_, self.n_outputs_
        out = [[np.zeros((F, F)), np.zeros((n_out, F)), np.zeros(n_out), 0]
               for _ in range(groups.max() + 1)]
        pending = sorted(checkpoints)
        for batch, t1, b, Z, targets in self._teacher_forced(X, Y, pending):
            for col in range(b):
                g = out[groups[batch.order[col]]]
                z = Z[:, col].astype(np.float64)
                y = targets[:, col].astype(np.float64)
                g[0] += z.T @ z
                g[1] += y.T @ z
                g[2] += np.sum(y * y, axis=0)
                g[3] += len(z)
            if pending and t1 >= pending[0] and t1 < batch.t_max:
                pending = [c for c in pending if c > t1]
                yield t1, out
        yield batch.t_max, out

    # ------------------------------------------------------------------ batch running
    def _run(
        self, batch: SequenceBatch, U: np.ndarray, teacher: np.ndarray | None,
        warm: tuple[np.ndarray, np.ndarray] | None = None, breaks: Sequence[int] = (),
    ) -> Iterator[tuple[int, int, int, np.ndarray, np.ndarray | None]]:
        """Run all sequences of ``batch`` through the reservoir, block by block in time.

        Within a block the same ``b`` sequences are running, so the reservoir drive of the
        whole block is one matrix product, laid out (steps, N, b) so that each time step
        works in place on a contiguous (N, b) slice that then holds the new states.

        Parameters
        ----------
        U : (T_max, B, n_in) padded inputs
        teacher : (T_max, B, n_out) padded previous targets, or None. With feedback weights
            and no teacher the model runs free (its own outputs are fed back).
        warm : (Y_meas (T_max, B, n_out) padded warm-up outputs, K (B,) their lengths), or
            None. When free running, column j feeds back Y_meas instead of its own output
            for its first K[j] steps.
        breaks : time steps at which a block ends in any case.

        Yields
        ------
        t0, t1, b : the block's time steps and running sequences (the first b columns)
        Z : (t1 - t0, b, n_features) features
        Y : (t1 - t0, b, n_out) free-running outputs, or None when not free running
        """
        dtype = self.W_in_.dtype
        head, n_in, n_out = self._n_head, self.n_inputs_, self.n_outputs_
        free = self.W_fb_ is not None and teacher is None
        k_max = 0 if warm is None else int(warm[1].max(initial=0))
        kernel = self._kernel()
        W_u = self.W_in_[:, :n_in]
        X = np.zeros((self.n_reservoir, U.shape[1]), dtype=dtype)  # state, columns = sequences
        y_prev = np.zeros((n_out, U.shape[1]), dtype=dtype)
        max_steps = max(1, _CHUNK_ELEMENTS // (U.shape[1] * self.n_features_))
        for t0, t1, b in _split(batch.segments(max_steps), breaks):
            X = np.ascontiguousarray(X[:, :b])
            u = U[t0:t1, :b]
            S = W_u @ u.transpose(0, 2, 1)  # drive (steps, N, b); becomes the states
            if self.bias:
                S += self.W_in_[:, n_in, None]
            if teacher is not None and self.W_fb_ is not None:
                S += self.W_fb_ @ teacher[t0:t1, :b].transpose(0, 2, 1)
            Z = np.empty((t1 - t0, b, self.n_features_), dtype=dtype)
            Z[..., head - n_in : head] = u
            if head > n_in:
                Z[..., 0] = 1.0
            Y = None
            if free:
                y_prev = np.ascontiguousarray(y_prev[:, :b])
                y_head = Z[..., :head] @ self.readout_[:, :head].T
                R_x = self.readout_[:, head:]
                Y = np.empty((t1 - t0, b, n_out), dtype=dtype)
            for k in range(t1 - t0):
                pre = S[k]
                kernel.add_matmat(X, pre)
                if free:
                    pre += self.W_fb_ @ y_prev
                X = self._leak(X, pre)
                if free:
                    y_prev = R_x @ X
                    y_prev += y_head[k].T
                    if warm is not None and t0 + k < k_max:
                        forced = warm[1][:b] > t0 + k
                        y_prev[:, forced] = warm[0][t0 + k, :b][forced].T
                    Y[k] = y_prev.T
            Z[..., head:] = S.transpose(0, 2, 1)
            yield t0, t1, b, Z, Y

    def astype(self, dtype: str) -> Self:
        """A copy of this fitted model that computes in ``dtype`` ("float64" or "float32").

        The weights and the readout are cast; the readout keeps the values solved (in float64)
        at fit time. float32 steps ~1.3x faster in the twin (benchmarks/RESULTS.md) and moves
        the tip by ~1e-4 mm.
        """
        check_is_fitted(self, "readout_")
        out = copy.copy(self)
        out.__dict__.pop("_csr_kernel", None)
        out.dtype = str(np.dtype(dtype))
        out._check_params()
        for name in ("W_", "W_in_", "W_fb_", "readout_"):
            value = getattr(self, name)
            if value is not None:
                setattr(out, name, value.astype(out.dtype))
        return out

    def _kernel(self) -> CSRKernel:
        """The product kernel of ``W_``, rebuilt if ``W_`` was replaced."""
        kernel = self.__dict__.get("_csr_kernel")
        if kernel is None or kernel.source is not self.W_:
            kernel = self._csr_kernel = CSRKernel(self.W_)
        return kernel

    def _leak(self, x: np.ndarray, pre: np.ndarray) -> np.ndarray:
        """x(n) from x(n-1) and the tanh argument ``pre`` (overwritten)."""
        np.tanh(pre, out=pre)
        a = self.leak_rate
        if a == 1.0:
            return pre
        pre *= a
        pre += (1.0 - a) * x
        return pre

    # ------------------------------------------------------------------ prediction
    def predict(
        self, X_list: np.ndarray | Sequence[np.ndarray], *,
        warmup: np.ndarray | Sequence[np.ndarray] | None = None,
    ) -> list[np.ndarray]:
        """Predicted outputs, free running, each sequence from :meth:`initial_state`.

        Parameters
        ----------
        X_list : (T, n_in) array or list of (T_i, n_in) arrays
        warmup : list of (K_i, n_out) arrays, optional
            Measured outputs of the first K_i steps of each sequence: fed back instead of the
            model's own for those steps (teacher forcing), then the model runs free. See
            :mod:`esn.warmstart`.

        Returns
        -------
        list of (T_i, n_out) arrays (one per sequence, also for a single array input); with a
        warm-up the first K_i rows are the warm-up values
        """
        check_is_fitted(self, "readout_")
        X = self._inputs(X_list)
        dtype = self.readout_.dtype
        W = check_warmup(warmup, [len(x) for x in X], self.n_outputs_, dtype)
        batch = SequenceBatch([len(x) for x in X])
        warm = None
        if W is not None and self.W_fb_ is not None:
            warm = (batch.pad(W), np.array([len(W[i]) for i in batch.order]))
        out = np.zeros((batch.t_max, len(X), self.n_outputs_), dtype=dtype)
        for t0, t1, b, Z, Y in self._run(batch, batch.pad(X), None, warm):
            out[t0:t1, :b] = Y if Y is not None else Z @ self.readout_.T
        return fill_warmup(batch.unpad(out), W)

    def _inputs(self, X_list: np.ndarray | Sequence[np.ndarray]) -> list[np.ndarray]:
        return as_inputs(X_list, self.n_inputs_, self.W_in_.dtype)


    # ------------------------------------------------------------------ online use
    def initial_state(self) -> ESNState:
        """The state every sequence starts from: x = 0, y = 0 (a new object each call)."""
        check_is_fitted(self, "readout_")
        dtype = self.readout_.dtype
        return ESNState(np.zeros(self.n_reservoir, dtype), np.zeros(self.n_outputs_, dtype))

    def warm_state(self, u_warm: np.ndarray, y_warm: np.ndarray) -> ESNState:
        """The state after a teacher-forced warm-up on K measured steps.

        Stepping on from it with :meth:`step` reproduces ``predict(X, warmup=[y_warm])`` from
        step K on.

        Parameters
        ----------
        u_warm : (K, n_in) array
            Inputs of the first K steps.
        y_warm : (K, n_out) array
            Measured outputs of the same steps.

        Returns
        -------
        ESNState
            x(K-1) driven by the inputs and the measured feedback; y = y_warm[K-1] (the
            initial state when K = 0).
        """
        state = self.initial_state()
        dtype = self.readout_.dtype
        u_warm = np.asarray(u_warm, dtype=dtype).reshape(-1, self.n_inputs_)
        (y_warm,) = check_warmup([y_warm], [len(u_warm)], self.n_outputs_, dtype)
        if len(y_warm) != len(u_warm):
            raise ValueError(
                f"u_warm has {len(u_warm)} steps but y_warm has {len(y_warm)}; give the inputs "
                "and the measured outputs of the same warm-up steps"
            )
        for u, y in zip(u_warm, y_warm, strict=True):
            state = ESNState(self.step(state, u)[0].x, y.copy())
        return state

    def step(self, state: ESNState, u: np.ndarray) -> tuple[ESNState, np.ndarray]:
        """One free-running time step; ``state`` is not modified.

        Parameters
        ----------
        state : ESNState
            State after the previous step (or :meth:`initial_state`).
        u : array (n_in,)
            Input u(n).

        Returns
        -------
        state : ESNState
            New state (x(n), y(n)).
        y : ndarray (n_out,)
            Output y(n) (the same array as ``state.y``).
        """
        check_is_fitted(self, "readout_")
        u = np.asarray(u, dtype=self.W_in_.dtype)
        n_in = self.n_inputs_
        pre = self.W_in_[:, :n_in] @ u
        self._kernel().add_matvec(state.x, pre)
        if self.bias:
            pre += self.W_in_[:, n_in]
        if self.W_fb_ is not None:
            pre += self.W_fb_ @ state.y
        x = self._leak(state.x, pre)
        head = self._n_head
        R = self.readout_
        y = R[:, head:] @ x
        y += R[:, head - n_in : head] @ u
        if head > n_in:
            y += R[:, 0]
        return ESNState(x, y), y

    def features(self, state: ESNState, u: np.ndarray) -> np.ndarray:
        """Readout input z = [1?; u; x] for the state returned by ``step(., u)``.

        ``model.readout_ @ model.features(state, u)`` equals the ``y`` of that step.

        Returns
        -------
        ndarray (n_features,)
        """
        check_is_fitted(self, "readout_")
        parts = [np.ones(1)] if self.readout == "1_u_x" else []
        parts += [np.asarray(u, dtype=self.readout_.dtype).ravel(), state.x]
        return np.concatenate(parts).astype(self.readout_.dtype, copy=False)


def _split(segments: list[tuple[int, int, int]], breaks: Sequence[int]
           ) -> list[tuple[int, int, int]]:
    """The blocks ``(t0, t1, b)`` cut at every time step of ``breaks``."""
    out = []
    for t0, t1, b in segments:
        cuts = [t0, *sorted(c for c in breaks if t0 < c < t1), t1]
        out += [(a, z, b) for a, z in zip(cuts[:-1], cuts[1:], strict=True)]
    return out
