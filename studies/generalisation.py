"""The generalisation study: train on the printed angles, score on the simulated angles.

The source study trained an ESN and an LSTM on recordings of four printed actuators (35°, 60°,
120°, 145°) and judged them on FEA of the angles 35°..145° every 5° (23 angles; the source
study says 22, without saying which one it left out, and we run all 23) they never saw. This
module does the same with our pipeline and goes further:

1. **Recordings** (:mod:`studies.study_sources`): the shipped virtual-bench dataset
   (SYNTHETIC, with a recorded 36/16 train/test split; ``bench_profile`` picks the default or
   the hard bench) or a user's import of real recordings (a tidy table with a split column).
2. **Protocol** (:mod:`studies.protocols`): the printed split (train on every printed angle),
   leave-one-angle-out, or every subset of n printed angles; one training set per fold.
3. **Models** (:mod:`studies.surrogates`): any list of model entries (kind + budget); by
   default today's five: the fixed-parameter ESN (size from a small CV sweep), the per-axis ESN
   tuned by optuna with the alternation, the windowed linear baseline, the LSTM in protocol A
   (one-step-ahead: sees the true past positions) and A-free (closed loop, the fair comparison
   with the free-running ESN); also the linear ARX anchor. Each fold x seed x entry is trained
   once and cached by content (:mod:`studies.model_cache`), in parallel worker processes.
4. **Scores** (:mod:`studies.scoring`) on three sources: the test split (source ``bench``
   for the synthetic bench recordings, ``experiment`` for real ones), ``fea`` (the FEA tip of
   every test pressure sequence at each angle) and, when the data came from the bench,
   ``bench-truth`` (the bench actuator's noise-free truth — a ground truth no real lab has);
   pooled over the fold's held-out angles and per angle. Beside the models, reference rows
   that are not learned: ``bench truth (reference gap)`` scored on ``fea`` (how far the bench
   is from the nominal FEA, which every model's ``fea`` score contains) and ``calibrated
   FEA`` scored on ``bench-truth`` (the FEA with the stiffness calibrated on the fold's
   training recordings, :func:`studies.study_sources.calibrated_fea_data`).
5. **Report** (:mod:`studies.report`, :mod:`studies.report_protocols`): the Table 3 analogue
   with the source study's numbers beside ours, error histograms (Fig. 9 analogue), RMSE
   against theta with the printed angles marked, trajectories for a few angles, the held-out
   tables and figures of the fold protocols, a Markdown report and ``manifest.json``
   (:mod:`studies.manifest`); every number also in Parquet/CSV. The trained models of the
   printed split are saved for the twin.

A configuration (:class:`GeneralisationConfig`, :mod:`studies.generalisation_config`) comes
from a TOML file (:mod:`studies.study_config`; ``studies/configs/``).

The report folder is all-or-nothing: the study writes into a staged copy beside it and swaps it
in whole when everything is written (:mod:`studies.atomic`). A study that fails or is killed
leaves the previous report as it was. Because the folder is replaced whole, an existing folder
that is not a study report (no ``report.md``) is refused, before anything is computed.

``run(config) -> GeneralisationResult`` is what the CLI, the tests and anyone's script call.
"""

from __future__ import annotations

import contextlib
import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from studies.generalisation_config import MODES, THETAS_DEG, GeneralisationConfig
from studies.protocols import folds
from studies.scoring import POSITION, score_reference, score_source, sequences_of
from studies.study_sources import (
    bench_truth_data,
    calibrated_fea_data,
    fea_scoring_data,
    load_experiment,
    recordings_source,
)
from studies.surrogates import Surrogate

__all__ = ["CALIBRATED_FEA", "GeneralisationConfig", "GeneralisationResult", "MODES",
           "REFERENCE_GAP", "run", "THETAS_DEG",
           "check_report_folder", "sequences_of"]

logger = logging.getLogger(__name__)

#: The name of the reference row: the bench's truth scored against the nominal FEA.
REFERENCE_GAP = "bench truth (reference gap)"
#: The name of the calibrated FEA's row (scored against the bench truth).
CALIBRATED_FEA = "calibrated FEA"


@dataclass
class GeneralisationResult:
    """What :func:`run` produced.

    Attributes
    ----------
    scores
        One row per model x source x axis: ``rmse_mm``, ``nrmse``, ``max_abs_mm``, ``n_steps``.
    scores_by_theta
        The same per angle (sources ``fea`` and ``bench-truth``).
    errors
        Per-step absolute errors (model, source, theta_deg, axis, abs_error_mm) for histograms.
    models
        The trained surrogates.
    fea_failures
        FEA angles that failed, with their reason.
    timings_s
        Wall time per stage.
    out_dir
        Where the report was written.
    """

    scores: pd.DataFrame
    scores_by_theta: pd.DataFrame
    errors: pd.DataFrame
    models: list[Surrogate]
    fea_failures: list[dict]
    timings_s: dict[str, float]
    out_dir: Path
    trajectories: pd.DataFrame = field(repr=False, default_factory=pd.DataFrame)
    meta: dict = field(default_factory=dict)


def check_report_folder(path: str | Path, flag: str = "out_dir") -> Path:
    """Refuse, before any work, a report folder that could not be written or must not be
    replaced: a file, an unwritable place, or an existing non-empty folder without
    ``report.md`` (not a study report: replacing it whole would delete the user's files).

    Raises ``OSError`` (:class:`studies.atomic.OutputNotWritable`) or ``StudiesError``.
    """
    from studies.atomic import check_writable
    from studies.errors import StudiesError

    out = check_writable(path, flag=flag, folder=True)
    if out.is_dir() and any(out.iterdir()) and not (out / "report.md").is_file():
        raise StudiesError(f"{flag} {out} holds files but no report.md: it is not a study "
                           "report, and the report folder is replaced whole; give a new or "
                           "empty folder")
    return out


def run(config: GeneralisationConfig | None = None) -> GeneralisationResult:
    """Run the whole study and write its report; see the module docstring."""
    from studies.atomic import output_set
    from studies.errors import StudiesError

    cfg = GeneralisationConfig() if config is None else config
    out = check_report_folder(cfg.out_dir)
    for name in ("cache_dir", "model_cache_dir"):
        if Path(getattr(cfg, name)).resolve().is_relative_to(out.resolve()):
            raise StudiesError(f"{name} {getattr(cfg, name)} is inside out_dir {out}, which "
                               "is replaced whole by every run; put the cache elsewhere")
    load_experiment(cfg)  # a missing or bad dataset is its own error, not the report's
    with output_set() as outs:
        return _run(cfg, out, outs.folder(out))


class _Phases:
    """Times the study's phases (``timings``, s) and shows them as one progress bar."""

    NAMES = {"load_s": "loading the data", "train_s": "training the models",
             "fea_s": "FEA at the scored angles", "score_s": "scoring",
             "report_s": "writing the report"}

    def __init__(self, progress: bool) -> None:
        from tqdm.auto import tqdm

        self.timings: dict[str, float] = {}
        self.bar = tqdm(total=len(self.NAMES), desc="study phases", unit="phase",
                        disable=not progress)

    @contextlib.contextmanager
    def __call__(self, key: str):
        self.bar.set_postfix_str(self.NAMES[key])
        t0 = time.perf_counter()
        yield
        self.timings[key] = time.perf_counter() - t0
        self.bar.update()


def _run(cfg: GeneralisationConfig, out: Path, stage: Path) -> GeneralisationResult:
    """The study, writing everything into ``stage`` (swapped in at ``out`` by the caller)."""
    from studies.manifest import build_manifest, write_manifest
    from studies.model_cache import train_jobs
    from studies.report import write_report

    phase = _Phases(cfg.progress)
    with phase("load_s"):
        exp, exp_meta = load_experiment(cfg)
        train, test = exp[exp["split"] == "train"], exp[exp["split"] == "test"]
        fold_list = folds(cfg.protocol, sorted(exp["theta_deg"].unique()), cfg.thetas_deg,
                          n=cfg.n_printed)
        jobs = _jobs(cfg, fold_list, train, exp_meta)
    with phase("train_s"):
        trained, counts = train_jobs(jobs, cfg.model_cache_dir, workers=cfg.workers)
    with phase("fea_s"):
        # the fold protocols score the FEA at their held-out printed angles too
        fea_thetas = cfg.thetas_deg if cfg.protocol == "printed-split" else tuple(
            sorted(set(cfg.thetas_deg) | set(exp["theta_deg"].astype(float))))
        fea = fea_scoring_data(cfg, test, exp_meta, fea_thetas)
    with phase("score_s"):
        recorded = recordings_source(exp_meta)
        sources = {recorded: test, "fea": fea.data}
        truth = bench_truth_data(exp_meta, test,
                                 tuple(sorted(fea.data["theta_deg"].unique())))
        references: dict[str, dict[str, list[tuple[str, pd.DataFrame]]]] = {
            f.name: {} for f in fold_list}
        calibration: dict[str, dict] = {}
        if truth is not None:
            sources["bench-truth"] = truth
            thetas = tuple(sorted(truth["theta_deg"].unique()))
            for f in fold_list:  # each fold calibrates on its own training recordings
                table, calibration[f.name] = calibrated_fea_data(
                    cfg, train[train["theta_deg"].isin(f.train_thetas_deg)], test, thetas)
                references[f.name] = {"fea": [(REFERENCE_GAP, truth)],
                                      "bench-truth": [(CALIBRATED_FEA, table)]}
        pooled, by_theta, errors, preds = _score(cfg, fold_list, trained, sources,
                                                 references, per_theta_recordings=(
                                                     cfg.protocol != "printed-split"))

    first = [s for job in trained[:len(cfg.model_entries)] for s in job]
    result = GeneralisationResult(
        scores=pd.DataFrame(pooled), scores_by_theta=pd.DataFrame(by_theta),
        errors=pd.concat(errors, ignore_index=True), models=first,
        fea_failures=list(fea.failures), timings_s=phase.timings, out_dir=out,
        trajectories=pd.concat(preds, ignore_index=True),
        meta={"config": cfg.to_dict(), "recordings": {k: exp_meta.get(k) for k in
              ("path", "source", "synthetic", "bench_profile", "seed", "n_sequences",
               "n_steps")},
              "fea": {k: fea.meta.get(k) for k in ("design", "mesh", "solver", "material",
                                                   "thetas_done_deg", "failures")},
              "folds": [f.name for f in fold_list], "model_cache": counts,
              "calibration": calibration},
    )
    if cfg.protocol == "printed-split":  # the models the twin uses; other folds stay cached
        for m in first:
            m.save(stage / "models")
        (stage / "models" / "inputs.json").write_text(json.dumps(
            {"inputs": ["pressure_mpa", "theta_rad"], "outputs": POSITION}, indent=2))
    _copy_tuning_records(cfg, jobs, stage)
    with contextlib.closing(phase.bar), phase("report_s"):
        write_report(result, cfg, folder=stage)
    write_manifest(stage / "manifest.json",
                   build_manifest(cfg, exp_meta, phase.timings, counts))
    return result


def _score(cfg: GeneralisationConfig, fold_list, trained: list[list[Surrogate]],
           sources: dict[str, pd.DataFrame],
           references: dict[str, dict[str, list[tuple[str, pd.DataFrame]]]],
           per_theta_recordings: bool) -> tuple[list, list, list, list]:
    """Every fold x seed's models, and the reference rows, on every source.

    ``references[fold][source]`` lists the ``(row name, table)`` pairs scored on a source
    beside the fold's models (:func:`studies.scoring.score_reference`). Returns the pooled
    score rows, the rows per angle (the recordings' only if ``per_theta_recordings``), the
    per-step error frames and the prediction frames of the first fold and seed.
    """
    pooled, by_theta, errors, preds = [], [], [], []
    for i, (job_fold, seed, models) in enumerate(_by_fold_and_seed(fold_list, cfg, trained)):
        tags = {"protocol": job_fold.protocol, "fold": job_fold.name, "seed": seed,
                "trained_thetas_deg": job_fold.trained_label,
                "heldout_theta_deg": job_fold.heldout_theta_deg}
        for name, df in sources.items():
            parts = [score_source(models, name, df, fold=job_fold, keep_predictions=i == 0)]
            parts += [score_reference(row, name, df, table, fold=job_fold,
                                      keep_predictions=i == 0)
                      for row, table in references[job_fold.name].get(name, [])]
            for p, b, e, tr in parts:
                pooled += [dict(r, **tags) for r in p]
                if name in ("fea", "bench-truth") or per_theta_recordings:
                    by_theta += [dict(r, **tags) for r in b]
                errors += [x.assign(fold=job_fold.name, seed=seed) for x in e]
                preds += tr
    return pooled, by_theta, errors, preds


def _jobs(cfg: GeneralisationConfig, fold_list, train: pd.DataFrame, data_meta: dict):
    """One training job per fold x seed x model entry (in that order); each entry completed
    from the data's metadata (:func:`studies.surrogates.resolve_entry`: an ensemble's camera
    noise)."""
    from studies.model_cache import TrainJob
    from studies.surrogates import resolve_entry

    jobs = []
    for f in fold_list:
        X, Y, T, _ = sequences_of(train[train["theta_deg"].isin(f.train_thetas_deg)])
        # the tip columns come from pandas as strided views, which BLAS reads like a
        # column-major array; a pickled view (a job sent to a worker) arrives row-major, and
        # the least squares then sum in another order (1e-14 mm apart). One fixed layout,
        # that of the views, keeps the bits wherever a job trains.
        Y = [np.asfortranarray(y) for y in Y]
        entries = [resolve_entry(e, data_meta) for e in cfg.model_entries]
        jobs += [TrainJob(f.name, e, seed, tuple(X), tuple(Y), tuple(T))
                 for seed in cfg.seed_list for e in entries]
    return jobs


def _by_fold_and_seed(fold_list, cfg: GeneralisationConfig, trained: list[list[Surrogate]]):
    """``(fold, seed, surrogates)`` in the order of :func:`_jobs`."""
    n = len(cfg.model_entries)
    for k, (f, seed) in enumerate((f, s) for f in fold_list for s in cfg.seed_list):
        yield f, seed, [s for job in trained[k * n:(k + 1) * n] for s in job]


def _copy_tuning_records(cfg: GeneralisationConfig, jobs, stage: Path) -> None:
    """The optuna records of the tuned models: ``tuning.db`` for a single tuning (as before
    the cache), else ``tuning/<fold>-seed<seed>-<name>.db``."""
    import shutil

    tuned = [j for j in jobs if j.entry.kind == "esn-tuned"]
    for j in tuned:
        src = Path(cfg.model_cache_dir) / j.key / "tuning.db"
        if not src.is_file():
            continue
        dst = stage / ("tuning.db" if len(tuned) == 1 else
                       f"tuning/{j.fold}-seed{j.seed}-{j.entry.name}.db")
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, dst)


def compare_at_theta(model, name: str, cfg: GeneralisationConfig, png: Path) -> pd.DataFrame:
    """Score one fitted model against the FEA at ``cfg.thetas_deg`` and plot a trajectory.

    Returns the per-axis scores (``rmse_mm``, ``nrmse``, ``max_abs_mm``).
    """
    from studies.report import plot_trajectories

    exp, exp_meta = load_experiment(cfg)
    fea = fea_scoring_data(cfg, exp[exp["split"] == "test"], exp_meta)
    if fea.failures:
        raise ValueError(f"FEA failed at theta = {fea.failures}")
    from studies.atomic import atomic_path
    from studies.report_header import data_note

    surrogate = Surrogate(name, model, needs_true_past=getattr(model, "protocol", None) == "A")
    pooled, _, _, preds = score_source([surrogate], "fea", fea.data)
    note = f"{name} against the FEA; pressures of the test split of {data_note(exp_meta, None)}"
    with atomic_path(png) as tmp:
        plot_trajectories(pd.concat(preds, ignore_index=True), cfg.thetas_deg, tmp, note=note)
    return pd.DataFrame(pooled)
