"""The model's own predictive spread: how far its tip is from a measurement, from CV residuals.

A k-fold cross-validation by sequence on the model's training data gives residuals
``r = prediction - measurement`` of sequences the fitted model has not seen. Their robust
standard deviation (1.4826 x the median absolute deviation, so a tracking outlier does not
count) per axis is the model's spread; it is resolved

- over pressure, in bins of ``bin_mpa`` (linear interpolation between bin centres, constant
  beyond the ends), because the error grows where the actuator bends most;
- over the first steps of a sequence, as a factor per step and axis, because a reservoir that
  restarts from rest has a transient there (the CV residuals of the first step of the bench's
  sequences spread 4 times wider in x than the later ones).

It also remembers the range of commands it was measured on: outside it the model extrapolates
and its residuals say nothing about the actuator (:mod:`twin.detect` does not score them).

>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> p = rng.uniform(0.1, 0.6, 4000)
>>> r = rng.normal(0.0, 1.0, (4000, 3)) * (0.2 + p)[:, None]   # spread grows with pressure
>>> s = PredictiveSpread.from_residuals(r, p, np.full(4000, 9))
>>> [round(v, 1) for v in s.sigma_mm(0.5, 9)]
[0.7, 0.7, 0.7]
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from twin.errors import TwinError

__all__ = ["PredictiveSpread", "cv_residuals"]

_MAD = 1.4826  # MAD -> standard deviation of a normal distribution


def _robust_sd(r: np.ndarray) -> np.ndarray:
    med = np.median(r, axis=0)
    return _MAD * np.median(np.abs(r - med), axis=0)


@dataclass(frozen=True)
class PredictiveSpread:
    """Per-axis spread of model - measurement over pressure and the first steps of a sequence.

    Attributes
    ----------
    pressures_mpa : ndarray, shape (n_bins,)
        Bin centres, MPa (increasing).
    sd_mm : ndarray, shape (n_bins, 3)
        Robust standard deviation per bin and axis (x, y, z), mm.
    start_factor : ndarray, shape (n_start, 3)
        Spread of step k of a sequence (k < n_start) over that of the later steps.
    pressure_range_mpa : tuple of float
        Lowest and highest command of the data it was measured on, MPa.
    floor : float
        Lower bound of the factor by which :mod:`twin.detect` may rescale this spread at a run's
        start (1: a run is never judged tighter than the CV said; 0 for :meth:`unit`).
    """

    pressures_mpa: np.ndarray
    sd_mm: np.ndarray
    start_factor: np.ndarray
    pressure_range_mpa: tuple[float, float]
    floor: float = 1.0

    @classmethod
    def from_residuals(
        cls,
        residual_mm: np.ndarray,
        pressure_mpa: np.ndarray,
        seq_step: np.ndarray,
        *,
        bin_mpa: float = 0.05,
        n_start: int = 3,
        min_count: int = 20,
        min_sd_mm: float = 0.05,
    ) -> PredictiveSpread:
        """Spread from residuals (n, 3) mm at commands (n,) MPa and sequence steps (n,).

        Bins with fewer than ``min_count`` residuals are dropped; every spread is at least
        ``min_sd_mm``.
        """
        r = np.asarray(residual_mm, dtype=float).reshape(-1, 3)
        p = np.asarray(pressure_mpa, dtype=float).reshape(-1)
        k = np.asarray(seq_step).reshape(-1)
        if not len(r) == len(p) == len(k):
            raise TwinError(f"residual_mm, pressure_mpa and seq_step must have one row per "
                             f"step, got {len(r)}, {len(p)} and {len(k)}")
        ok = np.isfinite(r).all(axis=1) & np.isfinite(p)
        r, p, k = r[ok], p[ok], k[ok]
        late = k >= n_start
        if late.sum() < min_count:
            raise TwinError(f"need >= {min_count} finite residuals beyond step {n_start} of "
                             f"their sequences, got {int(late.sum())}")
        bins = np.round(p / bin_mpa).astype(int)
        centres, sds = [], []
        for b in np.unique(bins[late]):
            sel = late & (bins == b)
            if sel.sum() >= min_count:
                centres.append(b * bin_mpa)
                sds.append(np.maximum(_robust_sd(r[sel]), min_sd_mm))
        if not centres:
            sds, centres = [np.maximum(_robust_sd(r[late]), min_sd_mm)], [float(np.median(p))]
        late_sd = np.maximum(_robust_sd(r[late]), min_sd_mm)
        factors = []
        for step in range(n_start):
            sel = k == step
            sd = _robust_sd(r[sel]) if sel.sum() >= min_count else late_sd
            factors.append(np.maximum(sd / late_sd, 1.0))
        return cls(np.array(centres), np.array(sds), np.array(factors).reshape(-1, 3),
                   (float(p.min()), float(p.max())))

    @classmethod
    def unit(cls) -> PredictiveSpread:
        """1 mm everywhere, any command: the detector then learns the scale at a run's start."""
        return cls(np.zeros(1), np.ones((1, 3)), np.ones((0, 3)), (-math.inf, math.inf), 0.0)

    def sigma_mm(self, pressure_mpa: float, seq_step: int) -> list[float]:
        """Spread (x, y, z) in mm at a command and the step of the sequence (plain floats)."""
        pc = self.pressures_mpa
        if pc.size == 1 or pressure_mpa <= pc[0]:
            sd = self.sd_mm[0]
        elif pressure_mpa >= pc[-1]:
            sd = self.sd_mm[-1]
        else:
            i = int(np.searchsorted(pc, pressure_mpa)) - 1
            w = (pressure_mpa - pc[i]) / (pc[i + 1] - pc[i])
            sd = self.sd_mm[i] * (1.0 - w) + self.sd_mm[i + 1] * w
        if seq_step < len(self.start_factor):
            sd = sd * self.start_factor[seq_step]
        return sd.tolist()


def cv_residuals(model: Any, X: list[np.ndarray], Y: list[np.ndarray], *, n_folds: int = 5,
                 seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Residuals of a k-fold CV by sequence: clones of ``model`` fitted on the other folds.

    Parameters
    ----------
    model : estimator with fit(X_list, Y_list) and predict(X_list)
    X, Y : lists of (T_i, 2) inputs ``[pressure_mpa, theta_rad]`` and (T_i, 3) tips, mm

    Returns
    -------
    residual_mm (n, 3), pressure_mpa (n,), seq_step (n,)
        Prediction - measurement of every step of every held-out sequence.
    """
    from esn.cv import kfold_sequences
    from esn.estimator import clone

    r, p, k = [], [], []
    for train, val in kfold_sequences(len(X), n_folds, seed=seed):
        fitted = clone(model).fit([X[i] for i in train], [Y[i] for i in train])
        for i, pred in zip(val, fitted.predict([X[i] for i in val]), strict=True):
            r.append(np.asarray(pred) - Y[i])
            p.append(X[i][:, 0])
            k.append(np.arange(len(X[i])))
    return np.concatenate(r), np.concatenate(p), np.concatenate(k)
