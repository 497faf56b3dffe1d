"""The hybrid model: the FEA response as a prior, a learned model for what it lacks.

The prior is the static FEA tip ``f(theta, p)`` at the commanded pressure (any object with
``tip_at(theta_deg, pressure_mpa) -> (k, 3)`` mm, e.g. :class:`fea.surface.AngleInterpolatedCurves`
of nominal or calibrated :class:`fea.ResponseCurve` s). The inputs are the twin's
``u = [pressure_mpa, theta_rad]`` per step. Two ways to combine it with a learner (an ESN, or
any model with ``fit``/``predict(warmup=)``):

- ``mode="residual"``: the learner maps ``u`` to the residual ``y - f(theta, p)`` (the
  recording minus the prior: the material's misfit, settling, hysteresis, creep) and the
  prediction is ``f + learner(u)``;
- ``mode="input"``: the prior joins the inputs, ``[u; (f - f_mean) / f_scale]`` (standardised
  with the training prior's column moments), and the learner maps that to ``y``.

Either way the learner sees only the training sequences; the prior carries the angle trend to
angles never printed. Which mode is better depends on the data: the study's ``hybrid`` kind
(:mod:`studies.surrogates`) keeps the one with the lower cross-validated RMSE.

**A prior with dynamics.** A prior with ``tip_sequences(theta_deg, pressures, times, holds)``
(the calibrated dynamic FEA response, :class:`twin.dynamic.DynamicResponse`) answers whole
sequences from rest and needs every step's hold: the inputs are then ``u = [pressure_mpa,
theta_rad, hold_s]`` per step (the learner still sees ``[pressure_mpa, theta_rad]``). The
hybrid learns in the frame of the tips it is given: to learn in the frame the prior's
calibration found, subtract its ``recording_offset_mm`` from them first (the study's
``hybrid`` kind does, :mod:`studies.surrogates`).

>>> import numpy as np
>>> from esn import ARX
>>> class Line:                                   # a prior: tip = p * [1, theta_deg, 0]
...     def tip_at(self, theta_deg, p):
...         return np.outer(p, [1.0, theta_deg, 0.0])
>>> rng = np.random.default_rng(0)
>>> X = [np.column_stack([rng.uniform(0.1, 0.6, 30), np.full(30, np.deg2rad(t))])
...      for t in (40.0, 80.0)]
>>> Y = [Line().tip_at(np.rad2deg(x[0, 1]), x[:, 0]) * 0.9 for x in X]   # 10 % softer prior
>>> m = HybridModel(ARX(na=1, nb=1), prior=Line()).fit(X, Y)
>>> x60 = np.column_stack([np.full(5, 0.3), np.full(5, np.deg2rad(60.0))])
>>> m.predict([x60])[0][-1].round(2).tolist()      # a residual model of the prior
[0.27, 16.2, 0.0]
"""

from __future__ import annotations

import hashlib
import json
import weakref
from collections import OrderedDict
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Self

import numpy as np

from esn.estimator import ParamsMixin, RegressorMixin, check_is_fitted, clone
from esn.scaled import column_moments
from esn.sequences import as_sequences, check_pairs
from esn.warmstart import check_warmup
from twin.errors import TwinError

__all__ = ["HYBRID_FILE", "MODES", "HybridModel", "prior_sequences_mm", "prior_tip_mm",
           "takes_holds"]

MODES = ("residual", "input")
HYBRID_FILE = "hybrid.json"
_FORMAT = "spa-twin.hybrid"
#: Version 1: a static curves prior; version 2 adds a dynamic prior's record (``prior``).
_VERSION = 1
_VERSION_DYNAMIC = 2

Arrays = list[np.ndarray]


#: Prior tips already evaluated, keyed by (the prior's content, angle, pressures): the members
#: of an ensemble, each loaded with its own copy of the same prior, share one evaluation (the
#: prior is most of a hybrid's prediction time). Oldest entries go first.
_PRIOR_CACHE: OrderedDict[tuple, np.ndarray] = OrderedDict()
_PRIOR_CACHE_SIZE = 4096
_FINGERPRINTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _fingerprint(prior: Any) -> str | None:
    """SHA-256 of a curves prior's angles, pressure nodes and tips (None: not such a prior,
    not cached)."""
    try:
        return _FINGERPRINTS[prior]
    except (KeyError, TypeError):
        pass
    curves = getattr(prior, "curves", None)
    if not isinstance(curves, dict) or not all(
            hasattr(c, "pressures_mpa") and hasattr(c, "tip_mm") for c in curves.values()):
        return None
    h = hashlib.sha256(type(prior).__qualname__.encode())
    for theta, c in curves.items():
        for a in (np.float64(theta), c.pressures_mpa, c.tip_mm):
            h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    _FINGERPRINTS[prior] = h.hexdigest()
    return _FINGERPRINTS[prior]


def _tip_at(prior: Any, theta_deg: float, pressure_mpa: np.ndarray) -> np.ndarray:
    fingerprint = _fingerprint(prior)
    if fingerprint is None:
        return prior.tip_at(theta_deg, pressure_mpa)
    key = (fingerprint, theta_deg, pressure_mpa.tobytes())
    tip = _PRIOR_CACHE.get(key)
    if tip is None:
        tip = np.asarray(prior.tip_at(theta_deg, pressure_mpa), dtype=float)
        _remember(key, tip)
    return tip


def _remember(key: tuple, tip: np.ndarray) -> None:
    """Keep ``tip`` (read-only from now on) in the prior cache, dropping the oldest entry."""
    tip.setflags(write=False)
    _PRIOR_CACHE[key] = tip
    if len(_PRIOR_CACHE) > _PRIOR_CACHE_SIZE:
        _PRIOR_CACHE.popitem(last=False)


def prior_tip_mm(prior: Any, u: np.ndarray) -> np.ndarray:
    """Prior tip (T, 3) mm at the steps ``u`` (T, 2) = ``[pressure_mpa, theta_rad]``."""
    theta_deg = np.round(np.rad2deg(u[:, 1]), 9)
    out = np.empty((len(u), 3))
    for theta in np.unique(theta_deg):
        at = theta_deg == theta
        out[at] = _tip_at(prior, float(theta), np.ascontiguousarray(u[at, 0]))
    return out


def takes_holds(prior: Any) -> bool:
    """Whether ``prior`` answers whole sequences with their holds (``tip_sequences``)."""
    return hasattr(prior, "tip_sequences")


def prior_sequences_mm(prior: Any, X: Arrays) -> Arrays:
    """A dynamic prior's tips (T_i, 3) mm for sequences ``X`` of (T_i, 3) ``[pressure_mpa,
    theta_rad, hold_s]`` from rest, one angle per sequence (cached like :func:`prior_tip_mm`
    when the prior has a ``fingerprint``)."""
    thetas = []
    for i, x in enumerate(X):
        theta = np.round(np.rad2deg(x[:, 1]), 9)
        if np.any(theta != theta[0]):
            raise TwinError(f"sequence {i}: a dynamic prior runs one angle per sequence, got "
                            f"{np.unique(theta).tolist()} deg")
        thetas.append(float(theta[0]))
    fingerprint = getattr(prior, "fingerprint", None)
    keys = [(fingerprint, t, x[:, 0].tobytes(), x[:, 2].tobytes())
            for t, x in zip(thetas, X, strict=True)]
    out = [None if fingerprint is None else _PRIOR_CACHE.get(k) for k in keys]
    todo = [i for i, tip in enumerate(out) if tip is None]
    if todo:
        tips = prior.tip_sequences([thetas[i] for i in todo], [X[i][:, 0] for i in todo],
                                   [None] * len(todo), [X[i][:, 2] for i in todo])
        for i, tip in zip(todo, tips, strict=True):
            out[i] = np.asarray(tip, dtype=float)
            if fingerprint is not None:
                _remember(keys[i], out[i])
    return out


class HybridModel(ParamsMixin, RegressorMixin):
    """FEA prior + learned model (module docstring).

    Parameters
    ----------
    learner : estimator
        Unfitted template with ``fit(X_list, Y_list)`` and ``predict(X_list, warmup=)``.
    prior : object
        ``tip_at(theta_deg, pressure_mpa) -> (k, 3)`` tip positions in mm, or a dynamic prior
        with ``tip_sequences`` (module docstring).
    mode : {"residual", "input"}
        How the prior enters.

    Attributes
    ----------
    learner_ : estimator
        The fitted learner.
    prior_mean_, prior_scale_ : ndarray (3,)
        Training prior's column moments, mm (the input mode's standardisation).
    n_inputs_, n_outputs_ : int
        2 (``[pressure_mpa, theta_rad]``) or, with a dynamic prior, 3 (``+ hold_s``); 3.
    """

    def __init__(self, learner: Any, *, prior: Any, mode: str = "residual") -> None:
        self.learner = learner
        self.prior = prior
        self.mode = mode

    def _width(self) -> int:
        return 3 if takes_holds(self.prior) else 2

    def _priors(self, X: Arrays) -> Arrays:
        if takes_holds(self.prior):
            return prior_sequences_mm(self.prior, X)
        return [prior_tip_mm(self.prior, x) for x in X]

    def _inputs(self, X: Arrays, F: Arrays) -> Arrays:
        U = [x[:, :2] for x in X]
        if self.mode == "residual":
            return U
        return [np.hstack([u, (f - self.prior_mean_) / self.prior_scale_])
                for u, f in zip(U, F, strict=True)]

    def _check(self, X: Arrays) -> None:
        width = self._width()
        if X[0].shape[1] != width:
            names = "[pressure_mpa, theta_rad" + (", hold_s]" if width == 3 else "]")
            raise TwinError(f"the hybrid with this prior takes inputs {names}, got "
                            f"{X[0].shape[1]} columns")

    def fit(self, X_list: np.ndarray | Sequence[np.ndarray],
            Y_list: np.ndarray | Sequence[np.ndarray]) -> Self:
        """Fit the learner on the training sequences (inputs (T_i, 2), or (T_i, 3) with a
        dynamic prior; tips (T_i, 3) mm)."""
        if self.mode not in MODES:
            raise TwinError(f"mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        X = as_sequences(X_list, "X_list", np.float64)
        Y = as_sequences(Y_list, "Y_list", np.float64)
        check_pairs(X, Y)
        if Y[0].shape[1] != 3:
            raise TwinError(f"the hybrid predicts tips [x, y, z] mm, got {Y[0].shape[1]} "
                            "columns")
        self._check(X)
        F = self._priors(X)
        self.prior_mean_, self.prior_scale_ = column_moments(F)
        target = [y - f for y, f in zip(Y, F, strict=True)] if self.mode == "residual" else Y
        self.learner_ = clone(self.learner).fit(self._inputs(X, F), target)
        self.n_inputs_, self.n_outputs_ = self._width(), 3
        return self

    def predict(self, X_list: np.ndarray | Sequence[np.ndarray], *,
                warmup: np.ndarray | Sequence[np.ndarray] | None = None) -> Arrays:
        """Tip (T_i, 3) mm per sequence; ``warmup`` (list of (K_i, 3) measured tips) warm
        -starts the learner (:mod:`esn.warmstart`)."""
        check_is_fitted(self, "learner_")
        X = as_sequences(X_list, "X_list", np.float64)
        self._check(X)
        W = check_warmup(warmup, [len(x) for x in X], 3)
        F = self._priors(X)
        if self.mode == "input":
            return self.learner_.predict(self._inputs(X, F), warmup=W)
        if W is not None:
            W = [w - f[:len(w)] for w, f in zip(W, F, strict=True)]
        return [f + r for f, r in zip(F, self.learner_.predict(self._inputs(X, F), warmup=W),
                                      strict=True)]

    def save(self, folder: str | Path) -> Path:
        """Write the fitted model into ``folder`` (created): ``hybrid.json``, the learner
        (``learner.npz``, :func:`esn.save_model`) and the prior's curves (``prior.npz``; the
        prior must be an :class:`fea.surface.AngleInterpolatedCurves` of curves with
        ``pressures_mpa`` and ``tip_mm``, or a :class:`twin.dynamic.DynamicResponse` over
        one, whose record then goes into ``hybrid.json``, format version 2). Written in place
        (stage the folder for atomicity)."""
        from esn.io import save_model

        check_is_fitted(self, "learner_")
        dynamic = hasattr(self.prior, "record")
        surface = self.prior.surface if dynamic else self.prior
        curves = getattr(surface, "curves", None)
        if curves is None:
            raise TwinError(f"only a prior of fea.surface.AngleInterpolatedCurves (or a "
                            f"twin.dynamic.DynamicResponse) can be saved, got "
                            f"{type(self.prior).__name__}")
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        save_model(self.learner_, folder / "learner.npz")
        arrays = {}
        for k, (theta, c) in enumerate(curves.items()):
            arrays[f"theta{k}"] = np.array(theta)
            arrays[f"pressures{k}"] = np.asarray(c.pressures_mpa, float)
            arrays[f"tip{k}"] = np.asarray(c.tip_mm, float)
        np.savez(folder / "prior.npz", **arrays)
        meta = {"format": _FORMAT, "version": _VERSION_DYNAMIC if dynamic else _VERSION,
                "mode": self.mode, "n_curves": len(curves),
                "prior_mean": self.prior_mean_.tolist(),
                "prior_scale": self.prior_scale_.tolist()}
        if dynamic:
            meta["prior"] = self.prior.record()
        (folder / HYBRID_FILE).write_text(json.dumps(meta, indent=2))
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> HybridModel:
        """Read a model written by :meth:`save` (format version 1 or 2)."""
        from esn.io import load_model
        from fea.curve import ResponseCurve
        from fea.surface import AngleInterpolatedCurves
        from twin.dynamic import DynamicResponse

        folder = Path(folder)
        try:
            meta = json.loads((folder / HYBRID_FILE).read_text())
            with np.load(folder / "prior.npz") as data:
                curves = {}
                for k in range(meta["n_curves"]):
                    p = data[f"pressures{k}"]
                    theta = float(data[f"theta{k}"])
                    curves[theta] = ResponseCurve(theta, p, data[f"tip{k}"], np.zeros(len(p)))
        except (OSError, KeyError, ValueError) as exc:
            raise TwinError(f"{folder}: not a saved hybrid model ({exc})") from None
        versions = (_VERSION, _VERSION_DYNAMIC)
        if meta.get("format") != _FORMAT or meta.get("version") not in versions:
            raise TwinError(f"{folder / HYBRID_FILE}: format {meta.get('format')!r} version "
                            f"{meta.get('version')!r}, expected {_FORMAT!r} "
                            f"{' or '.join(map(str, versions))}")
        prior = AngleInterpolatedCurves(curves)
        if meta["version"] == _VERSION_DYNAMIC:
            prior = DynamicResponse.from_record(prior, meta.get("prior", {}))
        learner = load_model(folder / "learner.npz")
        model = cls(clone(learner), prior=prior, mode=meta["mode"])
        model.learner_ = learner
        model.prior_mean_ = np.asarray(meta["prior_mean"], float)
        model.prior_scale_ = np.asarray(meta["prior_scale"], float)
        model.n_inputs_, model.n_outputs_ = model._width(), 3
        return model
