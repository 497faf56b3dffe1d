"""Split-conformal calibration of an ensemble's interval from held-out folds.

An ensemble (:class:`esn.Ensemble`) predicts a mean ``m`` and a member spread ``s`` per output.
Its interval ``m -+ q (s + s0)`` is calibrated on held-out predictions: models of the same
settings, trained without some sequences, predict them. For one set of folds (a *scheme*) the
normalised score of a held-out step is ``|y - m| / (s + s0)`` and ``q`` is its split-conformal
quantile (the ``ceil((n + 1) level)``-th smallest of n), per output column, so that a share
``level`` of the held-out steps falls inside.

**Schemes.** Which errors the interval is for decides which folds calibrate it:

- ``"k-fold"``: k-fold by sequence. The errors of a new sequence of a group seen in training.
- ``"groups"``: leave one group out (one label of ``groups`` at a time). The errors of a new
  group, also one outside the range of those trained on.
- ``"interior"``: leave out, one at a time, each group whose (numeric) label lies strictly
  inside the range of the labels. The errors of a new group BETWEEN trained ones: the held-out
  group still has trained groups on both sides (an interpolation, not an extrapolation).

Several schemes combine to the larger ``q`` per output (:func:`combined_scale`): a new input
that is both a new sequence and a new group must be covered for both kinds of error the
training data shows.

**Why the normalised score.** With a spread that grows where the members disagree (far from
the trained groups), ``q`` of the normalised score changes less between schemes than that of
the absolute error ``|y - m|`` (each scheme's ``absolute_scale`` in :func:`combined_scale`'s
summary): on the spa-twin bench, interior leave-one-angle-out over k-fold is 0.36-1.7 for the
normalised ``q`` of the ESNs and hybrids and 1.0-5.9 for their absolute one (the linear
baselines: about equal, 1.0-1.7 both; benchmarks/RESULTS.md), so a ``q`` calibrated on
held-out groups carries further to new ones.

**Known noise.** With a measurement noise of known standard deviation ``noise_sd`` in the
held-out targets (a camera's jitter), each residual holds the model's error and the noise,
independent. The noise is taken out of every held-out step in quadrature before the quantile,
``q^2 = Q_level((r^2 - (z noise_sd)^2) / (s + s0)^2)`` clipped at 0 (``z`` the normal quantile
of the level; :func:`scheme_scale`), so that the interval is for the noise-free output. On
errors proportional to the spread plus white noise this holds the level to within a point for
errors from a sixth of the noise to three times it (tests/test_conformal.py). Revisions 1-2
scaled the quantile of ``|r| / (s + s0)`` by ``sqrt(1 - noise_sd^2 / sd_r^2)`` instead, which
over-covered by up to 6 points where the noise dominates: divided by the spread, the noise
weighs most at the steps where the members agree. Without noise, ``q`` is the quantile of
``|r| / (s + s0)`` itself (the same order statistic).

**A new group** (:func:`new_group_scale`, the ensemble's ``calibration="new-group"``). The
error at a new group (a new print at an unseen angle) is three independent parts:

- the *within-group* error of a new sequence, the k-fold scheme's ``q_w (s + s0)``;
- the *group effect*: the new group's own offset from the groups trained on, of a standard
  deviation ``group_sd`` (per output, in the outputs' units) that the caller estimates from
  the n trained groups (n - 1 degrees of freedom; e.g. the spread of their offsets from a
  physical model). A model that learns the groups' average then errs by ``delta_new -
  mean(delta_1..n)``, whose 90 % prediction bound with an estimated sd is Student's
  ``t((1 + level) / 2, n - 1) sqrt(1 + 1 / n) group_sd`` (t(0.95, 3) = 2.353 for four groups,
  not 1.645): the half-width ``b``, which does not depend on the members' spread;
- the *interpolation* error of a group between trained ones, which neither of those holds. It
  is what the interior folds show beyond the other two: at their held-out steps the part
  ``kappa^2 = Q_level((r^2 - (q_w (s + s0))^2 - (z noise_sd)^2 - (z sqrt(1 + 1 / (n - 1))
  group_sd)^2) / ((s + s0)^2 G))`` (clipped at 0; ``z`` the normal quantile: the expected
  spread of the noise and of a held-out group's effect against n - 1 trained ones). It is
  carried in units of the members' spread, which grows with the distance to the trained
  groups, and per unit of the *gap geometry* ``G = (g - a)(b - g)`` of the group's label
  ``g`` between the nearest trained labels ``a < g < b`` (:func:`gap_geometry`): the error
  of interpolating a smooth response between a and b grows as G, zero at a trained label.
  A held-out interior group leaves a gap twice as wide as a real new one has (G four times
  as large at its middle), and the members' spread alone does not grow that much there
  (benchmarks/RESULTS.md: on the spa-twin bench the interval without G over-covers the
  angles between the prints).

The half-width is their quadrature sum, ``sqrt((q_w^2 + kappa^2 G) (s + s0)^2 + b^2)``, exact
for independent normal parts. Without gaps (``HeldOut.gap`` None) G is 1 throughout.

>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> spread = rng.uniform(0.5, 2.0, (2000, 1))
>>> held = HeldOut(rng.normal(0.0, 1.0, (2000, 1)) * spread, spread)
>>> q = scheme_scale(held, floor=np.zeros(1), level=0.9, noise_sd=0.0)
>>> bool(abs(q[0] - 1.645) < 0.1)  # residual / spread is a standard normal
True
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["CALIBRATION_REVISION", "SCHEMES", "HeldOut", "combined_scale", "conformal_quantile",
           "gap_geometry", "group_half_width", "interior_labels", "new_group_scale",
           "scheme_scale", "spread_floor"]

#: The fold schemes of the calibration (module docstring).
SCHEMES = ("k-fold", "groups", "interior")
#: Revision of the calibration rules: a cache of calibrated ensembles keys on it (2: the
#: new-group interpolation term per unit of gap geometry; 3: the known noise taken out of each
#: held-out step in quadrature, not by a factor on the quantile).
CALIBRATION_REVISION = 3
_FLOOR_SHARE = 0.1  # s0 as a share of the median held-out spread
_MAD = 1.4826  # median absolute value -> standard deviation of a normal distribution


@dataclass(frozen=True)
class HeldOut:
    """Held-out predictions of one scheme, every held-out step of every fold stacked.

    Attributes
    ----------
    residual : ndarray (n, k)
        Target minus the ensemble mean, in the outputs' units.
    spread : ndarray (n, k)
        The members' standard deviation at the same steps.
    sequence : ndarray (n,) of int, optional
        Index of the training sequence each step belongs to (steps of one sequence are
        correlated: the effective number of independent points is nearer the sequences').
    gap : ndarray (n,), optional
        Gap geometry (:func:`gap_geometry`) of each step's group against the groups its fold
        was trained on, in squared label units (interior folds).
    """

    residual: NDArray
    spread: NDArray
    sequence: NDArray | None = None
    gap: NDArray | None = None

    def rmse(self) -> NDArray:
        """Root mean square residual (k,)."""
        return np.sqrt(np.mean(self.residual**2, axis=0))

    def robust_sd(self) -> NDArray:
        """1.4826 x median absolute residual (k,): the sd of a normal, blind to outliers."""
        return _MAD * np.median(np.abs(self.residual), axis=0)


def conformal_quantile(scores: NDArray, level: float) -> NDArray:
    """Split-conformal quantile per column of ``scores`` (n, k): the ``ceil((n + 1) level)``-th
    smallest (the largest if that exceeds n)."""
    s = np.sort(np.asarray(scores, dtype=float), axis=0)
    rank = min(int(np.ceil((len(s) + 1) * level)), len(s))
    return s[rank - 1]


def interior_labels(groups: Sequence) -> list:
    """The distinct labels strictly between the smallest and the largest (numeric labels)."""
    labels = np.unique(np.asarray(groups, dtype=float))
    return labels[1:-1].tolist()


def gap_geometry(trained: Sequence[float], labels: ArrayLike) -> NDArray:
    """``G = (g - a)(b - g)`` for each label ``g`` between the nearest trained labels ``a <= g
    <= b`` (0 at a trained label), in squared label units (deg^2 for angles). Outside the
    trained range, ``(a - g)(b - g)`` of the two nearest trained labels (an extrapolation:
    G grows as the square of the distance).

    >>> gap_geometry([35, 60, 120, 145], [60, 90, 40, 30]).tolist()
    [0.0, 900.0, 100.0, 150.0]
    """
    t = np.unique(np.asarray(trained, dtype=float))
    if len(t) < 2:
        raise ValueError(f"a gap needs at least 2 trained labels, got {t.tolist()}")
    g = np.asarray(labels, dtype=float)
    hi = np.clip(np.searchsorted(t, g), 1, len(t) - 1)
    return np.abs((g - t[hi - 1]) * (t[hi] - g))


def spread_floor(spreads: Sequence[NDArray]) -> NDArray:
    """``s0`` (k,): a tenth of the median held-out spread over every scheme's steps (so that a
    point where the members agree still gets a width); 1 where the members agree everywhere
    (the interval is then a constant ``q``)."""
    floor = _FLOOR_SHARE * np.median(np.concatenate(spreads), axis=0)
    return np.where(floor > 0, floor, 1.0)


def _noise_free_quantile(residual: NDArray, width: NDArray | float, level: float,
                         noise_sd: float | NDArray) -> NDArray:
    """``sqrt(Q_level((r^2 - (z noise_sd)^2) / width^2))`` per column (k,), clipped at 0
    (module docstring, "Known noise")."""
    from scipy.stats import norm

    z = norm.ppf(0.5 + level / 2.0)
    scores = (residual**2 - (z * np.asarray(noise_sd, float)) ** 2) / np.square(width)
    return np.sqrt(np.clip(conformal_quantile(scores, level), 0.0, None))


def scheme_scale(held: HeldOut, *, floor: NDArray, level: float,
                 noise_sd: float | NDArray) -> NDArray:
    """``q`` (k,) of one scheme: the conformal quantile of the normalised score ``|r| / (s +
    s0)`` with the known noise taken out of each step in quadrature (module docstring)."""
    return _noise_free_quantile(held.residual, held.spread + floor, level, noise_sd)


def combined_scale(held: Mapping[str, HeldOut], *, level: float,
                   noise_sd: float | NDArray) -> tuple[NDArray, NDArray, dict]:
    """``q`` (k,) and ``s0`` (k,) of several schemes (their larger ``q`` per output), and a
    summary per scheme (``n_steps``, held-out ``rmse`` and robust ``sd``, ``scale`` and
    ``absolute_scale`` per output, as lists). ``absolute_scale`` is the noise-free conformal
    quantile of ``|r|`` itself, in the outputs' units: the half-width an absolute score would
    give, kept to compare how each score carries across schemes."""
    floor = spread_floor([h.spread for h in held.values()])
    scales, info = [], {}
    for name, h in held.items():
        q = scheme_scale(h, floor=floor, level=level, noise_sd=noise_sd)
        scales.append(q)
        info[name] = {"n_steps": len(h.residual), "rmse": h.rmse().tolist(),
                      "sd": h.robust_sd().tolist(), "scale": q.tolist(),
                      "absolute_scale": _noise_free_quantile(h.residual, 1.0, level,
                                                             noise_sd).tolist()}
    return np.max(scales, axis=0), floor, info


def group_half_width(group_sd: float | NDArray, n_groups: int, level: float) -> NDArray:
    """``b`` (k,) or scalar: the ``level`` prediction half-width of a new group's effect
    against the mean of ``n_groups`` trained ones, ``t((1 + level) / 2, n - 1) sqrt(1 + 1 / n)
    group_sd``, for a ``group_sd`` estimated from those groups (module docstring); 0 where
    ``group_sd`` is 0."""
    from scipy.stats import t as student_t

    sd = np.asarray(group_sd, dtype=float)
    if not np.any(sd > 0):
        return np.zeros_like(sd)
    if n_groups < 2:
        raise ValueError(f"a group effect (group_sd > 0) needs at least 2 groups to have "
                         f"been estimated from, got {n_groups}")
    return student_t.ppf(0.5 + level / 2.0, n_groups - 1) * np.sqrt(1.0 + 1.0 / n_groups) * sd


def new_group_scale(kfold: HeldOut, interior: HeldOut, *, floor: NDArray, level: float,
                    noise_sd: float | NDArray, group_sd: float | NDArray, n_groups: int
                    ) -> tuple[NDArray, NDArray, NDArray, dict]:
    """The interval for a new group between trained ones (module docstring): the within-group
    factor ``q_w`` (k,) and the interpolation factor ``kappa`` (k,) on ``s + s0`` (kappa per
    unit of gap geometry where ``interior.gap`` is given), the spread-free half-width ``b``
    (k,) in the outputs' units, and a summary (``within_scale``, ``interpolation_scale``,
    ``group_half_width``, as lists). The half-width is ``sqrt((q_w^2 + kappa^2 G) (s + s0)^2
    + b^2)``.

    Parameters
    ----------
    kfold, interior : HeldOut
        The k-fold scheme's held-out steps (a new sequence of a trained group) and the
        interior scheme's (a held-out group between trained ones; with ``gap``, the
        interpolation term is per unit of gap geometry).
    floor : ndarray (k,)
        ``s0``.
    level : float
        Share the interval is to hold.
    noise_sd, group_sd : float or ndarray (k,)
        Known measurement noise in the targets, and the sd of a group's own effect (estimated
        from the ``n_groups`` trained groups), in the outputs' units.
    n_groups : int
        Groups trained on (the final ensemble's; the interior folds' models had one fewer).
    """
    from scipy.stats import norm

    q_w = scheme_scale(kfold, floor=floor, level=level, noise_sd=noise_sd)
    b = np.broadcast_to(group_half_width(group_sd, n_groups, level), q_w.shape)
    z = norm.ppf(0.5 + level / 2.0)
    width = interior.spread + floor
    gap = np.ones(len(width)) if interior.gap is None else np.asarray(interior.gap, float)
    if np.any(gap <= 0):
        raise ValueError("every interior held-out step needs a gap geometry > 0 (a group "
                         "strictly between two trained ones)")
    held_group = np.asarray(group_sd, float) * np.sqrt(1.0 + 1.0 / max(n_groups - 1, 1))
    known = (q_w * width) ** 2 + (z * np.asarray(noise_sd, float)) ** 2 + (z * held_group) ** 2
    kappa2 = np.clip(conformal_quantile((interior.residual**2 - known)
                                        / (width**2 * gap[:, None]), level), 0.0, None)
    info = {"within_scale": q_w.tolist(), "interpolation_scale": np.sqrt(kappa2).tolist(),
            "group_half_width": b.tolist()}
    return q_w, np.sqrt(kappa2), np.array(b, dtype=float), info
