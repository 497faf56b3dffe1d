"""Model selection among families by the deployment metric: free run after a warm-up.

:func:`select_model` compares the linear ARX anchor and ESNs (leak, size, spectral radius,
input scaling, ridge, optional output feedback) by cross-validation over whole sequences. Every
validation sequence is warm-started on its first ``warmup`` measured outputs and scored (RMSE,
in the outputs' units) on the free run after them.

- ARX: every lag pair up to the warm-up (:func:`esn.arx.arx_lags_by_cv`), seconds.
- ESN: optuna (TPE) over log-scale ranges (:class:`SelectionSpace`), on standardised inputs and
  outputs, with the washout equal to the warm-up. Without feedback the reservoir runs once for
  all folds and the readout of every fold and every ridge comes from the normal equations
  (:mod:`esn.gram_cv`); the ridge is then profiled over a grid instead of searched. The trial
  reports its score on two folds after a quarter and a half of the time steps
  (multi-fidelity: the equations add up over time) and optuna's median pruner stops the
  poor ones there. With
  feedback each fold needs its own free run; the trial reports after each fold and is pruned
  the same way.
- Parallel: ``n_workers`` processes run trials against one optuna storage (SQLite by
  default; any optuna RDB URL, e.g. ``postgresql://user@host/db``, also lets workers on other
  machines join with :func:`run_worker`).
- Budget: ``budget_s`` wall time for the ESN search (a trial running at the deadline
  finishes) and/or ``n_trials``.

The winner is refitted on all sequences (an ESN inside :class:`esn.scaled.Standardized`).
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import optuna

from esn.arx import arx_lags_by_cv
from esn.cv import kfold_sequences
from esn.errors import ESNError
from esn.gram_cv import fold_readout, gram_cv_rmse
from esn.metrics import rmse
from esn.model import ESN
from esn.scaled import Standardized, column_moments
from esn.sequences import as_sequences, check_pairs
from esn.warmstart import after_warmup, warmup_of

__all__ = ["DEFAULT_STORAGE", "FamilyResult", "SelectionResult", "SelectionSpace",
           "run_worker", "select_model"]

log = logging.getLogger(__name__)

DEFAULT_STORAGE = "sqlite:///esn-select.sqlite3"
FAMILIES = ("arx", "esn")
_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
_FIDELITY = (0.25, 0.5)  # fractions of the time steps at which a no-feedback trial reports


@dataclass(frozen=True)
class SelectionSpace:
    """Search ranges of the ESN family (all searched on a log scale).

    ``mean_degree`` fixes the recurrent connections per unit, so the sparsity of a size-N
    reservoir is ``1 - mean_degree / N`` and the cost of a step grows like N, not N^2.
    ``ridges`` is the grid profiled without feedback; with feedback the ridge is searched in
    ``ridge``. ``feedback`` says whether output feedback is tried at all.
    """

    n_reservoir: tuple[int, int] = (50, 2000)
    leak_rate: tuple[float, float] = (0.02, 1.0)
    spectral_radius: tuple[float, float] = (0.05, 1.5)
    input_scaling: tuple[float, float] = (0.01, 3.0)
    feedback_scaling: tuple[float, float] = (1e-3, 1.0)
    ridge: tuple[float, float] = (1e-8, 1e2)
    ridges: tuple[float, ...] = tuple(10.0 ** np.arange(-8.0, 2.5, 0.5))
    arx_lags: tuple[int, ...] = (1, 2, 3, 4, 6, 8, 10)
    mean_degree: float = 10.0
    feedback: bool = True

    def suggest(self, trial: optuna.Trial) -> dict[str, Any]:
        """ESN parameters of one trial (``ridge`` only when the trial has feedback)."""
        n = trial.suggest_int("n_reservoir", *self.n_reservoir, log=True)
        params = {
            "n_reservoir": n,
            "leak_rate": trial.suggest_float("leak_rate", *self.leak_rate, log=True),
            "spectral_radius": trial.suggest_float("spectral_radius", *self.spectral_radius,
                                                   log=True),
            "input_scaling": trial.suggest_float("input_scaling", *self.input_scaling,
                                                 log=True),
            "sparsity": max(0.0, 1.0 - self.mean_degree / n),
            "feedback_scaling": 0.0,
        }
        if self.feedback and trial.suggest_categorical("feedback", [False, True]):
            params["feedback_scaling"] = trial.suggest_float(
                "feedback_scaling", *self.feedback_scaling, log=True)
            params["ridge"] = trial.suggest_float("ridge", *self.ridge, log=True)
        return params


@dataclass(frozen=True)
class FamilyResult:
    """The best model of one family.

    Attributes
    ----------
    params : dict
        Constructor parameters of the best model (an ESN's are for standardised data).
    cv_rmse : float
        Its cross-validated free-run RMSE after the warm-up (mean over folds and outputs, in
        the outputs' units).
    n_trials : int
        Models scored (ARX: lag pairs; ESN: finished optuna trials, pruned ones included).
    n_pruned : int
        Trials stopped early by the pruner.
    """

    params: dict[str, Any]
    cv_rmse: float
    n_trials: int
    n_pruned: int = 0


@dataclass
class SelectionResult:
    """Outcome of :func:`select_model`.

    Attributes
    ----------
    model : ARX or Standardized
        The winner, refitted on all sequences (inputs and outputs in the caller's units).
    winner : str
        Its family.
    families : dict of FamilyResult
        Best of each family searched.
    elapsed_s : float
        Wall time used, s (search and refit).
    budget_s : float or None
        The ESN search budget given, s.
    warmup, n_folds : int
        Protocol of the cross-validation.
    storage, study_name : str or None
        Where the ESN trials are (None: in memory).
    """

    model: Any
    winner: str
    families: dict[str, FamilyResult]
    elapsed_s: float
    budget_s: float | None
    warmup: int
    n_folds: int
    storage: str | None
    study_name: str
    info: dict[str, Any] = field(default_factory=dict)


# ---------------------------------------------------------------------- the ESN objective
@dataclass
class _ESNObjective:
    """Cross-validated free-run RMSE of one trial's ESN (standardised data, see module doc)."""

    X: list[np.ndarray]
    Y: list[np.ndarray]
    y_scale: np.ndarray
    folds: list[np.ndarray]
    warmup: int
    space: SelectionSpace
    seed: int

    def __call__(self, trial: optuna.Trial) -> float:
        params = self.space.suggest(trial)
        model = ESN(**params, bias=True, readout="1_u_x", washout=self.warmup, seed=self.seed)
        groups = np.empty(len(self.X), dtype=np.int64)
        for f, val in enumerate(self.folds):
            groups[val] = f
        if params["feedback_scaling"] == 0.0:
            return self._profiled(trial, model, groups)
        return self._free_runs(trial, model, groups)

    def _profiled(self, trial: optuna.Trial, model: ESN, groups: np.ndarray) -> float:
        t_max = max(len(x) for x in self.X)
        checkpoints = [int(f * t_max) for f in _FIDELITY]
        for step, eqs in model.normal_equations(self.X, self.Y, groups, checkpoints):
            partial = step < t_max  # early: the first two folds only
            scores = gram_cv_rmse(eqs, self.space.ridges, self.y_scale,
                                  folds=(0, 1) if partial else None)
            best = int(np.argmin(scores))
            if partial:
                trial.report(float(scores[best]), step)
                if trial.should_prune():
                    raise optuna.TrialPruned()
        trial.set_user_attr("ridge", float(self.space.ridges[best]))
        return float(scores[best])

    def _free_runs(self, trial: optuna.Trial, model: ESN, groups: np.ndarray) -> float:
        *_, (_, eqs) = model.normal_equations(self.X, self.Y, groups)
        errs = []
        t_max = max(len(x) for x in self.X)
        for f, val in enumerate(self.folds):
            model.readout_ = fold_readout(eqs, f, model.ridge)
            y_val = [self.Y[i] for i in val]
            pred = model.predict([self.X[i] for i in val],
                                 warmup=warmup_of(y_val, self.warmup))
            err = rmse(after_warmup(y_val, self.warmup), after_warmup(pred, self.warmup))
            errs.append(float(np.mean(err * self.y_scale)))
            value = float(np.mean(errs))
            if not np.isfinite(value):
                return float("inf")
            if f < len(self.folds) - 1:
                trial.report(value, t_max + f)  # after the time-step checkpoints
                if trial.should_prune():
                    raise optuna.TrialPruned()
        trial.set_user_attr("ridge", float(model.ridge))
        return value


def _sampler(seed: int) -> optuna.samplers.BaseSampler:
    return optuna.samplers.TPESampler(seed=seed, n_startup_trials=8, multivariate=True)


def _pruner() -> optuna.pruners.BasePruner:
    return optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=0)


def run_worker(
    objective: _ESNObjective, *, storage: str | None, study_name: str, seed: int,
    timeout_s: float | None, n_trials: int | None, study: optuna.Study | None = None,
) -> None:
    """Run ESN trials of one study until the timeout or the study's trial count is reached.

    Called in each worker process; a worker on another machine calls it with the same
    storage URL and study name to join the search.
    """
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    if study is None:
        study = optuna.load_study(study_name=study_name, storage=storage,
                                  sampler=_sampler(seed), pruner=_pruner())
    callbacks = []
    if n_trials is not None:
        callbacks.append(optuna.study.MaxTrialsCallback(
            n_trials, states=(optuna.trial.TrialState.COMPLETE,
                              optuna.trial.TrialState.PRUNED)))
    study.optimize(objective, timeout=timeout_s, callbacks=callbacks, catch=(FloatingPointError,))


def _worker_main(kwargs: dict[str, Any]) -> None:
    run_worker(**kwargs)


def _run_workers(objective: _ESNObjective, *, storage: str | None, study_name: str,
                 seed: int, timeout_s: float | None, n_trials: int | None,
                 n_workers: int, study: optuna.Study) -> None:
    if n_workers == 1:
        run_worker(objective, storage=storage, study_name=study_name, seed=seed,
                   timeout_s=timeout_s, n_trials=n_trials, study=study)
        return
    threads = str(max(1, (os.cpu_count() or 1) // n_workers))
    ctx = multiprocessing.get_context("spawn")  # a clean interpreter: no inherited threads
    procs = [
        ctx.Process(target=_worker_main, args=(dict(
            objective=objective, storage=storage, study_name=study_name, seed=seed + k,
            timeout_s=timeout_s, n_trials=n_trials),))
        for k in range(n_workers)
    ]
    saved = {var: os.environ.get(var) for var in _THREAD_VARIABLES}
    os.environ.update({var: threads for var in _THREAD_VARIABLES})  # read at the workers'
    try:                                                             # numpy import
        for p in procs:
            p.start()
    finally:
        for var, value in saved.items():
            if value is None:
                os.environ.pop(var, None)
            else:
                os.environ[var] = value
    for p in procs:
        p.join()
    failed = [p.exitcode for p in procs if p.exitcode != 0]
    if failed:
        raise RuntimeError(f"{len(failed)} of {n_workers} selection workers failed (exit "
                           f"codes {failed}); see their log output")


# ---------------------------------------------------------------------- public
def select_model(
    X_list: np.ndarray | Sequence[np.ndarray],
    Y_list: np.ndarray | Sequence[np.ndarray],
    *,
    families: Sequence[str] = FAMILIES,
    warmup: int = 10,
    n_folds: int = 5,
    cv_seed: int = 0,
    budget_s: float | None = 600.0,
    n_trials: int | None = None,
    n_workers: int = 1,
    storage: str | None = DEFAULT_STORAGE,
    study_name: str = "esn-select",
    space: SelectionSpace | None = None,
    seed: int = 0,
) -> SelectionResult:
    """Select the model with the lowest cross-validated free-run RMSE (module docstring).

    Parameters
    ----------
    X_list, Y_list : lists of (T_i, n_in) / (T_i, n_out) arrays
        Whole sequences (trials), in any units; each is one CV unit.
    families : sequence of {"arx", "esn"}
        Families to compare.
    warmup : int
        Measured steps K each validation run starts from; scored after them.
    n_folds, cv_seed : int
        Folds over the sequences and the seed of their assignment (the same for all families).
    budget_s : float, optional
        Wall-time budget of the ESN search, s.
    n_trials : int, optional
        Most ESN trials (over all workers); at least one of ``budget_s`` and ``n_trials``.
    n_workers : int
        Worker processes for the ESN trials (> 1 needs a storage, SQLite by default).
    storage : str or None
        optuna storage URL; None keeps the study in memory (one worker). An existing study
        of the same name is resumed: its trials count.
    study_name : str
    space : SelectionSpace, optional
    seed : int
        Seed of the samplers (worker k uses seed + k) and of the reservoirs.

    Returns
    -------
    SelectionResult
    """
    start = time.perf_counter()
    unknown = set(families) - set(FAMILIES)
    if unknown or not families:
        raise ValueError(f"families must be among {FAMILIES}, got {list(families)!r}")
    if budget_s is None and n_trials is None and "esn" in families:
        raise ValueError("give budget_s or n_trials: the ESN search needs a limit")
    if "arx" in families and warmup < 1:
        raise ValueError(f"the ARX family needs a warm-up of >= 1 measured steps (its output "
                         f"lags), got warmup={warmup!r}; use families=('esn',) from rest")
    if not isinstance(n_workers, int) or n_workers < 1:
        raise ValueError(f"n_workers must be an integer >= 1, got {n_workers!r}")
    if n_workers > 1 and storage is None:
        raise ValueError("n_workers > 1 needs a storage shared by the workers (e.g. "
                         f"{DEFAULT_STORAGE!r}); storage=None is in-memory")
    space = SelectionSpace() if space is None else space
    X = as_sequences(X_list, "X_list", np.float64)
    Y = as_sequences(Y_list, "Y_list", np.float64)
    check_pairs(X, Y)
    folds = [val for _, val in kfold_sequences(len(X), n_folds, seed=cv_seed)]
    results: dict[str, FamilyResult] = {}
    models: dict[str, Any] = {}

    if "arx" in families:
        lags = [k for k in space.arx_lags if k <= warmup] or [1]
        arx, scores = arx_lags_by_cv(X, Y, lags=lags, warmup=warmup, n_folds=n_folds,
                                     seed=cv_seed)
        results["arx"] = FamilyResult(arx.get_params(), scores[(arx.na, arx.nb)], len(scores))
        models["arx"] = arx
        log.info("ARX: best lags na=%d nb=%d, CV RMSE %.4g", arx.na, arx.nb,
                 results["arx"].cv_rmse)

    if "esn" in families:
        x_mean, x_scale = column_moments(X)
        y_mean, y_scale = column_moments(Y)
        objective = _ESNObjective(
            X=[(x - x_mean) / x_scale for x in X], Y=[(y - y_mean) / y_scale for y in Y],
            y_scale=y_scale, folds=folds, warmup=warmup, space=space, seed=seed)
        study = optuna.create_study(study_name=study_name, storage=storage,
                                    sampler=_sampler(seed), pruner=_pruner(),
                                    direction="minimize", load_if_exists=True)
        timeout = None if budget_s is None else max(0.0, budget_s - (time.perf_counter()
                                                                     - start))
        _run_workers(objective, storage=storage, study_name=study_name, seed=seed,
                     timeout_s=timeout, n_trials=n_trials, n_workers=n_workers, study=study)
        if storage is not None:
            study = optuna.load_study(study_name=study_name, storage=storage)
        done = study.get_trials(deepcopy=False)
        if not any(t.state == optuna.trial.TrialState.COMPLETE for t in done):
            limit = f"the budget of {budget_s:g} s" if budget_s is not None else "the limit"
            raise ESNError(
                f"no ESN trial finished within {limit} ({len(done)} started, none "
                "completed); give a larger budget (spatwin fit --budget) or more trials")
        best = study.best_trial
        params = {**_esn_params(best, space), "bias": True, "readout": "1_u_x",
                  "washout": warmup, "seed": seed}
        pruned = sum(t.state == optuna.trial.TrialState.PRUNED for t in done)
        finished = sum(t.state in (optuna.trial.TrialState.COMPLETE,
                                   optuna.trial.TrialState.PRUNED) for t in done)
        results["esn"] = FamilyResult(params, float(best.value), finished, pruned)
        models["esn"] = Standardized(ESN(**params))
        log.info("ESN: best CV RMSE %.4g after %d trials (%d pruned)", best.value, finished,
                 pruned)

    winner = min(results, key=lambda k: results[k].cv_rmse)
    model = models[winner] if winner == "arx" else models[winner].fit(X, Y)
    return SelectionResult(
        model=model, winner=winner, families=results, elapsed_s=time.perf_counter() - start,
        budget_s=budget_s, warmup=warmup, n_folds=n_folds, storage=storage,
        study_name=study_name,
    )


def _esn_params(trial: optuna.trial.FrozenTrial, space: SelectionSpace) -> dict[str, Any]:
    """ESN constructor parameters of a finished trial (the ridge from its user attributes)."""
    p = trial.params
    n = int(p["n_reservoir"])
    return {
        "n_reservoir": n, "leak_rate": p["leak_rate"], "spectral_radius": p["spectral_radius"],
        "input_scaling": p["input_scaling"], "sparsity": max(0.0, 1.0 - space.mean_degree / n),
        "feedback_scaling": p.get("feedback_scaling", 0.0) if p.get("feedback") else 0.0,
        "ridge": trial.user_attrs["ridge"],
    }
