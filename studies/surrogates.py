"""The surrogate models of the generalisation study, trained and called alike.

Every model maps the inputs ``u = [pressure_mpa, theta_rad]`` of a sequence to the tip
``[x_mm, y_mm, z_mm]``. The LSTM of protocol A is one-step-ahead (its window holds the true
past positions), so every model is called as ``predict(X, times, Y_true)``; the others ignore
``Y_true``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from esn import ESN, WindowedLinear, cross_validate, save_model, tune

__all__ = ["Surrogate", "SurrogateConfig", "train_surrogates"]

logger = logging.getLogger(__name__)

#: Readout of the study's ESNs: [1; u; x], with an intercept. Without it the x axis (tip at
#: ~140 mm) must build its offset from the theta input, which then moves with theta: measured
#: x RMSE 2.1 mm at the unseen angles (max 27 mm) with the fixed ESN, against a 2.6 mm range.
READOUT = "1_u_x"

Arrays = list[np.ndarray]


@dataclass(frozen=True)
class SurrogateConfig:
    """What the study trains.

    Attributes
    ----------
    esn_sizes
        Reservoir sizes of the fixed-parameter ESN sweep (the source study's fixed
        parameters: spectral radius 0.95, sparsity 0.97, ridge 0.1, seed 42); the size with the
        best cross-validated RMSE is kept.
    n_folds
        Folds of the cross-validation by sequence (size sweep and tuning).
    tune_trials, tune_rounds
        optuna trials per round and the most rounds of the alternation, per axis.
    baseline_window
        Past inputs seen by the windowed linear baseline (steps).
    lstm_protocols
        LSTM protocols to score ("A" one-step-ahead, "A-free" closed loop; "B" optional).
    lstm_hidden, lstm_epochs, lstm_batch, lstm_lr
        LSTM size and training (see :class:`esn.lstm.LSTMRegressor`; the paper's batch 1 for
        500 epochs is hours on a laptop, the batched default reaches the same validation error
        far faster, see benchmarks/RESULTS.md).
    seed
        Seed of every model and split.
    """

    esn_sizes: tuple[int, ...] = (100, 300, 1000, 2000)
    n_folds: int = 4
    tune_trials: int = 25
    tune_rounds: int = 3
    baseline_window: int = 20
    lstm_protocols: tuple[str, ...] = ("A", "A-free")
    lstm_hidden: int = 512
    lstm_epochs: int = 400
    lstm_batch: int = 64
    lstm_lr: float = 3e-3
    seed: int = 42

    def __post_init__(self) -> None:
        if not self.esn_sizes or min(self.esn_sizes) < 1:
            raise ValueError(f"esn_sizes must be positive sizes, got {self.esn_sizes!r}")
        unknown = set(self.lstm_protocols) - {"A", "A-free", "B"}
        if unknown:
            raise ValueError(f"lstm_protocols must be among A, A-free, B; got {sorted(unknown)}")
        if self.tune_trials < 1 or self.tune_rounds < 1:
            raise ValueError(
                f"tune_trials and tune_rounds must be >= 1, got {self.tune_trials!r}, "
                f"{self.tune_rounds!r}")


@dataclass
class Surrogate:
    """A trained model with the study's calling convention.

    Attributes
    ----------
    name
        Label in tables and plots.
    model
        The fitted estimator.
    needs_true_past
        Whether predictions read the true past outputs (LSTM protocol A).
    train_time_s
        Wall time of training (including any tuning), s.
    info
        Chosen hyperparameters and other facts for the report.
    """

    name: str
    model: Any
    needs_true_past: bool = False
    train_time_s: float = 0.0
    info: dict = field(default_factory=dict)

    def predict(self, X: Arrays, times: Arrays, Y_true: Arrays) -> Arrays:
        """Tip (T_i, 3) mm for each sequence's inputs (T_i, 2) and step times (T_i,) s."""
        if hasattr(self.model, "protocol"):  # the LSTM takes times (and A the true past)
            return self.model.predict(X, times, y_true_past=Y_true if self.needs_true_past
                                      else None)
        return self.model.predict(X)

    def save(self, folder: Path) -> Path:
        """Write the model under ``folder`` (``.npz`` + JSON for ESNs, a directory for LSTMs)."""
        folder.mkdir(parents=True, exist_ok=True)
        if hasattr(self.model, "protocol"):
            return self.model.save(folder / self.name)
        if isinstance(self.model, WindowedLinear):
            return folder  # a linear baseline is refitted in milliseconds; nothing to keep
        path = folder / f"{self.name}.npz"
        save_model(self.model, path)
        return path


def _timed(fn, *args, **kwargs):
    start = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - start


def _fixed_esn(X: Arrays, Y: Arrays, cfg: SurrogateConfig) -> Surrogate:
    """The source study's fixed-parameter ESN with its size picked by cross-validation."""
    scores = {}
    start = time.perf_counter()
    for n in cfg.esn_sizes:
        model = ESN(n_reservoir=n, spectral_radius=0.95, sparsity=0.97, ridge=0.1,
                    readout=READOUT, seed=cfg.seed)
        scores[n] = cross_validate(model, X, Y, n_folds=cfg.n_folds, seed=cfg.seed).mean()
        logger.info("fixed ESN N=%d: CV RMSE %.3f mm", n, scores[n])
    best = min(scores, key=scores.get)
    model = ESN(n_reservoir=best, spectral_radius=0.95, sparsity=0.97, ridge=0.1,
                readout=READOUT, seed=cfg.seed).fit(X, Y)
    return Surrogate("ESN-fixed", model, train_time_s=time.perf_counter() - start,
                     info={"n_reservoir": best, "cv_rmse_mm_by_size": scores})


def _tuned_esn(X: Arrays, Y: Arrays, cfg: SurrogateConfig, storage: str | None,
               progress: bool) -> Surrogate:
    """Per-axis ESN tuned by optuna with the source study's alternation."""
    start = ESN(n_reservoir=100, spectral_radius=0.95, sparsity=0.97, ridge=0.1,
                readout=READOUT, seed=cfg.seed)
    result, dt = _timed(tune, X, Y, start=start, per_axis=True,
                        n_trials_per_round=cfg.tune_trials, max_rounds=cfg.tune_rounds,
                        n_folds=cfg.n_folds, cv_seed=cfg.seed, seed=cfg.seed, storage=storage,
                        study_name=f"generalisation-{cfg.seed}", progress=progress)
    return Surrogate("ESN-tuned", result.model, train_time_s=dt,
                     info={"best_params": result.best_params,
                           "cv_rmse_mm": result.best_value,
                           "cv_rmse_mm_start": result.start_value})


def _lstm(X: Arrays, Y: Arrays, T: Arrays, cfg: SurrogateConfig, protocol: str,
          progress: bool) -> Any:
    from esn.lstm import LSTMRegressor  # torch is imported only when an LSTM is asked for

    hidden = (cfg.lstm_hidden,) if protocol != "B" else None
    model = LSTMRegressor(protocol=protocol, hidden_sizes=hidden, epochs=cfg.lstm_epochs,
                          batch_size=cfg.lstm_batch, learning_rate=cfg.lstm_lr,
                          validation_fraction=0.2, seed=cfg.seed, progress=progress)
    return model.fit(X, Y, times=T)


def _lstms(X: Arrays, Y: Arrays, T: Arrays, cfg: SurrogateConfig,
           progress: bool) -> list[Surrogate]:
    out = []
    if {"A", "A-free"} & set(cfg.lstm_protocols):
        net, dt = _timed(_lstm, X, Y, T, cfg, "A", progress)
        info = {"best_epoch": list(net.best_epoch_), "protocol": "A / A-free (same network)"}
        for protocol in ("A", "A-free"):
            if protocol in cfg.lstm_protocols:
                model = net if protocol == "A" else _with_protocol(net, "A-free")
                out.append(Surrogate(f"LSTM-{protocol}", model,
                                     needs_true_past=protocol == "A", train_time_s=dt,
                                     info=info))
    if "B" in cfg.lstm_protocols:
        net, dt = _timed(_lstm, X, Y, T, cfg, "B", progress)
        out.append(Surrogate("LSTM-B", net, train_time_s=dt,
                             info={"best_epoch": list(net.best_epoch_)}))
    return out


def _with_protocol(net: Any, protocol: str) -> Any:
    """A shallow copy of a fitted LSTM that predicts with another protocol (same weights)."""
    import copy

    twin = copy.copy(net)
    twin.protocol = protocol
    return twin


def train_surrogates(
    X: Sequence[np.ndarray],
    Y: Sequence[np.ndarray],
    T: Sequence[np.ndarray],
    cfg: SurrogateConfig,
    *,
    storage: str | None = None,
    progress: bool = False,
) -> list[Surrogate]:
    """Train every model of the study on the training sequences.

    Parameters
    ----------
    X, Y, T
        Per sequence: inputs (T_i, 2) ``[pressure_mpa, theta_rad]``, tip (T_i, 3) mm and step
        times (T_i,) s.
    cfg
        What to train.
    storage
        optuna storage URL of the tuning (None: in memory).
    progress
        Show progress bars.
    """
    X, Y, T = list(X), list(Y), list(T)
    models = [_fixed_esn(X, Y, cfg), _tuned_esn(X, Y, cfg, storage, progress)]
    baseline, dt = _timed(WindowedLinear(window=cfg.baseline_window).fit, X, Y)
    models.append(Surrogate("Linear-window", baseline, train_time_s=dt,
                            info={"window": cfg.baseline_window}))
    models.extend(_lstms(X, Y, T, cfg, progress))
    for m in models:
        logger.info("trained %s in %.1f s", m.name, m.train_time_s)
    return models
