"""A hybrid told each step's hold: FEA prior through hysteresis, an ESN, and a viscoelastic lag.

A printed TPU actuator (and the virtual bench) does not reach its static tip at once: after a
new command it settles fast (about a second) and creeps (tens of seconds), and the camera
records it at the end of the hold. A model that sees only the command per step cannot know how
far it got, so its error in travel changes from one sequence to the next with the holds
(benchmarks/RESULTS.md, issue 19). This model takes the hold as a third input,
``u = [pressure_mpa, theta_rad, hold_s]``, and predicts, per step k of a sequence::

    f_k = [prior(theta, P_r(p)_k) for r in radii_mpa]     FEA tip at play-operator pressures
    z_k = [1; p_k; theta; x_k]                           the ESN's readout features
    s_k = W [z_k; f_k]                                   the static tip it moves toward, mm
    y_i,k = c_i s_k + (y_i,k-1 - c_i s_k) exp(-hold_k / tau_i),   y_k = y_1,k + y_2,k

``P_r`` is the play operator of radius r (hysteresis; r = 0 is the command itself; this
and the stages are the forms of :mod:`twin.lag`, shared with the virtual bench), the ESN
(any fitted :class:`esn.ESN` on ``[p, theta]``, without feedback) carries what the prior lacks,
and the two first-order stages are fast settling (``settle_tau_s``, share ``1 -
creep_fraction``) and creep (``creep_tau_s``, share ``creep_fraction``): exact for a command
held constant over its hold. Every sequence starts at rest, ``y_i = c_i s_rest``. The lag is
linear and W constant, so ``y = W L[z; f]``: the readout W is one ridge regression on the lagged
features. The time constants and radii are hyperparameters (chosen by cross-validation on the
training sequences, ``benchmarks/bench_settling.py``). :class:`SettlingRunner` steps the model
online at a fixed angle for :class:`twin.Twin` (``Twin.step(p, tip, hold_s=...)``).

>>> import numpy as np
>>> r = Relaxation(settle_tau_s=1.0, creep_tau_s=10.0, creep_fraction=0.0)
>>> r.filter(np.ones((2, 1)), np.array([1.0, 1.0]), np.zeros(1)).round(4).ravel().tolist()
[0.6321, 0.8647]
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Self

import numpy as np

from esn.estimator import ParamsMixin, RegressorMixin, check_is_fitted
from esn.ridge import RidgeAccumulator
from twin import lag
from twin.errors import TwinError
from twin.fast import FastESNStepper, is_fast_steppable
from twin.lag import play_operators, play_scalar, relax

__all__ = ["SETTLING_FILE", "Relaxation", "SettlingHybrid", "SettlingRunner",
           "default_learner", "play_operators"]

#: The header file of a saved :class:`SettlingHybrid` folder.
SETTLING_FILE = "settling.json"
_FORMAT = "spa-twin.settling"
_VERSION = 1
_GRID_MPA = 0.0005  # spacing of the prior's line at a fixed angle in the online runner


@dataclass(frozen=True)
class Relaxation:
    """Two first-order stages over a step's hold: fast settling and slow creep.

    The defaults are the 5-fold CV choice on the shipped bench's training split
    (``benchmarks/bench_settling.py``).

    Attributes
    ----------
    settle_tau_s, creep_tau_s : float
        Time constants, s (> 0).
    creep_fraction : float
        Share of a change that arrives by creep, in [0, 1).
    """

    settle_tau_s: float = 0.8
    creep_tau_s: float = 30.0
    creep_fraction: float = 0.08

    def __post_init__(self) -> None:
        if not (self.settle_tau_s > 0 and self.creep_tau_s > 0
                and 0 <= self.creep_fraction < 1):
            raise TwinError(f"relaxation needs time constants > 0 s and a creep fraction in "
                            f"[0, 1), got {self.settle_tau_s!r} s, {self.creep_tau_s!r} s, "
                            f"{self.creep_fraction!r}")

    @property
    def stages(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """``(share, tau_s)`` of the settling and the creep stage."""
        return ((1.0 - self.creep_fraction, self.settle_tau_s),
                (self.creep_fraction, self.creep_tau_s))

    def filter(self, F: np.ndarray, hold_s: np.ndarray, rest: np.ndarray) -> np.ndarray:
        """The lagged rows (T, n) of ``F`` (T, n) over holds (T,) s, starting at ``rest`` (n,)."""
        out = np.zeros_like(F, dtype=float)
        for share, tau in self.stages:
            out += lag.stage_ends(share * np.asarray(F, dtype=float),
                                  lag.decay(hold_s, tau)[:, None],
                                  share * np.asarray(rest, dtype=float))
        return out


def default_learner(n_reservoir: int = 300, *, ridge: float = 0.1, seed: int = 42):
    """The reservoir a :class:`SettlingHybrid` is fitted with by default (the study's fixed
    ESN: spectral radius 0.95, sparsity 0.97, readout ``[1; u; x]``; what
    ``benchmarks/bench_settling.py`` chose the lag constants with)."""
    from esn import ESN

    return ESN(n_reservoir=n_reservoir, spectral_radius=0.95, sparsity=0.97, ridge=ridge,
               readout="1_u_x", seed=seed)


def _as_list(arrays: Any) -> list:
    """One (T, n) array as a list of one; a list of sequences as it is."""
    return [arrays] if isinstance(arrays, np.ndarray) and arrays.ndim == 2 else list(arrays)


class SettlingHybrid(ParamsMixin, RegressorMixin):
    """FEA prior at play-operator pressures + ESN features, lagged over each step's hold.

    Parameters
    ----------
    learner : esn.ESN
        Unfitted; it sees ``[pressure_mpa, theta_rad]`` and must have no output feedback. Its
        ``ridge`` regularises the joint readout.
    prior : object
        ``tip_at(theta_deg, pressure_mpa (k,)) -> (k, 3)`` mm, e.g.
        :class:`fea.surface.AngleInterpolatedCurves` of the nominal FEA curves.
    radii_mpa : tuple of float
        Play-operator radii (>= 0), MPa, at which the prior is read (default: the 5-fold CV
        choice on the shipped bench's training split, ``benchmarks/bench_settling.py``).
    relaxation : Relaxation

    Attributes
    ----------
    learner_ : esn.ESN
        The fitted reservoir (its own readout is not used).
    readout_ : ndarray, shape (3, n_features + 3 len(radii_mpa))
        W of the module docstring.
    pressure_max_mpa_ : float
        The highest training command (the online runner's prior line ends there).
    """

    def __init__(self, learner: Any, *, prior: Any, radii_mpa: tuple = (0.0, 0.04, 0.08),
                 relaxation: Relaxation | None = None) -> None:
        self.learner = learner
        self.prior = prior
        self.radii_mpa = radii_mpa
        self.relaxation = relaxation

    @property
    def _lag(self) -> Relaxation:
        return self.relaxation or Relaxation()

    def _check(self, X: Sequence[np.ndarray]) -> list[np.ndarray]:
        X = [np.asarray(x, dtype=float) for x in _as_list(X)]
        bad = [i for i, x in enumerate(X) if x.ndim != 2 or x.shape[1] != 3
               or not np.isfinite(x).all() or (x[:, 2] < 0).any()]
        if bad:
            raise TwinError(f"SettlingHybrid takes inputs (T, 3) [pressure_mpa, theta_rad, "
                            f"hold_s] with finite values and holds >= 0 s; sequence(s) "
                            f"{bad[:5]} are not")
        if any(r < 0 for r in self.radii_mpa):
            raise TwinError(f"radii_mpa must be >= 0 MPa, got {self.radii_mpa!r}")
        return X

    def _prior_rows(self, theta_deg: float, pressure_mpa: np.ndarray) -> np.ndarray:
        """The prior at the play-operator pressures, (T, 3 n_r) mm."""
        plays = play_operators(pressure_mpa, self.radii_mpa)
        return np.hstack([self.prior.tip_at(theta_deg, plays[:, j])
                          for j in range(plays.shape[1])])

    def static_features(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The readout's features ``[z; f]`` of one sequence ``x`` (T, 3) before the lag, (T, n),
        and at rest, (n,) (needs the fitted reservoir ``learner_``)."""
        learner = self.learner_
        theta_deg = math.degrees(float(x[0, 1]))
        state, Z = learner.initial_state(), []
        for u in x[:, :2]:
            state, _ = learner.step(state, u)
            Z.append(learner.features(state, u))
        rest_u = np.array([0.0, x[0, 1]])
        rest = np.concatenate([learner.features(learner.initial_state(), rest_u),
                               self._prior_rows(theta_deg, np.zeros(1))[0]])
        return np.hstack([np.array(Z), self._prior_rows(theta_deg, x[:, 0])]), rest

    def _lagged(self, x: np.ndarray) -> np.ndarray:
        """Lagged features (T, n) of one sequence x (T, 3): what the readout maps to the tip."""
        F, rest = self.static_features(x)
        return self._lag.filter(F, x[:, 2], rest)

    def fit(self, X_list: Sequence[np.ndarray], Y_list: Sequence[np.ndarray]) -> Self:
        """Fit on sequences of inputs (T_i, 3) ``[p, theta_rad, hold_s]`` and tips (T_i, 3) mm."""
        X = self._check(X_list)
        Y = [np.asarray(y, dtype=float) for y in _as_list(Y_list)]
        if len(Y) != len(X) or any(y.shape != (len(x), 3) for x, y in zip(X, Y, strict=False)):
            raise TwinError("Y_list must hold one (T_i, 3) tip array per input sequence")
        if getattr(self.learner, "feedback_scaling", 0.0):
            raise TwinError("the learner of a SettlingHybrid must have no output feedback "
                            "(feedback_scaling=0)")
        self.learner_ = copy.deepcopy(self.learner).fit([x[:, :2] for x in X], Y)
        rows = [self._lagged(x) for x in X]
        acc = RidgeAccumulator(rows[0].shape[1], 3)
        for F, y in zip(rows, Y, strict=True):
            acc.add(F, y)
        self.readout_ = acc.solve(self.learner_.ridge)
        self.pressure_max_mpa_ = float(max(x[:, 0].max() for x in X))
        return self

    def predict(self, X_list: Sequence[np.ndarray]) -> list[np.ndarray]:
        """Tips (T_i, 3) mm of sequences of inputs (T_i, 3) ``[p, theta_rad, hold_s]``."""
        check_is_fitted(self, "readout_")
        return [self._lagged(x) @ self.readout_.T for x in self._check(X_list)]

    def save(self, folder: str | Path) -> Path:
        """Write the fitted model into ``folder`` (created): ``settling.json`` (format,
        radii, relaxation, readout), the reservoir (``learner.npz``, :func:`esn.save_model`)
        and the prior's curves (``prior_K.parquet``, :meth:`fea.ResponseCurve.save`; the
        prior must be an :class:`fea.surface.AngleInterpolatedCurves` of
        :class:`fea.ResponseCurve` s). Written in place (stage the folder for atomicity)."""
        from esn.io import save_model

        check_is_fitted(self, "readout_")
        curves = list(getattr(self.prior, "curves", {}).values())
        if not curves or not all(callable(getattr(c, "save", None)) for c in curves):
            raise TwinError(f"only a prior of fea.surface.AngleInterpolatedCurves over "
                            f"fea.ResponseCurve s can be saved, got {type(self.prior).__name__}")
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        save_model(self.learner_, folder / "learner.npz")
        for k, curve in enumerate(curves):
            curve.save(folder / f"prior_{k}.parquet")
        meta = {"format": _FORMAT, "version": _VERSION, "n_curves": len(curves),
                "radii_mpa": list(self.radii_mpa),
                "relaxation": dataclasses.asdict(self._lag),
                "pressure_max_mpa": self.pressure_max_mpa_,
                "readout": self.readout_.tolist()}
        (folder / SETTLING_FILE).write_text(json.dumps(meta))
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> SettlingHybrid:
        """Read a model written by :meth:`save`."""
        from esn.io import load_model
        from fea.curve import ResponseCurve
        from fea.surface import AngleInterpolatedCurves

        folder = Path(folder)
        try:
            meta = json.loads((folder / SETTLING_FILE).read_text())
            curves = [ResponseCurve.load(folder / f"prior_{k}.parquet")
                      for k in range(meta["n_curves"])]
            if meta.get("format") != _FORMAT or meta.get("version") != _VERSION:
                raise ValueError(f"format {meta.get('format')!r} version "
                                 f"{meta.get('version')!r}, expected {_FORMAT!r} {_VERSION}")
            learner = load_model(folder / "learner.npz")
            model = cls(learner, prior=AngleInterpolatedCurves({c.theta_deg: c for c in curves}),
                        radii_mpa=tuple(meta["radii_mpa"]),
                        relaxation=Relaxation(**meta["relaxation"]))
            readout = np.array(meta["readout"], dtype=float)
            if readout.shape != (3, learner.n_features_ + 3 * len(model.radii_mpa)):
                raise ValueError(f"readout shape {readout.shape} does not fit the reservoir")
        except (OSError, KeyError, TypeError, ValueError) as exc:
            raise TwinError(f"{folder}: not a saved SettlingHybrid ({exc}); save it again "
                            "with SettlingHybrid.save") from None
        model.learner_, model.readout_ = learner, readout
        model.pressure_max_mpa_ = float(meta["pressure_max_mpa"])
        return model

    def astype(self, dtype: str) -> SettlingHybrid:
        """A copy whose reservoir computes in ``dtype`` (``esn.ESN.astype``; the readout and
        the lag stay float64)."""
        check_is_fitted(self, "readout_")
        out = copy.copy(self)
        out.learner_ = self.learner_.astype(dtype)
        return out

    def runner(self, theta_rad: float, *, fast: bool = True) -> SettlingRunner:
        """The online runner of this fitted model at one angle (what :class:`twin.Twin` uses)."""
        return SettlingRunner(self, theta_rad, fast=fast)


class SettlingRunner:
    """Steps a fitted :class:`SettlingHybrid` one command and hold at a time at a fixed angle.

    The ESN part goes through :class:`twin.fast.FastESNStepper`; the prior is read from its
    line at the angle, tabulated every 0.5 kPa up to the highest training command and
    interpolated linearly (constant beyond). Same numbers as :meth:`SettlingHybrid.predict` to
    the table's interpolation (checked to 1e-3 mm in the tests).
    """

    needs_hold = True

    def __init__(self, model: SettlingHybrid, theta_rad: float, *, fast: bool = True) -> None:
        check_is_fitted(model, "readout_")
        self.model = model
        self.theta_rad = float(theta_rad)
        learner = model.learner_
        n_z = learner.n_features_
        shadow = copy.copy(learner)
        shadow.readout_ = np.ascontiguousarray(model.readout_[:, :n_z], learner.W_in_.dtype)
        self._shadow = shadow
        self._fast = FastESNStepper(shadow, theta_rad) if fast and is_fast_steppable(shadow) \
            else None
        theta_deg = math.degrees(self.theta_rad)
        self._dp = _GRID_MPA
        grid = np.arange(0.0, model.pressure_max_mpa_ + self._dp, self._dp)
        line = model.prior.tip_at(theta_deg, grid)
        n_r = len(model.radii_mpa)
        # the prior's contribution to s of each radius, tabulated over the grid: (n_r, G, 3)
        self._table = np.stack([line @ model.readout_[:, n_z + 3 * j:n_z + 3 * j + 3].T
                                for j in range(n_r)])
        self._last = len(grid) - 1
        self._radii = [float(r) for r in model.radii_mpa]
        rest_f = model.prior.tip_at(theta_deg, np.zeros(1))[0]
        rest_z = learner.features(learner.initial_state(), np.array([0.0, self.theta_rad]))
        self._s_rest = model.readout_ @ np.concatenate([rest_z, np.tile(rest_f, n_r)])
        self._stages = model._lag.stages
        self.reset()

    def reset(self) -> None:
        """A new sequence from rest."""
        if self._fast is not None:
            self._fast.reset()
        else:
            self._state = self._shadow.initial_state()
        self._plays = [0.0] * len(self._radii)
        self._y = [share * self._s_rest for share, _ in self._stages]
        self.u = np.array((math.nan, self.theta_rad))

    def warm_start(self, pressures: np.ndarray, tips: np.ndarray) -> None:
        """Not available: the lag's state cannot be read from K measured tips alone."""
        raise TwinError("a SettlingHybrid starts every sequence from rest; a warm start from "
                        "measured tips is not supported")

    def _prior(self, pressure: float) -> np.ndarray:
        out = np.zeros(3)
        for j, r in enumerate(self._radii):
            state = self._plays[j] = play_scalar(pressure, r, self._plays[j])
            pos = max(state, 0.0) / self._dp
            i = min(int(pos), self._last)
            if i >= self._last:
                out += self._table[j, self._last]
            else:
                w = pos - i
                out += self._table[j, i] * (1.0 - w) + self._table[j, i + 1] * w
        return out

    def step(self, pressure: float, hold_s: float) -> np.ndarray:
        """One command held ``hold_s`` seconds; returns the tip (3,) mm at the hold's end."""
        if not hold_s >= 0.0:
            raise TwinError(f"a step's hold must be >= 0 s, got {hold_s!r}")
        if self._fast is not None:
            s = self._fast.step(pressure) + self._prior(pressure)
        else:
            u = np.array((pressure, self.theta_rad))
            self._state, z = self._shadow.step(self._state, u)
            s = np.asarray(z, dtype=float) + self._prior(pressure)
        self.u = np.array((pressure, self.theta_rad))
        total = np.zeros(3)
        for i, (share, tau) in enumerate(self._stages):
            self._y[i] = relax(self._y[i], share * s, math.exp(-hold_s / tau))
            total += self._y[i]
        return total

    def part_states(self) -> list[Any]:
        """Not available: readout adaptation does not know the lag."""
        raise TwinError("readout adaptation (adapt=True) is not supported for a SettlingHybrid")
