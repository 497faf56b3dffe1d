"""Persistence of :class:`esn.lstm.LSTMRegressor`: a folder with a JSON config and a state_dict.

``config.json`` holds the constructor parameters and every fitted attribute except the
network (scalers, sizes, grid spacing, history); ``weights.pt`` holds ``net_.state_dict()``,
read back with ``torch.load(weights_only=True)`` so loading never unpickles code. Both files
are written atomically (temp file + ``os.replace``).
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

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
    """Constructor parameters, fitted attributes and the network's state_dict from ``path``."""
    path = Path(path)
    config = json.loads((path / CONFIG_FILE).read_text())
    params = config["params"]
    if params["hidden_sizes"] is not None:
        params["hidden_sizes"] = tuple(params["hidden_sizes"])
    fitted = {k: _DECODE.get(k, lambda v: v)(v) for k, v in config["fitted"].items()}
    state = torch.load(path / WEIGHTS_FILE, weights_only=True)
    return params, fitted, state


def _atomic_write(target: Path, write: Callable[[Any], Any]) -> None:
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
        os.replace(tmp, target)
    except BaseException:
        os.unlink(tmp)
        raise
