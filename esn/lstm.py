"""The LSTM comparator of the source study, with its protocols made explicit.

Same estimator interface as the ESN (``fit`` / ``predict`` on lists of ``(T_i, n_in)`` and
``(T_i, n_out)`` sequences of different lengths), but torch-based, so it is imported from here
and not from :mod:`esn`.

Protocols (``protocol=``)
-------------------------
``"A"`` — the study's trial 2, a ONE-STEP-AHEAD predictor.
    Every irregular sequence is resampled linearly onto a uniform grid of spacing ``dt_s``;
    inputs and outputs are min-max scaled with ranges of the training sequences; at grid step
    ``k`` the network sees the flattened window ``[u(k-5), y(k-5), ..., u(k-1), y(k-1), u(k)]``
    (``lookback = 5``) as ONE time step, and a single LSTM layer of 512 units + dense layer
    returns ``y(k)``. Adam, learning rate 0.01, batch size 1, 500 epochs. Predictions on the
    grid are mapped back to the original step times by linear interpolation. At test time the
    window holds the TRUE past outputs, so :meth:`LSTMRegressor.predict` needs them:
    ``predict(X_list, times, y_true_past=Y_list)``. Because the true outputs are interpolated
    between measured steps, a grid point between steps ``n`` and ``n+1`` already carries part of
    ``y(n+1)`` in its "past" whenever ``dt_s`` is shorter than the step interval.
``"A-free"`` — the same network and training, run closed loop.
    The window holds the network's own previous predictions; before the first step the history
    is the first input and the mean initial output of the training sequences (``y_start_``).
    This is the fair comparison with a free-running ESN. A and A-free train identically, so a
    fitted model may switch between them with ``set_params(protocol=...)``.
``"B"`` — the study's trial 1: raw irregular steps, no resampling, no output feedback.
    Six stacked LSTM layers of 512, 256, 128, 64, 32, 8 units + dense layer run along each
    sequence; the input at step ``n`` is ``[u(n), t(n) - t(n-1)]`` (the hold time in s, 0 at the
    first step), min-max scaled like A.

As in the study, ``per_axis=True`` trains one independent network per output column;
the window of axis ``j`` then holds only the past of ``y_j``. With ``u = [pressure, theta]``
this gives 5 * (2 + 1) + 2 = 17 features and 4*512*(17+512+1) + 513 = 1,085,953 trainable
weights per axis, the study's count (see :mod:`esn.lstm_net` for the bias convention). Note
that with one time step per sample the LSTM of protocol A starts every sample from zero
states: the recurrent kernel (4*512*512 = 1,048,576 weights) multiplies zeros and the forget
gate (512*17 + 512 = 9,216) multiplies a zero cell, so only 28,161 of the 1,085,953 weights
(input, cell and output gates + dense) influence the output — a gated one-hidden-layer
network on the window.

>>> import numpy as np
>>> t = np.arange(30.0); u = np.sin(t / 3)[:, None]; y = np.cos(t / 3)[:, None]
>>> m = LSTMRegressor("A", hidden_sizes=(8,), epochs=2, seed=0).fit([u], [y], times=[t])
>>> m.predict([u], times=[t], y_true_past=[y])[0].shape
(30, 1)
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Self

import numpy as np
import torch
from tqdm.auto import tqdm

from esn.estimator import ParamsMixin, check_is_fitted
from esn.lstm_data import (
    MinMaxScaler,
    Seq,
    as_sequences,
    interpolate,
    lagged_features,
    uniform_grid,
)
from esn.lstm_io import read_lstm, save_lstm
from esn.lstm_net import GroupedNetworks, LSTMStack, n_trainable
from esn.warmstart import check_warmup, fill_warmup

__all__ = ["LSTMRegressor", "PROTOCOLS"]

logger = logging.getLogger(__name__)

PROTOCOLS = ("A", "A-free", "B")
_DEFAULT_HIDDEN = {"window": (512,), "sequence": (512, 256, 128, 64, 32, 8)}
_ADAM_EPS = 1e-7  # Keras's default (torch's is 1e-8)


def _architecture(protocol: str) -> str:
    if protocol not in PROTOCOLS:
        raise ValueError(f"protocol must be one of {PROTOCOLS}, got {protocol!r}")
    return "sequence" if protocol == "B" else "window"


@contextmanager
def _torch_settings(n_threads: int | None) -> Iterator[None]:
    """Deterministic algorithms (and optionally a thread count) for the duration of a call."""
    deterministic, threads = torch.are_deterministic_algorithms_enabled(), torch.get_num_threads()
    torch.use_deterministic_algorithms(True)
    if n_threads is not None:
        torch.set_num_threads(n_threads)
    try:
        yield
    finally:
        torch.use_deterministic_algorithms(deterministic)
        torch.set_num_threads(threads)


class LSTMRegressor(ParamsMixin):
    """LSTM surrogate with the source study's protocols A, A-free and B.

    Parameters
    ----------
    protocol : {"A", "A-free", "B"}
        How data are prepared and how predictions use the past (module docstring).
    hidden_sizes : tuple of int, optional
        Units per LSTM layer; default (512,) for A / A-free, (512, 256, 128, 64, 32, 8) for B.
    lookback : int
        Previous grid steps in the window (A / A-free), >= 1.
    dt_s : float, optional
        Grid spacing in s (A / A-free); default the median step interval of the training data.
    per_axis : bool
        One network per output column (the study) instead of one for all.
    learning_rate : float
        Adam step size, > 0.
    batch_size : int
        Samples per update (A: windows, B: sequences), >= 1.
    epochs : int
        Maximum passes over the training data, >= 1.
    validation_fraction : float
        Share of the sequences held out for early stopping, in [0, 1); 0 trains all epochs.
    patience : int
        Epochs without a better validation loss before a network stops, >= 1.
    seed : int
        Seeds the validation split, the initial weights and the shuffling.
    n_threads : int, optional
        torch threads during fit / predict (restored afterwards); default: leave as is.
    progress : bool
        Show a progress bar over the epochs.

    Attributes
    ----------
    net_ : GroupedNetworks
        The trained networks, one per entry of ``groups_``.
    groups_ : list of list of int
        Output columns of each network.
    x_scaler_, y_scaler_ : MinMaxScaler
        Ranges of the training sequences (inputs; B adds the hold time as a last column).
    y_start_ : (n_out,) array
        Mean first output of the training sequences, the assumed output before a start.
    dt_s_ : float
        Grid spacing used (s).
    validation_sequences_ : list of int
        Indices of the sequences held out for early stopping.
    history_ : dict
        Per epoch: ``train_loss`` and ``val_loss`` (summed over networks, scaled MSE).
    best_epoch_ : list of int
        Per network, the epoch whose weights were kept (last epoch without validation).
    """

    def __init__(
        self,
        protocol: str = "A",
        *,
        hidden_sizes: tuple[int, ...] | None = None,
        lookback: int = 5,
        dt_s: float | None = None,
        per_axis: bool = True,
        learning_rate: float = 0.01,
        batch_size: int = 1,
        epochs: int = 500,
        validation_fraction: float = 0.0,
        patience: int = 20,
        seed: int = 42,
        n_threads: int | None = None,
        progress: bool = False,
    ) -> None:
        self.protocol = protocol
        self.hidden_sizes = hidden_sizes
        self.lookback = lookback
        self.dt_s = dt_s
        self.per_axis = per_axis
        self.learning_rate = learning_rate
        self.batch_size = batch_size
        self.epochs = epochs
        self.validation_fraction = validation_fraction
        self.patience = patience
        self.seed = seed
        self.n_threads = n_threads
        self.progress = progress

    # ------------------------------------------------------------------ validation
    def _check_params(self) -> None:
        _architecture(self.protocol)
        checks = {
            "lookback": (self.lookback, self.lookback >= 1, ">= 1"),
            "learning_rate": (self.learning_rate, self.learning_rate > 0, "> 0"),
            "batch_size": (self.batch_size, self.batch_size >= 1, ">= 1"),
            "epochs": (self.epochs, self.epochs >= 1, ">= 1"),
            "validation_fraction": (
                self.validation_fraction,
                0 <= self.validation_fraction < 1,
                "in [0, 1)",
            ),
            "patience": (self.patience, self.patience >= 1, ">= 1"),
            "dt_s": (self.dt_s, self.dt_s is None or self.dt_s > 0, "> 0 s or None"),
        }
        if self.hidden_sizes is not None:
            ok = len(self.hidden_sizes) > 0 and all(int(h) >= 1 for h in self.hidden_sizes)
            checks["hidden_sizes"] = (self.hidden_sizes, ok, "a non-empty tuple of ints >= 1")
        for name, (value, ok, allowed) in checks.items():
            if not ok:
                raise ValueError(f"{name} must be {allowed}, got {value!r}")

    # ------------------------------------------------------------------ encoding
    def _window_inputs(self, t: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Grid (K,) and scaled grid inputs (K, n_in)."""
        grid = uniform_grid(t, self.dt_s_)
        return grid, self.x_scaler_.transform(interpolate(t, u, grid))

    def _encode(self, seqs: Sequence[Seq]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Training tensors: inputs (N, T, G|1, F), targets (N, T, n_out), mask (N, T)."""
        y_pad = self.y_scaler_.transform(self.y_start_[None])[0]
        if self.architecture_ == "window":
            xs, ys = [], []
            for t, u, y in seqs:
                grid, us = self._window_inputs(t, u)
                y_s = self.y_scaler_.transform(interpolate(t, y, grid))
                groups = [
                    lagged_features(
                        us, y_s[:, g], lookback=self.lookback, u_pad=us[0], y_pad=y_pad[g]
                    )
                    for g in self.groups_
                ]
                xs.append(np.stack(groups, axis=1))
                ys.append(y_s)
            x = np.concatenate(xs)[:, None]
            y = np.concatenate(ys)[:, None]
            return _f32(x), _f32(y), torch.ones(y.shape[:2])
        feats = [self._sequence_inputs(t, u) for t, u, _ in seqs]
        t_max = max(len(f) for f in feats)
        x = np.zeros((len(seqs), t_max, 1, feats[0].shape[1]))
        y = np.zeros((len(seqs), t_max, self.n_out_))
        mask = np.zeros((len(seqs), t_max))
        for i, (f, (_, _, y_raw)) in enumerate(zip(feats, seqs, strict=True)):
            x[i, : len(f), 0] = f
            if y_raw is not None:
                y[i, : len(f)] = self.y_scaler_.transform(y_raw)
            mask[i, : len(f)] = 1.0
        return _f32(x), _f32(y), _f32(mask)

    @staticmethod
    def _raw_sequence_features(t: np.ndarray, u: np.ndarray) -> np.ndarray:
        return np.hstack([u, np.diff(t, prepend=t[0])[:, None]])

    def _sequence_inputs(self, t: np.ndarray, u: np.ndarray) -> np.ndarray:
        return self.x_scaler_.transform(self._raw_sequence_features(t, u))

    # ------------------------------------------------------------------ fit
    def fit(
        self,
        X_list: Any,
        Y_list: Any,
        times: Any = None,
        *,
        callback: Callable[[int, dict[str, float | None]], None] | None = None,
    ) -> Self:
        """Train on sequences.

        Parameters
        ----------
        X_list : list of (T_i, n_in) arrays
            Inputs per sequence (e.g. pressure in MPa, theta in rad).
        Y_list : list of (T_i, n_out) arrays
            Outputs per sequence (e.g. tip x, y, z in mm).
        times : list of (T_i,) arrays, optional
            Step times in s, strictly increasing; default the step index.
        callback : callable, optional
            Called after every epoch as ``callback(epoch, logs)`` with ``logs`` holding
            ``train_loss`` and ``val_loss``; the model can already predict at that point.

        Returns
        -------
        self
        """
        self._check_params()
        seqs = as_sequences(X_list, Y_list, times)
        self.architecture_ = _architecture(self.protocol)
        self.validation_sequences_ = self._split(len(seqs))
        train = [s for i, s in enumerate(seqs) if i not in self.validation_sequences_]
        val = [seqs[i] for i in self.validation_sequences_]
        self.n_in_, self.n_out_ = train[0][1].shape[1], train[0][2].shape[1]
        n_out = self.n_out_
        self.groups_ = [[j] for j in range(n_out)] if self.per_axis else [list(range(n_out))]
        self.hidden_sizes_ = tuple(self.hidden_sizes or _DEFAULT_HIDDEN[self.architecture_])
        self.dt_s_ = float(
            self.dt_s or np.median(np.concatenate([np.diff(t) for t, _, _ in train]))
        )
        raw_inputs = [
            u if self.architecture_ == "window" else self._raw_sequence_features(t, u)
            for t, u, _ in train
        ]
        self.x_scaler_ = MinMaxScaler.fit(raw_inputs)
        self.y_scaler_ = MinMaxScaler.fit([y for _, _, y in train])
        self.y_start_ = np.mean([y[0] for _, _, y in train], axis=0)
        with _torch_settings(self.n_threads):
            gen = torch.Generator().manual_seed(self.seed)
            data = self._encode(train)
            self.n_features_ = data[0].shape[-1]
            self.net_ = self._build_net(gen)
            self._train(data, self._encode(val) if val else None, gen, callback)
        logger.info(
            "LSTM protocol %s: %d network(s) of %d trainable weights, best epochs %s",
            self.protocol,
            len(self.groups_),
            n_trainable(self.net_.stacks[0]),
            self.best_epoch_,
        )
        return self

    def _build_net(self, gen: torch.Generator) -> GroupedNetworks:
        return GroupedNetworks(
            [LSTMStack(self.n_features_, self.hidden_sizes_, len(g), gen) for g in self.groups_]
        )

    def _split(self, n_seq: int) -> list[int]:
        if self.validation_fraction == 0:
            return []
        n_val = max(1, round(self.validation_fraction * n_seq))
        if n_val >= n_seq:
            raise ValueError(
                f"validation_fraction={self.validation_fraction!r} leaves no training sequence "
                f"out of {n_seq}"
            )
        perm = np.random.default_rng(self.seed).permutation(n_seq)
        return sorted(int(i) for i in perm[:n_val])

    def _group_losses(self, x: torch.Tensor, y: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """(G,) masked MSE per network, each averaged over its own output columns."""
        n_groups = len(self.groups_)
        err2 = (self.net_(x.expand(-1, -1, n_groups, -1)) - y) ** 2 * mask[..., None]
        per_output = err2.sum(dim=(0, 1)) / mask.sum()
        return torch.stack([per_output[g].mean() for g in self.groups_])

    def _train(
        self,
        data: tuple[torch.Tensor, ...],
        val: tuple[torch.Tensor, ...] | None,
        gen: torch.Generator,
        callback: Callable[[int, dict[str, float | None]], None] | None,
    ) -> None:
        params = [p for p in self.net_.parameters() if p.requires_grad]
        opt = torch.optim.Adam(params, lr=self.learning_rate, eps=_ADAM_EPS)
        n = len(data[0])
        n_groups = len(self.groups_)
        best = [float("inf")] * n_groups
        best_state: list[dict[str, torch.Tensor] | None] = [None] * n_groups
        self.best_epoch_ = [self.epochs - 1] * n_groups
        self.history_: dict[str, list[float | None]] = {"train_loss": [], "val_loss": []}
        for epoch in tqdm(range(self.epochs), disable=not self.progress, desc="LSTM epochs"):
            self.net_.train()
            total = 0.0
            for idx in torch.randperm(n, generator=gen).split(self.batch_size):
                loss = self._group_losses(*(d[idx] for d in data)).sum()
                opt.zero_grad()
                loss.backward()
                opt.step()
                total += loss.item() * len(idx)
            logs: dict[str, float | None] = {"train_loss": total / n, "val_loss": None}
            if val is not None:
                with torch.no_grad():
                    self.net_.eval()
                    val_losses = self._group_losses(*val).tolist()
                logs["val_loss"] = float(sum(val_losses))
                for g, v in enumerate(val_losses):
                    if v < best[g]:
                        best[g], self.best_epoch_[g] = v, epoch
                        best_state[g] = {
                            k: w.clone() for k, w in self.net_.stacks[g].state_dict().items()
                        }
            for key, value in logs.items():
                self.history_[key].append(value)
            if callback is not None:
                callback(epoch, logs)
            if val is not None and all(epoch - b >= self.patience for b in self.best_epoch_):
                break
        for stack, state in zip(self.net_.stacks, best_state, strict=True):
            if state is not None:
                stack.load_state_dict(state)
        self.net_.eval()

    # ------------------------------------------------------------------ predict
    def predict(
        self, X_list: Any, times: Any = None, *, y_true_past: Any = None, warmup: Any = None,
    ) -> list[np.ndarray]:
        """Predict the outputs at the given steps.

        Parameters
        ----------
        X_list : list of (T_i, n_in) arrays
            Inputs per sequence.
        times : list of (T_i,) arrays, optional
            Step times in s; default the step index.
        y_true_past : list of (T_i, n_out) arrays, optional
            The TRUE outputs: required by protocol ``"A"`` (one-step-ahead, the window holds
            them), refused by ``"A-free"`` and ``"B"``.
        warmup : list of (K_i, n_out) arrays, optional
            Measured outputs of the first K_i steps (:mod:`esn.warmstart`). ``"A-free"``
            feeds them back instead of its own predictions at the grid points up to step
            K_i - 1 (interpolated onto the grid), then runs free; ``"A"`` and ``"B"`` take no
            output from their own past, so for them the warm-up only fills the first rows.

        Returns
        -------
        list of (T_i, n_out) arrays
            Predicted outputs at the original step times; with a warm-up the first K_i rows
            are the warm-up values.
        """
        check_is_fitted(self, "net_")
        if _architecture(self.protocol) != self.architecture_:
            raise ValueError(
                f"protocol {self.protocol!r} cannot use a network trained as "
                f"{self.architecture_!r}; refit after changing between A/A-free and B"
            )
        if (self.protocol == "A") != (y_true_past is not None):
            raise ValueError(
                "protocol 'A' is one-step-ahead and needs y_true_past=Y_list (true outputs); "
                f"protocol {self.protocol!r} got y_true_past="
                f"{'given' if y_true_past is not None else 'None'}"
                + ("" if self.protocol == "A" else " but feeds back its own predictions")
            )
        seqs = as_sequences(X_list, y_true_past, times)
        for i, (_, u, _) in enumerate(seqs):
            if u.shape[1] != self.n_in_:
                raise ValueError(f"X_list[{i}] has {u.shape[1]} columns, expected {self.n_in_}")
        warm = check_warmup(warmup, [len(u) for _, u, _ in seqs], self.n_out_)
        return fill_warmup(self._predict(seqs, warm), warm)

    def _predict(self, seqs: Sequence[Seq], warm: list[np.ndarray] | None) -> list[np.ndarray]:
        with _torch_settings(self.n_threads), torch.no_grad():
            self.net_.eval()
            if self.protocol == "A-free":
                return self._free_run(seqs, warm)
            x, _, mask = self._encode(seqs)
            out = self.net_(x.expand(-1, -1, len(self.groups_), -1)).numpy().astype(float)
        if self.protocol == "B":
            return [
                self.y_scaler_.inverse_transform(o[m > 0])
                for o, m in zip(out, mask.numpy(), strict=True)
            ]
        preds, start = [], 0
        for t, _, _ in seqs:
            grid = uniform_grid(t, self.dt_s_)
            grid_pred = out[start : start + len(grid), 0]
            preds.append(interpolate(grid, self.y_scaler_.inverse_transform(grid_pred), t))
            start += len(grid)
        return preds

    def _free_run(self, seqs: Sequence[Seq], warm: list[np.ndarray] | None) -> list[np.ndarray]:
        """Closed loop on the grid: the window holds the network's own predictions (or, at
        the grid points of a warm-up, the measured outputs)."""
        grids, inputs = zip(*(self._window_inputs(t, u) for t, u, _ in seqs), strict=True)
        k_max = max(len(g) for g in grids)
        forced = torch.zeros(len(seqs), k_max, dtype=torch.bool)
        measured = torch.zeros(len(seqs), k_max, self.n_out_)
        for i, ((t, _, _), grid) in enumerate(zip(seqs, grids, strict=True)):
            if warm is not None and len(warm[i]):
                k = int(np.searchsorted(grid, t[len(warm[i]) - 1], side="right"))
                y_grid = interpolate(t[: len(warm[i])], warm[i], grid[:k])
                measured[i, :k] = _f32(self.y_scaler_.transform(y_grid))
                forced[i, :k] = True
        u_all = np.stack([np.vstack([u, np.repeat(u[-1:], k_max - len(u), 0)]) for u in inputs])
        u_all = _f32(u_all)  # (S, K, n_in), last input held past a sequence's end
        y_pad = _f32(self.y_scaler_.transform(self.y_start_[None])[0])
        hist = torch.cat([u_all[:, :1], y_pad.expand(len(seqs), 1, -1)], dim=-1)
        hist = hist.expand(-1, self.lookback, -1)  # (S, L, n_in + n_out)
        cols = [list(range(self.n_in_)) + [self.n_in_ + j for j in g] for g in self.groups_]
        out = torch.empty(len(seqs), k_max, self.n_out_)
        for k in range(k_max):
            u_k = u_all[:, k]
            x = torch.stack([torch.cat([hist[:, :, c].flatten(1), u_k], 1) for c in cols], 1)
            out[:, k] = torch.where(forced[:, k, None], measured[:, k],
                                    self.net_(x[:, None])[:, 0])
            hist = torch.cat([hist[:, 1:], torch.cat([u_k, out[:, k]], 1)[:, None]], dim=1)
        return [
            interpolate(grid, self.y_scaler_.inverse_transform(o[: len(grid)].numpy()), t)
            for grid, o, (t, _, _) in zip(grids, out, seqs, strict=True)
        ]

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write ``config.json`` (parameters, scalers, sizes) and ``weights.pt`` (state_dict).

        Parameters
        ----------
        path : path-like
            Folder, created if missing; both files are written atomically.
        """
        check_is_fitted(self, "net_")
        return save_lstm(self, path)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> LSTMRegressor:
        """Rebuild a model written by :meth:`save` (weights read with ``weights_only=True``)."""
        params, fitted, state = read_lstm(path)
        model = cls(**params)
        vars(model).update(fitted)
        model.net_ = model._build_net(torch.Generator().manual_seed(0))
        model.net_.load_state_dict(state)
        model.net_.eval()
        return model


def _f32(a: np.ndarray) -> torch.Tensor:
    return torch.as_tensor(np.ascontiguousarray(a), dtype=torch.float32)
