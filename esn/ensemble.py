"""Ensembles of any sequence model: a mean and a calibrated interval per output.

``Ensemble(model, members=M)`` trains M copies of ``model``, each on a bootstrap resample of the
training sequences (whole sequences drawn with replacement, within each group when groups are
given) and, for models with a ``seed`` (ESN reservoirs, LSTM weights), with its own seed. The
prediction is the members' mean ``m``; their standard deviation ``s`` is the raw spread.

The raw spread of a few members is too narrow (it does not see the error every member shares),
so the interval is calibrated on the training data alone by a normalised split-conformal rule::

    interval = m -+ q * (s + s0)

For every fold of a cross-validation — k-fold by sequence, or (``calibration="groups"``) leave
one group out (e.g. the angle of each sequence: the errors are then those of an unseen
group) — an ensemble of the same settings is trained on the other folds and predicts the
held-out sequences. Per output column, ``s0`` is a tenth of the median held-out spread (so
that a point where the members agree still gets a width) and ``q`` the conformal quantile of
``|y - m| / (s + s0)`` over every held-out step (the ``ceil((n + 1) level)`` -th smallest), so
that a share ``level`` of the held-out steps falls inside: the interval of a new measurement.

With a known measurement noise ``noise_sd`` (a sensor's jitter, e.g. a camera tracking a
static marker) the interval is for the noise-free output instead: the held-out residuals hold
the model's error and the noise, independent, so ``q`` is scaled by
``sqrt(1 - noise_sd**2 / sd_r**2)``, ``sd_r`` their robust standard deviation
(1.4826 x median absolute residual, blind to tracking outliers).

Any model with ``fit(X_list, Y_list)`` and ``predict(X_list, warmup=...)`` works: ESN,
PerAxisESN, ARX, WindowedLinear, Standardized, the LSTM (pass ``times``).

>>> import numpy as np
>>> from esn import ARX
>>> rng = np.random.default_rng(0)
>>> X = [rng.uniform(0.0, 1.0, (60, 1)) for _ in range(12)]
>>> Y = [0.5 * x + rng.normal(0.0, 0.1, x.shape) for x in X]
>>> ens = Ensemble(ARX(na=1, nb=1), members=4, seed=0).fit(X, Y)
>>> mean, lo, hi = ens.predict_interval(X)
>>> inside = np.mean([(lo[i] <= Y[i]) & (Y[i] <= hi[i]) for i in range(12)])
>>> bool(0.85 < inside < 0.95)
True
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Self

import numpy as np

from esn.cv import kfold_sequences
from esn.estimator import ParamsMixin, check_is_fitted, clone
from esn.sequences import as_sequences, check_pairs

__all__ = ["CALIBRATIONS", "Ensemble", "conformal_quantile", "reseeded"]

#: Folds of the interval's calibration: k-fold by sequence, or leave one group out.
CALIBRATIONS = ("k-fold", "groups")
_FLOOR_SHARE = 0.1  # s0 as a share of the median held-out spread
_MAD = 1.4826  # median absolute value -> standard deviation of a normal distribution

Arrays = list[np.ndarray]


def _is_estimator(value: Any) -> bool:
    return hasattr(value, "get_params") and hasattr(value, "fit")


def reseeded(model: Any, key: int) -> Any:
    """An unfitted clone of ``model`` whose every ``seed`` parameter (also those of inner
    estimators: a PerAxisESN's axes, a Standardized or hybrid's model) is replaced by a seed
    drawn from ``(seed, key)``; ``key = 0`` keeps the seeds as they are."""
    params = {}
    for name, value in model.get_params().items():
        if name == "seed" and key and value is not None:
            value = int(np.random.default_rng([int(value), key]).integers(2**31))
        elif _is_estimator(value):
            value = reseeded(value, key)
        elif isinstance(value, list | tuple) and value and all(map(_is_estimator, value)):
            value = type(value)(reseeded(v, key) for v in value)
        params[name] = value
    return clone(model, **params)


def conformal_quantile(scores: np.ndarray, level: float) -> np.ndarray:
    """Split-conformal quantile per column of ``scores`` (n, k): the ``ceil((n + 1) level)``-th
    smallest (the largest if that exceeds n)."""
    s = np.sort(np.asarray(scores, dtype=float), axis=0)
    rank = min(int(np.ceil((len(s) + 1) * level)), len(s))
    return s[rank - 1]


def _pick(seqs: Arrays | None, idx: np.ndarray) -> Arrays | None:
    return None if seqs is None else [seqs[i] for i in idx]


class Ensemble(ParamsMixin):
    """Bootstrap and seed ensemble of a sequence model with a calibrated interval.

    Parameters
    ----------
    estimator : estimator
        Unfitted template with ``fit(X_list, Y_list)`` and ``predict(X_list, warmup=)``.
    members : int
        Number of members M, >= 1.
    bootstrap : bool
        Train each member on a resample (with replacement) of the training sequences; else
        every member sees them all and only the seeds differ.
    level : float
        Share of held-out steps the interval is calibrated to hold, in (0, 1).
    calibration : {"k-fold", "groups"}
        Folds of the calibration: k-fold by sequence, or leave one group out (``fit``'s
        ``groups``; the errors of an unseen group).
    n_folds : int
        Folds of the k-fold calibration.
    noise_sd : float or sequence of float
        Known standard deviation of the measurement noise in the training outputs (one value,
        or one per output), >= 0, in the outputs' units; > 0 makes the interval one for the
        noise-free output (module docstring), 0 one for a new measurement.
    seed : int
        Seed of the resamples and of the calibration folds. Member 0 keeps the template's own
        seeds; member k draws its seeds from (template seed, k) (:func:`reseeded`).

    Attributes
    ----------
    members_ : list of estimator
        The fitted members.
    spread_floor_ : ndarray (n_out,)
        ``s0``: a tenth of the median held-out member spread, in the outputs' units (1 where
        the members agree everywhere: the interval is then a constant ``q``).
    scale_ : ndarray (n_out,)
        ``q``: conformal factor on ``s + s0`` (noise removed when ``noise_sd`` > 0).
    calibration_ : dict
        ``folds`` (``"groups"`` or ``"k-fold"``), ``n_folds``, ``n_steps`` held out, the
        held-out ``rmse`` and robust ``sd`` per output and the ``noise_factor`` applied to
        ``q`` per output.
    n_inputs_, n_outputs_ : int
    """

    def __init__(self, estimator: Any, *, members: int = 8, bootstrap: bool = True,
                 level: float = 0.9, calibration: str = "k-fold", n_folds: int = 5,
                 noise_sd: float | Sequence[float] = 0.0, seed: int = 0) -> None:
        self.estimator = estimator
        self.members = members
        self.bootstrap = bootstrap
        self.level = level
        self.calibration = calibration
        self.n_folds = n_folds
        self.noise_sd = noise_sd
        self.seed = seed

    def _check_params(self) -> None:
        if not isinstance(self.members, int | np.integer) or self.members < 1:
            raise ValueError(f"members must be an integer >= 1, got {self.members!r}")
        if not 0.0 < self.level < 1.0:
            raise ValueError(f"level must be in (0, 1), got {self.level!r}")
        if np.any(np.asarray(self.noise_sd, float) < 0):
            raise ValueError(f"noise_sd must be >= 0, got {self.noise_sd!r}")
        if self.calibration not in CALIBRATIONS:
            raise ValueError(f"calibration must be one of {', '.join(CALIBRATIONS)}, got "
                             f"{self.calibration!r}")

    def _fit_members(self, X: Arrays, Y: Arrays, times: Arrays | None,
                     groups: np.ndarray) -> list[Any]:
        rng = np.random.default_rng(self.seed)
        out = []
        for k in range(self.members):
            idx = np.arange(len(X))
            if self.bootstrap:
                idx = np.concatenate([rng.choice(np.flatnonzero(groups == g),
                                                 np.sum(groups == g))
                                      for g in np.unique(groups)])
            kw = {} if times is None else {"times": [times[i] for i in idx]}
            out.append(reseeded(self.estimator, k).fit([X[i] for i in idx],
                                                        [Y[i] for i in idx], **kw))
        return out

    @staticmethod
    def _member_predictions(members: list[Any], X: Arrays, times: Arrays | None,
                            warmup: Arrays | None, y_true_past: Arrays | None) -> np.ndarray:
        """Stacked member predictions (M, total steps, n_out)."""
        kw: dict[str, Any] = {} if warmup is None else {"warmup": warmup}
        if times is not None:
            kw["times"] = times
        if y_true_past is not None:
            kw["y_true_past"] = y_true_past
        return np.stack([np.concatenate(m.predict(X, **kw)) for m in members])

    def fit(self, X_list: np.ndarray | Sequence[np.ndarray],
            Y_list: np.ndarray | Sequence[np.ndarray], *, groups: Sequence | None = None,
            times: Sequence[np.ndarray] | None = None) -> Self:
        """Fit the members and calibrate the interval (module docstring); returns self.

        Parameters
        ----------
        X_list, Y_list : lists of (T_i, n_in) and (T_i, n_out) arrays
        groups : sequence, optional
            One label per sequence (e.g. its angle). Resamples are drawn within each group;
            ``calibration="groups"`` leaves one group out at a time (at least 2 groups).
            None: one group.
        times : list of (T_i,) arrays, optional
            Step times, passed to the members' ``fit`` and ``predict`` (the LSTM's).
        """
        self._check_params()
        X = as_sequences(X_list, "X_list", np.float64)
        Y = as_sequences(Y_list, "Y_list", np.float64)
        check_pairs(X, Y)
        g = np.zeros(len(X), int) if groups is None else np.asarray(groups)
        if len(g) != len(X):
            raise ValueError(f"groups must have one label per sequence ({len(X)}), "
                             f"got {len(g)}")
        T = None if times is None else [np.asarray(t, float) for t in times]
        labels = np.unique(g)
        if self.calibration == "groups":
            if len(labels) < 2:
                raise ValueError("calibration='groups' needs groups with at least 2 labels, "
                                 f"got {labels.tolist()}")
            folds = [(np.flatnonzero(g != lab), np.flatnonzero(g == lab)) for lab in labels]
        else:
            folds = kfold_sequences(len(X), self.n_folds, seed=self.seed)
        true_past = getattr(self.estimator, "protocol", None) == "A"
        resid, spread = [], []
        for train, val in folds:
            members = self._fit_members(_pick(X, train), _pick(Y, train), _pick(T, train),
                                        g[train])
            preds = self._member_predictions(members, _pick(X, val), _pick(T, val), None,
                                             _pick(Y, val) if true_past else None)
            resid.append(np.abs(np.concatenate(_pick(Y, val)) - preds.mean(axis=0)))
            spread.append(preds.std(axis=0))
        r, s = np.concatenate(resid), np.concatenate(spread)
        floor = _FLOOR_SHARE * np.median(s, axis=0)
        self.spread_floor_ = np.where(floor > 0, floor, 1.0)  # identical members: 1 unit
        sd_r = _MAD * np.median(r, axis=0)
        noise = np.broadcast_to(np.asarray(self.noise_sd, float), sd_r.shape)
        with np.errstate(divide="ignore", invalid="ignore"):
            factor = np.sqrt(np.clip(1.0 - noise**2 / sd_r**2, 0.0, 1.0))
        factor = np.where(noise > 0, factor, 1.0)
        self.scale_ = conformal_quantile(r / (s + self.spread_floor_), self.level) * factor
        self.calibration_ = {"folds": self.calibration, "n_folds": len(folds),
                             "n_steps": len(r), "rmse": np.sqrt(np.mean(r**2, axis=0)).tolist(),
                             "sd": sd_r.tolist(), "noise_factor": factor.tolist()}
        self.members_ = self._fit_members(X, Y, T, g)
        self.n_inputs_, self.n_outputs_ = X[0].shape[1], Y[0].shape[1]
        return self

    def predict_interval(self, X_list: np.ndarray | Sequence[np.ndarray], *,
                         times: Sequence[np.ndarray] | None = None,
                         warmup: Sequence[np.ndarray] | None = None,
                         y_true_past: Sequence[np.ndarray] | None = None
                         ) -> tuple[Arrays, Arrays, Arrays]:
        """Mean, lower and upper bound of the ``level`` interval: three lists of
        (T_i, n_out) arrays. ``times``, ``warmup`` and ``y_true_past`` go to every member's
        ``predict`` (given ones only)."""
        check_is_fitted(self, "members_")
        X = as_sequences(X_list, "X_list", np.float64)
        preds = self._member_predictions(self.members_, X, times, warmup, y_true_past)
        mean = preds.mean(axis=0)
        half = self.scale_ * (preds.std(axis=0) + self.spread_floor_)
        cuts = np.cumsum([len(x) for x in X])[:-1]
        return tuple(np.split(a, cuts) for a in (mean, mean - half, mean + half))

    def predict(self, X_list: np.ndarray | Sequence[np.ndarray], **kwargs: Any) -> Arrays:
        """The members' mean, list of (T_i, n_out) arrays (arguments as
        :meth:`predict_interval`)."""
        return self.predict_interval(X_list, **kwargs)[0]
