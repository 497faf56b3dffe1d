"""Save and load fitted models as one ``.npz`` file: arrays plus a JSON header (no pickle).

The header (array ``__meta__``, UTF-8 JSON) holds the format name and version, the model class,
its constructor parameters and its fitted scalars; the arrays hold the weights. Files are
written atomically (temporary file + ``os.replace``). :func:`load_model` checks the header and
the arrays against each other before rebuilding (:mod:`esn.io_checks`) and also reads an LSTM
folder (``config.json`` + ``weights.pt``, :mod:`esn.lstm_io`).

>>> import numpy as np, tempfile, pathlib
>>> from esn import ESN
>>> X, Y = np.random.default_rng(0).normal(size=(2, 50, 1))
>>> m = ESN(n_reservoir=20).fit(X, Y)
>>> path = pathlib.Path(tempfile.mkdtemp()) / "m.npz"
>>> save_model(m, path)
>>> bool(np.array_equal(load_model(path).predict(X)[0], m.predict(X)[0]))
True
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse

from esn.arx import ARX
from esn.baseline import WindowedLinear
from esn.errors import ModelFileError
from esn.estimator import check_is_fitted, clone
from esn.io_checks import check_model_file
from esn.model import ESN
from esn.per_axis import PerAxisESN
from esn.scaled import Standardized

__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "load_model", "model_info", "save_model"]

FORMAT_NAME = "spa-twin.esn-model"
FORMAT_VERSION = 1
_META_KEY = "__meta__"

Model = ESN | PerAxisESN | WindowedLinear | ARX | Standardized
_LINEAR = {"WindowedLinear": WindowedLinear, "ARX": ARX}  # models that are params + coef_


# ---------------------------------------------------------------------- encoding
def _encode(model: Model, prefix: str, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    """Header dict of ``model``; its arrays go into ``arrays`` under ``prefix``."""
    if isinstance(model, PerAxisESN):
        check_is_fitted(model, "estimators_")
        return {
            "class": "PerAxisESN",
            "n_inputs": model.n_inputs_,
            "n_outputs": model.n_outputs_,
            "estimators": [
                _encode(est, f"{prefix}axis{k}.", arrays)
                for k, est in enumerate(model.estimators_)
            ],
        }
    if isinstance(model, ESN):
        check_is_fitted(model, "readout_")
        arrays |= {
            f"{prefix}W.data": model.W_.data,
            f"{prefix}W.indices": model.W_.indices,
            f"{prefix}W.indptr": model.W_.indptr,
            f"{prefix}W_in": model.W_in_,
            f"{prefix}readout": model.readout_,
        }
        if model.W_fb_ is not None:
            arrays[f"{prefix}W_fb"] = model.W_fb_
        return {
            "class": "ESN",
            "params": model.get_params(),
            "n_inputs": model.n_inputs_,
            "n_outputs": model.n_outputs_,
            "raw_spectral_radius": model.raw_spectral_radius_,
        }
    if isinstance(model, Standardized):
        check_is_fitted(model, "estimator_")
        for name in ("x_mean", "x_scale", "y_mean", "y_scale"):
            arrays[f"{prefix}{name}"] = getattr(model, f"{name}_")
        return {
            "class": "Standardized",
            "n_inputs": model.n_inputs_,
            "n_outputs": model.n_outputs_,
            "estimator": _encode(model.estimator_, f"{prefix}inner.", arrays),
        }
    if isinstance(model, WindowedLinear | ARX):
        check_is_fitted(model, "coef_")
        arrays[f"{prefix}coef"] = model.coef_
        return {
            "class": type(model).__name__,
            "params": model.get_params(),
            "n_inputs": model.n_inputs_,
            "n_outputs": model.n_outputs_,
        }
    raise TypeError(f"cannot save a {type(model).__name__}; expected ESN, PerAxisESN, "
                    "WindowedLinear, ARX or Standardized")


def _decode(meta: dict[str, Any], prefix: str, arrays: Any) -> Model:
    def arr(name: str) -> np.ndarray:
        key = prefix + name
        if key not in arrays:
            raise KeyError(key)
        return arrays[key]

    kind = meta["class"]
    if kind == "PerAxisESN":
        est = [_decode(m, f"{prefix}axis{k}.", arrays) for k, m in enumerate(meta["estimators"])]
        model = PerAxisESN([ESN(**e.get_params()) for e in est])
        model.estimators_ = est
    elif kind == "ESN":
        model = ESN(**meta["params"])
        n = model.n_reservoir
        model.W_ = scipy.sparse.csr_array(
            (arr("W.data"), arr("W.indices"), arr("W.indptr")), shape=(n, n)
        )
        model.W_in_ = arr("W_in")
        model.W_fb_ = arr("W_fb") if prefix + "W_fb" in arrays else None
        model.raw_spectral_radius_ = meta["raw_spectral_radius"]
        model.n_features_ = int(model.readout == "1_u_x") + meta["n_inputs"] + n
        model.readout_ = arr("readout")
    elif kind in _LINEAR:
        model = _LINEAR[kind](**meta["params"])
        model.coef_ = arr("coef")
    elif kind == "Standardized":
        inner = _decode(meta["estimator"], f"{prefix}inner.", arrays)
        model = Standardized(clone(inner))
        model.estimator_ = inner
        for name in ("x_mean", "x_scale", "y_mean", "y_scale"):
            setattr(model, f"{name}_", arr(name))
    else:
        raise KeyError(f"class {kind!r}")
    model.n_inputs_, model.n_outputs_ = meta["n_inputs"], meta["n_outputs"]
    return model


# ---------------------------------------------------------------------- public
def save_model(model: Model, path: str | os.PathLike, *, info: dict | None = None) -> None:
    """Write a fitted model to ``path`` (.npz), atomically.

    ``info`` is any JSON-serialisable dict stored in the header beside the model (e.g. the
    names of the channels it was fitted on); :func:`model_info` reads it back.
    """
    path = Path(path)
    arrays: dict[str, np.ndarray] = {}
    meta = {"format": FORMAT_NAME, "format_version": FORMAT_VERSION,
            "model": _encode(model, "", arrays), "info": dict(info or {})}
    arrays[_META_KEY] = np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def model_info(path: str | os.PathLike) -> dict:
    """The ``info`` dict saved with a model file ({} for an LSTM folder or a file without one).

    Reads only the header; raises like :func:`load_model` for a file that is not a model.
    """
    path = Path(path)
    if path.is_dir():
        return {}
    if not path.is_file():
        raise FileNotFoundError(f"no model file at {path} (nor an LSTM folder)")
    try:
        with np.load(path, allow_pickle=False) as npz:
            raw = npz[_META_KEY] if _META_KEY in npz.files else None
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise ModelFileError(f"{path}: not a readable .npz model file (corrupt or truncated: "
                             f"{exc}); save the model again") from exc
    try:
        info = json.loads(raw.tobytes().decode("utf-8")).get("info", {}) if raw is not None else {}
    except (UnicodeDecodeError, json.JSONDecodeError, AttributeError) as exc:
        raise ModelFileError(f"{path}: corrupt header ({exc}); save the model again") from exc
    if not isinstance(info, dict):
        raise ModelFileError(f"{path}: header field info: expected an object, got "
                             f"{type(info).__name__}; save the model again")
    return info


def load_model(path: str | os.PathLike) -> Any:
    """Read a model written by :func:`save_model` (``.npz``), or an LSTM folder written by
    :meth:`esn.lstm.LSTMRegressor.save` (imports torch).

    Raises
    ------
    FileNotFoundError
        No such file or folder.
    ModelFileError
        A ``ValueError`` naming the file and the field: the file is not a readable .npz
        (corrupt or truncated), is not a spa-twin model file, was written in a newer format
        version, or its header and arrays do not fit together (types, ranges, shapes, NaN);
        or the folder is not a readable LSTM folder.
    """
    path = Path(path)
    if path.is_dir():
        from esn.lstm import LSTMRegressor  # torch only when an LSTM is asked for

        try:
            model = LSTMRegressor.load(path)
        except ModelFileError:
            raise
        except (RuntimeError, TypeError, ValueError, KeyError) as exc:
            raise ModelFileError(f"{path}: config.json and weights.pt do not fit together "
                                 f"({' '.join(str(exc).split())[:200]}); save the model again"
                                 ) from None
        try:
            model._check_params()
        except (TypeError, ValueError) as exc:
            raise ModelFileError(f"{path / 'config.json'}: field params: {exc}; save the model "
                                 "again") from None
        return model
    if not path.is_file():
        raise FileNotFoundError(f"no model file at {path} (nor an LSTM folder)")
    with open(path, "rb") as fh:
        if fh.read(4) != b"PK\x03\x04":
            raise ModelFileError(f"{path}: not a readable .npz model file (not a zip archive: a "
                                 "dataset, a table of another format, or a truncated file?)")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise ModelFileError(f"{path}: not a readable .npz model file (corrupt or truncated: "
                             f"{exc}); save the model again") from exc
    not_arrays = [k for k, v in arrays.items() if not isinstance(v, np.ndarray)]
    if not_arrays:
        raise ModelFileError(f"{path}: not a readable .npz model file: {not_arrays} are not "
                             "arrays")
    if _META_KEY not in arrays:
        raise ModelFileError(f"{path}: not a spa-twin model file (no {_META_KEY} header; a "
                             "response table or another .npz?)")
    try:
        meta = json.loads(arrays.pop(_META_KEY).tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelFileError(f"{path}: corrupt header ({exc}); save the model again") from exc
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        raise ModelFileError(f"{path}: not a spa-twin model file (header format is not "
                             f"{FORMAT_NAME!r})")
    version = meta.get("format_version")
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise ModelFileError(
            f"{path}: header field format_version: format version {version!r}, this "
            f"spa-twin reads versions up to {FORMAT_VERSION} (upgrade spa-twin)"
        )
    check_model_file(meta, arrays, path)
    try:
        return _decode(meta["model"], "", arrays)
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelFileError(f"{path}: corrupt model entry {exc}; save the model again"
                             ) from exc
