"""Trained models as files: one ``.npz`` for an ESN-like model, a folder for the others.

:func:`save_model_file` writes any model the study trains and :func:`load_model_file` reads it
back: ``.npz`` + JSON header for ESNs, per-axis ESNs, ARX and linear models
(:func:`esn.save_model`), a folder for an LSTM, an ensemble (:func:`esn.save_ensemble`, whose
members may be any of these) and a hybrid (:meth:`twin.hybrid.HybridModel.save`). The model
cache (:mod:`studies.model_cache`) and the study's saved models use them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from esn import Ensemble, save_model

__all__ = ["load_model_file", "save_model_file"]


def save_model_file(model: Any, folder: Path, stem: str) -> str:
    """Write a fitted model as ``folder/stem.npz`` (:func:`esn.save_model`) or, for an LSTM,
    an ensemble (:func:`esn.save_ensemble`) or a hybrid (:meth:`twin.hybrid.HybridModel.save`),
    as the folder ``folder/stem``; returns the name written (read back by
    :func:`load_model_file`)."""
    from esn import save_ensemble
    from twin.hybrid import HybridModel

    if isinstance(model, Ensemble):
        save_ensemble(model, folder / stem,
                      save_member=lambda m, path: save_model_file(m, path.parent, path.name))
    elif isinstance(model, HybridModel) or hasattr(model, "protocol"):
        model.save(folder / stem)
    else:
        save_model(model, folder / f"{stem}.npz")
        return f"{stem}.npz"
    return stem


def load_model_file(path: Path) -> Any:
    """The model :func:`save_model_file` wrote at ``path``."""
    from esn import load_ensemble, load_model
    from esn.ensemble_io import ENSEMBLE_FILE
    from twin.hybrid import HYBRID_FILE, HybridModel

    if (path / ENSEMBLE_FILE).is_file():
        return load_ensemble(path, load_member=load_model_file)
    if (path / HYBRID_FILE).is_file():
        return HybridModel.load(path)
    return load_model(path)
