"""Checks of a saved model's header and arrays before :mod:`esn.io` rebuilds the model.

A model file is read back only if its header fields have the right types and ranges and every
array has the dtype and shape the header implies and holds finite numbers. A failed check
raises :class:`esn.errors.ModelFileError` naming the file and the field (``model.params.
leak_rate``, array ``readout``), so an edited, truncated or mixed-up file never turns into a
model that computes NaN or fails later with a message from deep inside scipy.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from esn.errors import ModelFileError

__all__ = ["check_model_file"]

_REFIT = "the file is corrupt or was edited: fit and save the model again"


class _Where:
    """The file being checked; builds the errors."""

    def __init__(self, path: object) -> None:
        self.path = path

    def field(self, name: str, problem: str) -> ModelFileError:
        return ModelFileError(f"{self.path}: header field {name}: {problem}; {_REFIT}")

    def array(self, name: str, problem: str) -> ModelFileError:
        return ModelFileError(f"{self.path}: array {name!r}: {problem}; {_REFIT}")


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _count(meta: Mapping[str, Any], key: str, where: _Where, name: str) -> int:
    value = meta.get(key)
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise where.field(f"{name}.{key}", f"expected an integer >= 1, got {value!r}")
    return value


def _params(cls: type, meta: Mapping[str, Any], where: _Where, name: str) -> Any:
    """An unfitted ``cls(**params)`` with its parameters checked."""
    params = meta.get("params")
    if not isinstance(params, dict):
        raise where.field(f"{name}.params", f"expected an object, got {params!r}")
    try:
        model = cls(**params)
    except TypeError as exc:
        raise where.field(f"{name}.params", f"not the parameters of {cls.__name__} ({exc})"
                          ) from None
    defaults = cls().get_params()
    for key, value in params.items():
        if _is_number(defaults.get(key)) and not _is_number(value):
            raise where.field(f"{name}.params.{key}", f"expected a number, got {value!r}")
    check = getattr(model, "_check_params", None)
    if check is not None:
        try:
            check()
        except (TypeError, ValueError) as exc:  # numpy: TypeError for an unknown dtype
            key = next((k for k in params if str(exc).startswith(f"{k} ")),
                       "dtype" if isinstance(exc, TypeError) else "")
            raise where.field(f"{name}.params.{key}".rstrip("."), str(exc)) from None
    return model


def _array(arrays: Mapping[str, np.ndarray], key: str, where: _Where, *,
           shape: tuple[int, ...] | None = None, ndim: int | None = None,
           integer: bool = False) -> np.ndarray:
    if key not in arrays:
        raise where.array(key, "missing (the header announces it)")
    a = arrays[key]
    if a.dtype.kind not in (("i", "u") if integer else ("f",)):
        raise where.array(key, f"expected {'integers' if integer else 'floats'}, got dtype "
                               f"{a.dtype}")
    if shape is not None and a.shape != shape:
        raise where.array(key, f"expected shape {shape}, got {a.shape}")
    if ndim is not None and a.ndim != ndim:
        raise where.array(key, f"expected {ndim}-D, got shape {a.shape}")
    return a


def _check_esn(meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray], prefix: str,
               where: _Where, name: str) -> tuple[int, int]:
    from esn.model import ESN

    model = _params(ESN, meta, where, name)
    n_in = _count(meta, "n_inputs", where, name)
    n_out = _count(meta, "n_outputs", where, name)
    raw = meta.get("raw_spectral_radius")
    if not (_is_number(raw) and math.isfinite(raw) and raw >= 0):
        raise where.field(f"{name}.raw_spectral_radius",
                          f"expected a finite number >= 0, got {raw!r}")
    n = model.n_reservoir
    data = _array(arrays, f"{prefix}W.data", where, ndim=1)
    indices = _array(arrays, f"{prefix}W.indices", where, shape=data.shape, integer=True)
    indptr = _array(arrays, f"{prefix}W.indptr", where, shape=(n + 1,), integer=True)
    if indptr[0] != 0 or indptr[-1] != data.size or np.any(np.diff(indptr) < 0):
        raise where.array(f"{prefix}W.indptr", f"not a CSR row pointer over {data.size} "
                                               "entries (must rise from 0 to their count)")
    if indices.size and (indices.min() < 0 or indices.max() >= n):
        raise where.array(f"{prefix}W.indices", f"column indices must be in [0, {n})")
    _array(arrays, f"{prefix}W_in", where, shape=(n, n_in + int(bool(model.bias))))
    if model.feedback_scaling != 0.0:  # the fit drew feedback weights
        _array(arrays, f"{prefix}W_fb", where, shape=(n, n_out))
    elif f"{prefix}W_fb" in arrays:
        raise where.array(f"{prefix}W_fb", "present, but the header's feedback_scaling is 0")
    n_features = int(model.readout == "1_u_x") + n_in + n
    _array(arrays, f"{prefix}readout", where, shape=(n_out, n_features))
    return n_in, n_out


def _check_node(meta: Any, arrays: Mapping[str, np.ndarray], prefix: str, where: _Where,
                name: str) -> None:
    if not isinstance(meta, dict):
        raise where.field(name, f"expected an object, got {meta!r}")
    kind = meta.get("class")
    if kind == "ESN":
        _check_esn(meta, arrays, prefix, where, name)
    elif kind == "PerAxisESN":
        n_in = _count(meta, "n_inputs", where, name)
        n_out = _count(meta, "n_outputs", where, name)
        parts = meta.get("estimators")
        if not isinstance(parts, list) or not parts:
            raise where.field(f"{name}.estimators", f"expected a list of ESNs, got {parts!r}")
        sizes = []
        for k, part in enumerate(parts):
            if not isinstance(part, dict) or part.get("class") != "ESN":
                raise where.field(f"{name}.estimators[{k}]", "expected an ESN")
            k_in, k_out = _check_esn(part, arrays, f"{prefix}axis{k}.", where,
                                     f"{name}.estimators[{k}]")
            if k_in != n_in:
                raise where.field(f"{name}.estimators[{k}].n_inputs",
                                  f"expected {n_in} like the model, got {k_in}")
            sizes.append(k_out)
        if sum(sizes) != n_out:
            raise where.field(f"{name}.n_outputs",
                              f"expected {sum(sizes)} (the estimators' outputs), got {n_out}")
    elif kind == "WindowedLinear":
        from esn.baseline import WindowedLinear

        model = _params(WindowedLinear, meta, where, name)
        if isinstance(model.window, bool) or not isinstance(model.window, int) or (
                model.window < 1):
            raise where.field(f"{name}.params.window",
                              f"expected an integer >= 1, got {model.window!r}")
        n_in = _count(meta, "n_inputs", where, name)
        n_out = _count(meta, "n_outputs", where, name)
        _array(arrays, f"{prefix}coef", where,
               shape=(n_out, int(bool(model.intercept)) + model.window * n_in))
    elif not isinstance(kind, str):
        raise where.field(f"{name}.class", f"expected a model class name, got {kind!r}")


def check_model_file(meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray],
                     path: object) -> None:
    """Check the ``model`` header of a model file and its arrays (see module doc).

    Classes this module does not know are left to their decoder; for them, only finiteness of
    the float arrays is checked.

    Raises
    ------
    ModelFileError
        Naming ``path`` and the first field or array that fails.
    """
    where = _Where(path)
    _check_node(meta.get("model"), arrays, "", where, "model")
    for key, a in arrays.items():
        if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
            raise where.array(key, f"{int(np.sum(~np.isfinite(a)))} non-finite value(s) "
                                   "(NaN/inf)")
