"""Save and load a fitted :class:`esn.Ensemble` as a folder: ``ensemble.json`` + its members.

``ensemble.json`` holds the format name and version, the ensemble's parameters, its calibration
(``spread_floor``, ``scale``, ``group_half_width``, ``interpolation_scale``,
``group_labels``, ``calibration``; a file without the group terms, written before they
existed, loads with none: its interval as it was calibrated) and the members' file
names; each member is written by ``save_member(model, path_without_suffix) -> file name``
(default: :func:`save_model` as ``.npz``, an LSTM's own folder) and read back by
``load_member(path)`` (default :func:`load_model`). Callers with other member kinds (the
twin's hybrid) pass their own pair. The folder is written in place: write it into a staged
folder to make it atomic (``studies.atomic``).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from esn.ensemble import Ensemble
from esn.errors import ModelFileError
from esn.estimator import check_is_fitted, clone
from esn.io import load_model, save_model

__all__ = ["ENSEMBLE_FILE", "load_ensemble", "save_ensemble"]

ENSEMBLE_FILE = "ensemble.json"
_FORMAT = "spa-twin.ensemble"
_VERSION = 1


def _save_member(model: Any, stem: Path) -> str:
    if hasattr(model, "protocol"):  # an LSTM writes its own folder
        model.save(stem)
        return stem.name
    save_model(model, stem.with_suffix(".npz"))
    return stem.name + ".npz"


def save_ensemble(ens: Ensemble, folder: str | Path, *,
                  save_member: Callable[[Any, Path], str] = _save_member) -> Path:
    """Write a fitted ensemble into ``folder`` (created); returns the folder."""
    check_is_fitted(ens, "members_")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    files = [save_member(m, folder / f"member{k}") for k, m in enumerate(ens.members_)]
    params = {k: v for k, v in ens.get_params().items() if k != "estimator"}
    (folder / ENSEMBLE_FILE).write_text(json.dumps({
        "format": _FORMAT, "version": _VERSION, "params": params, "members": files,
        "spread_floor": ens.spread_floor_.tolist(), "scale": ens.scale_.tolist(),
        "group_half_width": ens.group_half_width_.tolist(),
        "interpolation_scale": ens.interpolation_scale_.tolist(),
        "group_labels": ens.group_labels_,
        "calibration": ens.calibration_, "n_inputs": ens.n_inputs_,
        "n_outputs": ens.n_outputs_}, indent=2))
    return folder


def load_ensemble(folder: str | Path, *,
                  load_member: Callable[[Path], Any] = load_model) -> Ensemble:
    """Read an ensemble written by :func:`save_ensemble`; its ``estimator`` is an unfitted
    clone of member 0. Raises :class:`esn.errors.ModelFileError` for a folder that is not one."""
    folder = Path(folder)
    path = folder / ENSEMBLE_FILE
    try:
        meta = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ModelFileError(f"{folder}: not a saved ensemble ({exc})") from None
    if meta.get("format") != _FORMAT or meta.get("version") != _VERSION:
        raise ModelFileError(f"{path}: format {meta.get('format')!r} version "
                             f"{meta.get('version')!r}, expected {_FORMAT!r} {_VERSION}")
    members = [load_member(folder / name) for name in meta["members"]]
    ens = Ensemble(clone(members[0]), **meta["params"])
    ens.members_ = members
    ens.spread_floor_ = np.asarray(meta["spread_floor"], float)
    ens.scale_ = np.asarray(meta["scale"], float)
    # written before the group terms existed: none (the interval as it was calibrated)
    none = np.zeros_like(ens.scale_)
    ens.group_half_width_ = np.asarray(meta.get("group_half_width", none), float)
    ens.interpolation_scale_ = np.asarray(meta.get("interpolation_scale", none), float)
    ens.group_labels_ = meta.get("group_labels")
    ens.calibration_ = meta["calibration"]
    ens.n_inputs_, ens.n_outputs_ = meta["n_inputs"], meta["n_outputs"]
    return ens
