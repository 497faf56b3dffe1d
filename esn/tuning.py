"""Hyperparameter search for ESNs with optuna: cross-validated by sequence, per output axis,
in rounds (the SPA study's alternation), stored in an RDB so it resumes and can be shared.

The alternation, as implemented here. The readout is never a free variable of the search: for
any hyperparameters it is the ridge solution on the training sequences. "Holding the readout"
therefore means that each trial fits its readout inside the objective and the optimiser only
moves the 7 hyperparameters. One round is

1. fit the readout with fixed hyperparameters - the incumbent (the starting model's
   hyperparameters in round 0, the best so far afterwards) - and record its validation error;
2. run ``n_trials_per_round`` optimiser trials, each fitting its readout and scoring it by
   k-fold cross-validation by sequence;

and rounds repeat until the best validation error improves by less than ``min_improvement``
(relative) over the previous round, or ``max_rounds`` is reached. The final model is refitted
on all sequences with the best hyperparameters.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field, fields

import numpy as np
import optuna

from esn.cv import cross_validate
from esn.estimator import clone
from esn.model import ESN
from esn.per_axis import PerAxisESN
from esn.sequences import as_sequences, check_pairs

__all__ = ["SearchSpace", "TuningResult", "tune"]

log = logging.getLogger(__name__)

DEFAULT_STORAGE = "sqlite:///esn-tuning.sqlite3"
_LOG_SCALE = ("n_reservoir", "input_scaling", "ridge")


@dataclass(frozen=True)
class SearchSpace:
    """Ranges of the seven tuned hyperparameters (the source studies' ranges by default).

    ``n_reservoir``, ``input_scaling`` and ``ridge`` are searched on a log scale. A field set
    to ``None`` is not tuned: the starting model's value is kept.
    """

    n_reservoir: tuple[int, int] | None = (10, 2500)
    input_scaling: tuple[float, float] | None = (0.01, 10.0)
    feedback_scaling: tuple[float, float] | None = (0.0, 1.0)
    leak_rate: tuple[float, float] | None = (0.1, 1.0)
    spectral_radius: tuple[float, float] | None = (0.4, 2.5)
    sparsity: tuple[float, float] | None = (0.9, 0.999)
    ridge: tuple[float, float] | None = (1e-8, 1e5)

    def ranges(self) -> dict[str, tuple[float, float]]:
        """The tuned parameters and their (low, high)."""
        out = {}
        for f in fields(self):
            r = getattr(self, f.name)
            if r is not None:
                if not r[0] <= r[1]:
                    raise ValueError(f"SearchSpace.{f.name} must be (low, high), got {r!r}")
                out[f.name] = r
        return out

    def suggest(self, trial: optuna.Trial) -> dict[str, float]:
        """Draw one point of the space for ``trial``."""
        params: dict[str, float] = {}
        for name, (lo, hi) in self.ranges().items():
            if name == "n_reservoir":
                params[name] = trial.suggest_int(name, int(lo), int(hi), log=True)
            else:
                params[name] = trial.suggest_float(name, lo, hi, log=name in _LOG_SCALE)
        return params

    def clip(self, params: dict[str, float]) -> dict[str, float]:
        """The tuned entries of ``params``, clipped into their ranges."""
        return {k: type(params[k])(np.clip(params[k], lo, hi))
                for k, (lo, hi) in self.ranges().items()}


@dataclass(frozen=True)
class TuningResult:
    """Outcome of :func:`tune`.

    Attributes
    ----------
    model : ESN or PerAxisESN
        Refitted on all sequences with the best hyperparameters (PerAxisESN when per axis).
    best_params : list of dict
        Tuned hyperparameters per axis (one entry when not per axis).
    best_value : list of float
        Best cross-validated error per axis (the ``metric``, in the targets' units for RMSE).
    start_value : list of float
        Cross-validated error of the starting model's hyperparameters, per axis.
    history : list of list of dict
        Per axis, one dict per round: ``round``, ``n_trials`` (total in the study),
        ``best_value``, ``best_params``.
    study_names : list of str
        The optuna study of each axis (in ``storage``).
    """

    model: ESN | PerAxisESN
    best_params: list[dict[str, float]]
    best_value: list[float]
    start_value: list[float]
    history: list[list[dict]] = field(repr=False)
    study_names: list[str]


def _sampler(name: str, seed: int) -> optuna.samplers.BaseSampler:
    if name == "tpe":
        return optuna.samplers.TPESampler(seed=seed)
    if name == "gp":
        return optuna.samplers.GPSampler(seed=seed)
    raise ValueError(f"sampler must be 'tpe' or 'gp', got {name!r}")


def _value_of(study: optuna.Study, params: dict[str, float]) -> float | None:
    """Value of a finished trial of ``study`` with exactly ``params``, if there is one."""
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,)):
        if t.params == params:
            return float(t.value)
    return None


def _tune_one(
    X: list[np.ndarray], Y: list[np.ndarray], start: ESN, space: SearchSpace, *,
    study_name: str, storage: str | None, sampler: optuna.samplers.BaseSampler,
    n_trials_per_round: int, max_rounds: int, min_improvement: float, n_folds: int,
    cv_seed: int, metric: str, progress: bool,
) -> tuple[dict[str, float], float, float, list[dict]]:
    """Rounds of search for one target block; returns best params, best, start value, history."""
    study = optuna.create_study(
        study_name=study_name, storage=storage, sampler=sampler, direction="minimize",
        load_if_exists=True,
    )

    def objective(trial: optuna.Trial) -> float:
        model = clone(start, **space.suggest(trial))
        cv = cross_validate(model, X, Y, n_folds=n_folds, seed=cv_seed)
        trial.set_user_attr("cv_rmse", cv.rmse.tolist())
        return cv.mean(metric)

    incumbent = space.clip(start.get_params())
    history: list[dict] = []
    # step 1 of round 0: the readout at the starting hyperparameters (once per study)
    start_value = _value_of(study, incumbent)
    if start_value is None:
        study.enqueue_trial(incumbent)
        study.optimize(objective, n_trials=1)
        start_value = float(study.trials[-1].value)
    previous = start_value
    for r in range(max_rounds):
        # step 2: optimise the hyperparameters, the readout refitted inside each trial; the
        # best trial is the next round's incumbent (its readout fit is step 1 of that round)
        study.optimize(objective, n_trials=n_trials_per_round, show_progress_bar=progress)
        best = float(study.best_value)
        incumbent = dict(study.best_params)
        history.append({"round": r, "n_trials": len(study.trials), "best_value": best,
                        "best_params": incumbent})
        log.info("%s round %d: best %s = %.6g after %d trials", study_name, r, metric, best,
                 len(study.trials))
        if previous - best <= min_improvement * abs(previous):
            break
        previous = best
    return incumbent, float(study.best_value), start_value, history


def tune(
    X_list: np.ndarray | Sequence[np.ndarray],
    Y_list: np.ndarray | Sequence[np.ndarray],
    *,
    start: ESN | None = None,
    space: SearchSpace | None = None,
    per_axis: bool = True,
    n_trials_per_round: int = 20,
    max_rounds: int = 5,
    min_improvement: float = 0.01,
    n_folds: int = 5,
    cv_seed: int = 0,
    metric: str = "rmse",
    sampler: str = "tpe",
    seed: int = 0,
    storage: str | None = DEFAULT_STORAGE,
    study_name: str = "esn",
    progress: bool = True,
) -> TuningResult:
    """Tune ESN hyperparameters by k-fold cross-validation by sequence (see module docstring).

    Parameters
    ----------
    X_list, Y_list : lists of (T_i, n_in) / (T_i, n_out) arrays
    start : ESN, optional
        Starting hyperparameters and the untuned ones (washout, bias, readout, seed, dtype);
        default ``ESN()``.
    space : SearchSpace, optional
        Ranges; default the studies' ranges.
    per_axis : bool
        One study and one model per output column (a PerAxisESN), else one joint ESN.
    n_trials_per_round, max_rounds : int
        Optimiser trials per round (>= 1) and the round limit (>= 1).
    min_improvement : float
        Stop when a round improves the best error by less than this fraction.
    n_folds, cv_seed : int
        Cross-validation folds (by sequence) and their seed.
    metric : {"rmse", "nrmse"}
        Objective: mean over folds (and outputs) of the validation RMSE or NRMSE.
    sampler : {"tpe", "gp"}
        optuna's TPE sampler or its Gaussian-process sampler, seeded with ``seed`` (+ axis).
    storage : str or None
        optuna RDB URL (SQLite file by default; e.g. ``postgresql://...`` to share a study
        between machines); None keeps the study in memory. Existing studies are resumed.
    study_name : str
        Study name; per axis ``f"{study_name}-axis{k}"``.
    progress : bool
        Show optuna's progress bar.

    Returns
    -------
    TuningResult
    """
    if metric not in ("rmse", "nrmse"):
        raise ValueError(f"metric must be 'rmse' or 'nrmse', got {metric!r}")
    for name, v in (("n_trials_per_round", n_trials_per_round), ("max_rounds", max_rounds)):
        if not isinstance(v, int) or v < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
    start = ESN() if start is None else start
    space = SearchSpace() if space is None else space
    X = as_sequences(X_list, "X_list", np.float64)
    Y = as_sequences(Y_list, "Y_list", np.float64)
    check_pairs(X, Y)
    blocks = [[k] for k in range(Y[0].shape[1])] if per_axis else [list(range(Y[0].shape[1]))]
    results = []
    for i, cols in enumerate(blocks):
        name = f"{study_name}-axis{cols[0]}" if per_axis else study_name
        results.append(_tune_one(
            X, [y[:, cols] for y in Y], start, space, study_name=name, storage=storage,
            sampler=_sampler(sampler, seed + i), n_trials_per_round=n_trials_per_round,
            max_rounds=max_rounds, min_improvement=min_improvement, n_folds=n_folds,
            cv_seed=cv_seed, metric=metric, progress=progress,
        ))
    models = [clone(start, **params) for params, *_ in results]
    model = PerAxisESN(models) if per_axis else models[0]
    return TuningResult(
        model=model.fit(X, Y),
        best_params=[r[0] for r in results],
        best_value=[r[1] for r in results],
        start_value=[r[2] for r in results],
        history=[r[3] for r in results],
        study_names=[f"{study_name}-axis{c[0]}" if per_axis else study_name for c in blocks],
    )
