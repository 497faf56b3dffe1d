"""Persistence of :class:`esn.lstm.LSTMRegressor`: a folder with a JSON config and a state_dict.

``config.json`` holds the constructor parameters and every fitted attribute except the
network (scalers, sizes, grid spacing, history); ``weights.pt`` holds ``net_.state_dict()``,
read back with ``torch.load(weights_only=True)`` so loading never unpickles code. Both files
are written atomically (temp file + ``os.replace``). Reading checks both files (JSON structure,
a readable state_dict of finite tensors) and raises :class:`esn.errors.ModelFileError` naming
the file and the field.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from esn.errors import ModelFileError
from esn.lstm_data import MinMaxScaler

__all__ = ["CONFIG_FILE", "WEIGHTS_FILE", "read_lstm", "save_lstm"]

CONFIG_FILE, WEIGHTS_FILE = "config.json", "weights.pt"
FITTED = (
    "architecture_", "n_in_", "n_out_", "n_features_", "groups_", "hidden_sizes_", "dt_s_",
    "y_start_", "x_scaler_", "y_scaler_", "validation_sequences_", "best_epoch_", "history_",
)  # fmt: skip
_DECODE: dict[str, Callable[[Any], Any]] = {
    "hidden_sizes_": tuple,
    "y_start_": np.asarray,
    "x_scaler_": MinMaxScaler.from_dict,
    "y_scaler_": MinMaxScaler.from_dict,
}


def _encode(value: Any) -> Any:
    if isinstance(value, MinMaxScaler):
        return value.to_dict()
    return value.tolist() if isinstance(value, np.ndarray) else value


def save_lstm(model: Any, path: str | os.PathLike[str]) -> Path:
    """Write a fitted model's ``config.json`` and ``weights.pt`` into the folder ``path``."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    params = model.get_params()
    if params["hidden_sizes"] is not None:
        params["hidden_sizes"] = list(params["hidden_sizes"])
    config = {
        "model": type(model).__name__,
        "params": params,
        "fitted": {name: _encode(getattr(model, name)) for name in FITTED},
    }
    text = json.dumps(config, indent=2).encode()
    _atomic_write(path / CONFIG_FILE, lambda f: f.write(text))
    _atomic_write(path / WEIGHTS_FILE, lambda f: torch.save(model.net_.state_dict(), f))
    return path


def read_lstm(
    path: str | os.PathLike[str],
) -> tuple[dict[str, Any], dict[str, Any], dict[str, torch.Tensor]]:
    """Constructor parameters, fitted attributes and the network's state_dict from ``path``.

    Raises
    ------
    FileNotFoundError
        ``path`` has no ``config.json`` or ``weights.pt``.
    ModelFileError
        A file is unreadable (broken JSON, truncated weights) or lacks a field.
    """
    path = Path(path)
    for name in (CONFIG_FILE, WEIGHTS_FILE):
        if not (path / name).is_file():
            raise FileNotFoundError(f"{path}: not an LSTM model folder (no {name}); "
                                    "`LSTMRegressor.save` writes config.json and weights.pt")
    where = path / CONFIG_FILE
    try:
        config = json.loads(where.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelFileError(f"{where}: not readable JSON ({exc}); save the model again"
                             ) from None
    params, fitted = _field(config, "params", where), _field(config, "fitted", where)
    missing = [f"params.{k}" for k in ("hidden_sizes",) if k not in params]
    missing += [f"fitted.{k}" for k in FITTED if k not in fitted]
    if missing:
        raise ModelFileError(f"{where}: field {missing[0]}: missing; save the model again")
    for key in ("n_in_", "n_out_", "n_features_"):
        value = fitted[key]
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ModelFileError(f"{where}: field fitted.{key}: expected an integer >= 1, got "
                                 f"{value!r}; save the model again")
    n_out, groups = fitted["n_out_"], fitted["groups_"]
    if not (isinstance(groups, list) and groups and all(
            isinstance(g, list) and g and all(isinstance(j, int) and 0 <= j < n_out for j in g)
            for g in groups)):
        raise ModelFileError(f"{where}: field fitted.groups_: expected lists of output indices "
                             f"in [0, {n_out}), got {groups!r}; save the model again")
    y_start = fitted["y_start_"]
    if not (isinstance(y_start, list) and len(y_start) == n_out
            and all(isinstance(v, int | float) and math.isfinite(v) for v in y_start)):
        raise ModelFileError(f"{where}: field fitted.y_start_: expected {n_out} finite "
                             f"numbers, got {y_start!r}; save the model again")
    if not isinstance(fitted["architecture_"], str):
        raise ModelFileError(f"{where}: field fitted.architecture_: expected a name, got "
                             f"{fitted['architecture_']!r}; save the model again")
    threads = params.get("n_threads")
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int)
                                or threads < 1):
        raise ModelFileError(f"{where}: field params.n_threads: expected an integer >= 1 or "
                             f"null, got {threads!r}; save the model again")
    dt = fitted["dt_s_"]
    if isinstance(dt, bool) or not isinstance(dt, int | float) or not 0 < dt < float("inf"):
        raise ModelFileError(f"{where}: field fitted.dt_s_: expected a time step > 0 s, got "
                             f"{dt!r}; save the model again")
    try:
        if params["hidden_sizes"] is not None:
            params["hidden_sizes"] = tuple(params["hidden_sizes"])
        fitted = {k: _DECODE.get(k, lambda v: v)(v) for k, v in fitted.items()}
    except (TypeError, ValueError, KeyError) as exc:
        raise ModelFileError(f"{where}: a field of the wrong type ({exc}); save the model again"
                             ) from None
    weights = path / WEIGHTS_FILE
    try:
        state = torch.load(weights, weights_only=True)
    except Exception as exc:  # torch raises RuntimeError, EOFError, UnpicklingError, ...
        raise ModelFileError(f"{weights}: not a readable state_dict (truncated or corrupt: "
                             f"{type(exc).__name__}); save the model again") from None
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor)
                                              for v in state.values()):
        raise ModelFileError(f"{weights}: not a state_dict of tensors; save the model again")
    bad = next((k for k, v in state.items() if not torch.isfinite(v).all()), None)
    if bad is not None:
        raise ModelFileError(f"{weights}: tensor {bad!r} has NaN/inf values; save the model "
                             "again")
    return params, fitted, state


def _field(config: Any, key: str, where: Path) -> dict[str, Any]:
    value = config.get(key) if isinstance(config, dict) else None
    if not isinstance(value, dict):
        raise ModelFileError(f"{where}: field {key!r}: expected an object, got {value!r}; "
                             "save the model again")
    return value


def _atomic_write(target: Path, write: Callable[[Any], Any]) -> None:
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
        os.replace(tmp, target)
    except BaseException:
        os.unlink(tmp)
        raise
