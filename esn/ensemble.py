"""Ensembles of any sequence model: a mean and a calibrated interval per output.

``Ensemble(model, members=M)`` trains M copies of ``model``, each on a bootstrap resample of the
training sequences (whole sequences drawn with replacement, within each group when groups are
given) and, for models with a ``seed`` (ESN reservoirs, LSTM weights), with its own seed. The
prediction is the members' mean ``m``; their standard deviation ``s`` is the raw spread.

The raw spread of a few members is too narrow (it does not see the error every member shares),
so the interval is calibrated on the training data alone by a normalised split-conformal rule
(:mod:`esn.conformal`)::

    interval = m -+ q * (s + s0)

For every fold of the ``calibration`` scheme an ensemble of the same settings is trained on the
other sequences and predicts the held-out ones; per output column ``s0`` is a tenth of the
median held-out spread and ``q`` the conformal quantile of ``|y - m| / (s + s0)`` over every
held-out step. Schemes: ``"k-fold"`` by sequence (a new sequence of a seen group),
``"groups"`` (leave one group out: a new group), ``"interior"`` (leave out each group strictly
inside the range of the numeric group labels: a new group between trained ones), or several
joined by ``+`` (``"k-fold+interior"``: the larger ``q`` per output). With a known measurement
noise ``noise_sd`` in the training outputs, the noise is taken out of every held-out step in
quadrature, so that the interval is for the noise-free output (:func:`esn.conformal.scheme_scale`).

``calibration="new-group"`` is the interval for a new group between trained ones (a new print
at an unseen angle): the k-fold's within-group term, a group-effect term from ``group_sd``
(the standard deviation of a group's own offset, estimated by the caller from the trained
groups: Student's t with n - 1 degrees of freedom) and the interpolation term the interior
folds show beyond those two, growing with the gap geometry ``G = (g - a)(b - g)`` of the new
group's label between the trained labels around it, in quadrature
(:func:`esn.conformal.new_group_scale`, :func:`esn.conformal.gap_geometry`)::

    interval = m -+ sqrt((q^2 + kappa^2 G) (s + s0)^2 + b^2)

so its ``predict_interval`` takes the new sequences' ``groups``.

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

from esn.conformal import (
    SCHEMES,
    HeldOut,
    combined_scale,
    gap_geometry,
    interior_labels,
    new_group_scale,
)
from esn.cv import kfold_sequences
from esn.estimator import ParamsMixin, check_is_fitted, clone
from esn.sequences import as_sequences, check_pairs

__all__ = ["CALIBRATIONS", "Ensemble", "reseeded"]

#: Calibrations of the interval: one scheme of :data:`esn.conformal.SCHEMES` or several joined
#: by ``+`` (these are the ones with a use; any combination is accepted), or ``"new-group"``
#: (the k-fold and interior schemes with a group effect: module docstring).
CALIBRATIONS = ("k-fold", "groups", "interior", "k-fold+interior", "new-group")
_NEW_GROUP = "new-group"
_NEW_GROUP_SCHEMES = ("k-fold", "interior")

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
    calibration : str
        Folds of the calibration: ``"k-fold"`` by sequence, ``"groups"`` (leave one of
        ``fit``'s ``groups`` out), ``"interior"`` (leave out each group strictly inside the
        range of the numeric labels), or schemes joined by ``+`` (the larger ``q`` per output;
        module docstring, :mod:`esn.conformal`), or ``"new-group"`` (k-fold and interior
        folds with the group effect ``group_sd``: the interval for a new group between
        trained ones, :func:`esn.conformal.new_group_scale`).
    n_folds : int
        Folds of the k-fold calibration.
    noise_sd : float or sequence of float
        Known standard deviation of the measurement noise in the training outputs (one value,
        or one per output), >= 0, in the outputs' units; > 0 makes the interval one for the
        noise-free output (module docstring), 0 one for a new measurement.
    group_sd : float or sequence of float
        Standard deviation of a group's own effect (one value, or one per output), >= 0, in
        the outputs' units, estimated from the groups ``fit`` is given (``n - 1`` degrees of
        freedom); used by ``calibration="new-group"`` only.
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
        ``q``: conformal factor on ``s + s0`` (noise removed when ``noise_sd`` > 0), the
        largest of the schemes' (``"new-group"``: the within-group factor).
    interpolation_scale_ : ndarray (n_out,)
        ``kappa``: the interpolation factor on ``s + s0`` per unit of gap geometry (squared
        group-label units; 0 but for ``"new-group"``).
    group_labels_ : list of float or None
        The trained groups' labels that gap geometries are taken against (``"new-group"``),
        else None.
    group_half_width_ : ndarray (n_out,)
        ``b``: the spread-free half-width of the group effect, in the outputs' units (0 but
        for ``"new-group"`` with ``group_sd`` > 0).
    calibration_ : dict
        ``folds`` (the ``calibration``), ``n_folds`` and ``n_steps`` held out (over every
        scheme), and per scheme (``schemes``: name -> dict) its ``n_folds``, ``n_steps``,
        held-out ``rmse`` and robust ``sd``, ``scale`` and ``absolute_scale`` per output
        (:func:`esn.conformal.combined_scale`); ``held_out_groups`` of a group scheme;
        with ``"new-group"`` also ``new_group`` (its ``within_scale``,
        ``interpolation_scale``, ``group_half_width`` per output, ``n_groups``).
    held_out_ : dict
        Scheme name -> :class:`esn.conformal.HeldOut`: the calibration's held-out residuals,
        spreads and sequence indices (for diagnostics; not saved by
        :func:`esn.ensemble_io.save_ensemble`).
    n_inputs_, n_outputs_ : int
    """

    def __init__(self, estimator: Any, *, members: int = 8, bootstrap: bool = True,
                 level: float = 0.9, calibration: str = "k-fold", n_folds: int = 5,
                 noise_sd: float | Sequence[float] = 0.0,
                 group_sd: float | Sequence[float] = 0.0, seed: int = 0) -> None:
        self.estimator = estimator
        self.members = members
        self.bootstrap = bootstrap
        self.level = level
        self.calibration = calibration
        self.n_folds = n_folds
        self.noise_sd = noise_sd
        self.group_sd = group_sd
        self.seed = seed

    def _check_params(self) -> None:
        if not isinstance(self.members, int | np.integer) or self.members < 1:
            raise ValueError(f"members must be an integer >= 1, got {self.members!r}")
        if not 0.0 < self.level < 1.0:
            raise ValueError(f"level must be in (0, 1), got {self.level!r}")
        for name in ("noise_sd", "group_sd"):
            if np.any(np.asarray(getattr(self, name), float) < 0):
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if self.calibration == _NEW_GROUP:
            return
        parts = str(self.calibration).split("+")
        if not isinstance(self.calibration, str) or set(parts) - set(SCHEMES) \
                or len(set(parts)) < len(parts):
            raise ValueError(f"calibration must be one of {', '.join(SCHEMES)} or several "
                             f"joined by '+' (e.g. {CALIBRATIONS[-1]!r}), got "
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

    def _folds(self, scheme: str, g: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """(train, held-out) sequence indices of every fold of ``scheme``."""
        if scheme == "k-fold":
            return kfold_sequences(len(g), self.n_folds, seed=self.seed)
        if scheme == "groups":
            labels = np.unique(g).tolist()
            if len(labels) < 2:
                raise ValueError(f"calibration {self.calibration!r} needs groups with at least "
                                 f"2 labels, got {labels}")
        else:
            try:
                g = np.asarray(g, dtype=float)
                labels = interior_labels(g)
            except (TypeError, ValueError):
                raise ValueError(f"calibration {self.calibration!r} needs numeric group "
                                 f"labels (e.g. angles), got {np.unique(g).tolist()}") from None
            if not labels:
                raise ValueError(f"calibration {self.calibration!r} needs groups with at least "
                                 f"3 labels (one inside the range), got "
                                 f"{np.unique(g).tolist()}")
        return [(np.flatnonzero(g != lab), np.flatnonzero(g == lab)) for lab in labels]

    def _held_out(self, folds: list[tuple[np.ndarray, np.ndarray]], X: Arrays, Y: Arrays,
                  T: Arrays | None, g: np.ndarray, gaps: bool = False) -> HeldOut:
        """Residuals and spreads of an ensemble of these settings trained without, and
        predicting, each fold's held-out sequences; with ``gaps``, each held-out step's gap
        geometry against its fold's trained labels (numeric)."""
        true_past = getattr(self.estimator, "protocol", None) == "A"
        resid, spread, seq, gap = [], [], [], []
        for train, val in folds:
            if gaps:
                gap.append(np.repeat(gap_geometry(np.asarray(g[train], float),
                                                  np.asarray(g[val], float)),
                                     [len(X[i]) for i in val]))
            members = self._fit_members(_pick(X, train), _pick(Y, train), _pick(T, train),
                                        g[train])
            preds = self._member_predictions(members, _pick(X, val), _pick(T, val), None,
                                             _pick(Y, val) if true_past else None)
            resid.append(np.concatenate(_pick(Y, val)) - preds.mean(axis=0))
            spread.append(preds.std(axis=0))
            seq.append(np.concatenate([np.full(len(X[i]), i) for i in val]))
        return HeldOut(np.concatenate(resid), np.concatenate(spread), np.concatenate(seq),
                       np.concatenate(gap) if gaps else None)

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
            the ``"groups"`` scheme leaves one group out at a time (at least 2 groups), the
            ``"interior"`` one each group strictly inside the range of the labels (numeric,
            at least 3). None: one group.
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
        held, info = {}, {}
        new_group = self.calibration == _NEW_GROUP
        for scheme in _NEW_GROUP_SCHEMES if new_group else self.calibration.split("+"):
            folds = self._folds(scheme, g)
            held[scheme] = self._held_out(folds, X, Y, T, g,
                                          gaps=new_group and scheme == "interior")
            info[scheme] = {"n_folds": len(folds)}
            if scheme != "k-fold":
                info[scheme]["held_out_groups"] = [g[val[0]].item() for _, val in folds]
        self.scale_, self.spread_floor_, summary = combined_scale(
            held, level=self.level, noise_sd=self.noise_sd)
        self.group_half_width_ = np.zeros_like(self.scale_)
        self.interpolation_scale_ = np.zeros_like(self.scale_)
        self.group_labels_ = None
        extra = {}
        if new_group:
            self.group_labels_ = np.unique(np.asarray(g, float)).tolist()
            n_groups = len(self.group_labels_)
            self.scale_, self.interpolation_scale_, self.group_half_width_, extra = \
                new_group_scale(held["k-fold"], held["interior"], floor=self.spread_floor_,
                                level=self.level, noise_sd=self.noise_sd,
                                group_sd=self.group_sd, n_groups=n_groups)
            extra = {"new_group": {**extra, "n_groups": n_groups,
                                   "group_labels": self.group_labels_}}
        self.calibration_ = {
            "folds": self.calibration, "n_folds": sum(i["n_folds"] for i in info.values()),
            "n_steps": sum(len(h.residual) for h in held.values()),
            "schemes": {k: {**info[k], **summary[k]} for k in held}, **extra}
        self.held_out_ = held
        self.members_ = self._fit_members(X, Y, T, g)
        self.n_inputs_, self.n_outputs_ = X[0].shape[1], Y[0].shape[1]
        return self

    def predict_interval(self, X_list: np.ndarray | Sequence[np.ndarray], *,
                         groups: Sequence[float] | None = None,
                         times: Sequence[np.ndarray] | None = None,
                         warmup: Sequence[np.ndarray] | None = None,
                         y_true_past: Sequence[np.ndarray] | None = None
                         ) -> tuple[Arrays, Arrays, Arrays]:
        """Mean, lower and upper bound of the ``level`` interval: three lists of
        (T_i, n_out) arrays. ``groups``: one label per sequence, needed by a
        ``"new-group"`` ensemble (its interpolation term grows with the gap to the trained
        labels). ``times``, ``warmup`` and ``y_true_past`` go to every member's ``predict``
        (given ones only)."""
        check_is_fitted(self, "members_")
        X = as_sequences(X_list, "X_list", np.float64)
        preds = self._member_predictions(self.members_, X, times, warmup, y_true_past)
        mean = preds.mean(axis=0)
        factor2 = self.scale_**2 + self.interpolation_scale_**2 * self._gaps(X, groups)[:, None]
        half = np.hypot(np.sqrt(factor2) * (preds.std(axis=0) + self.spread_floor_),
                        self.group_half_width_)
        cuts = np.cumsum([len(x) for x in X])[:-1]
        return tuple(np.split(a, cuts) for a in (mean, mean - half, mean + half))

    def _gaps(self, X: Arrays, groups: Sequence[float] | None) -> np.ndarray:
        """Gap geometry of every step of ``X`` (zeros without trained labels to take it
        against)."""
        if self.group_labels_ is None:
            return np.zeros(sum(len(x) for x in X))
        if groups is None or len(groups) != len(X):
            raise ValueError(f"this ensemble's interval (calibration {self.calibration!r}) "
                             f"grows with the gap to the trained groups "
                             f"{self.group_labels_}: pass groups, one label per sequence "
                             f"({len(X)})")
        gap = gap_geometry(self.group_labels_, np.asarray(groups, float))
        return np.repeat(gap, [len(x) for x in X])

    def predict(self, X_list: np.ndarray | Sequence[np.ndarray], *,
                times: Sequence[np.ndarray] | None = None,
                warmup: Sequence[np.ndarray] | None = None,
                y_true_past: Sequence[np.ndarray] | None = None) -> Arrays:
        """The members' mean, list of (T_i, n_out) arrays (arguments as
        :meth:`predict_interval`; no groups needed)."""
        check_is_fitted(self, "members_")
        X = as_sequences(X_list, "X_list", np.float64)
        mean = self._member_predictions(self.members_, X, times, warmup, y_true_past).mean(0)
        return np.split(mean, np.cumsum([len(x) for x in X])[:-1])
