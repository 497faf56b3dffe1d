"""The generalisation study: train on the printed angles, score on 22 simulated angles.

The source study trained an ESN and an LSTM on recordings of four printed actuators (35°, 60°,
120°, 145°) and judged them on FEA of 22 angles (35°..145° every 5°) they never saw. This
module does the same with our pipeline and goes further:

1. **Experimental data**: the shipped virtual-bench dataset (synthetic, with a recorded 36/16
   train/test split) or a user's import (a tidy table with a ``split`` column).
2. **Models** (:mod:`studies.surrogates`): the fixed-parameter ESN (size from a small CV
   sweep), the per-axis ESN tuned by optuna with the alternation, the windowed linear
   baseline, the LSTM in protocol A (one-step-ahead: sees the true past positions) and A-free
   (closed loop, the fair comparison with the free-running ESN).
3. **Scores** on three sources: ``experiment`` (the test split), ``fea`` (the FEA tip of
   every test pressure sequence at each of the 22 angles) and, when the data came from the
   bench, ``bench-truth`` (the bench actuator's noise-free truth at all 22 angles — a ground
   truth no real lab has).
4. **Report** (:mod:`studies.report`): the Table 3 analogue with the source study's numbers
   beside ours, error histograms (Fig. 9 analogue), RMSE against theta with the printed angles
   marked, trajectories for a few angles, and a Markdown report; every number also in
   Parquet/CSV. The trained models are saved for the twin.

The report folder is all-or-nothing: the study writes into a staged copy beside it and swaps it
in whole when everything is written (:mod:`studies.atomic`). A study that fails or is killed
leaves the previous report as it was. Because the folder is replaced whole, an existing folder
that is not a study report (no ``report.md``) is refused, before anything is computed.

``run(config) -> GeneralisationResult`` is what the CLI, the tests and anyone's script call.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from esn import max_abs_error, nrmse, rmse
from fea import SolverSettings
from geometry import MeshSettings
from studies.surrogates import Surrogate, SurrogateConfig, train_surrogates

__all__ = ["GeneralisationConfig", "GeneralisationResult", "run", "THETAS_DEG",
           "check_report_folder", "sequences_of"]

logger = logging.getLogger(__name__)

#: The source study's FEA angles, degrees: 35..145 every 5 deg. That is 23 angles; the study
#: speaks of 22 (it does not say which one it left out), so we score all 23.
THETAS_DEG = tuple(float(t) for t in range(35, 150, 5))
AXES = ("x", "y", "z")
POSITION = [f"{a}_mm" for a in AXES]
TRUTH = [f"{a}_true_mm" for a in AXES]


@dataclass(frozen=True)
class GeneralisationConfig:
    """Everything the study needs; defaults reproduce the source study at full scale.

    Attributes
    ----------
    out_dir
        Report folder (tables, PNGs, report.md, models/).
    experiment_path
        A tidy dataset with a ``split`` column (``train``/``test``); None uses the shipped
        bench dataset.
    thetas_deg
        Angles of the FEA scoring, degrees.
    mesh, solver
        FEA mesh and solver settings (:class:`geometry.MeshSettings`,
        :class:`fea.SolverSettings`); their element orders must agree.
    cache_dir
        Cache of FEA curves (content-hashed; reruns reuse them).
    workers
        Local processes for the FEA sweep.
    surrogates
        What to train (:class:`studies.surrogates.SurrogateConfig`).
    trajectory_thetas_deg
        Angles whose predicted vs simulated trajectories are plotted.
    progress
        Show progress bars.
    """

    out_dir: str = "out/generalisation"
    experiment_path: str | None = None
    thetas_deg: tuple[float, ...] = THETAS_DEG
    mesh: MeshSettings = field(default_factory=MeshSettings)
    solver: SolverSettings = field(default_factory=SolverSettings)
    cache_dir: str = ".cache/fea-curves"
    workers: int = 1
    surrogates: SurrogateConfig = field(default_factory=SurrogateConfig)
    trajectory_thetas_deg: tuple[float, ...] = (50.0, 90.0, 135.0)
    progress: bool = True

    @classmethod
    def quick(cls, **overrides) -> GeneralisationConfig:
        """A configuration that runs in minutes on 2 cores: small models, few tuning trials
        and epochs. The FEA keeps the default (converged, locking-free) mesh and solver: the
        shipped bench dataset carries its nominal curves at all 23 angles solved with exactly
        these settings, so nothing is solved on a clean clone (see `_fea_scoring_data`)."""
        base = dict(
            workers=2,
            surrogates=SurrogateConfig(esn_sizes=(100, 300), n_folds=3, tune_trials=8,
                                       tune_rounds=2, lstm_hidden=64, lstm_epochs=30),
        )
        base.update(overrides)
        return cls(**base)

    def __post_init__(self) -> None:
        if self.mesh.order != self.solver.order:
            raise ValueError(f"mesh.order ({self.mesh.order}) and solver.order "
                             f"({self.solver.order}) must agree")
        if not self.thetas_deg or not all(35.0 <= t <= 145.0 for t in self.thetas_deg):
            raise ValueError(f"thetas_deg must be angles in [35, 145], got {self.thetas_deg!r}")

    def to_dict(self) -> dict:
        """The configuration as plain data (for the report and metadata)."""
        return dataclasses.asdict(self)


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


def sequences_of(df: pd.DataFrame, y_cols: list[str] = POSITION
                 ) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray], list]:
    """Model arrays per sequence of a tidy table.

    Returns
    -------
    X, Y, T, keys
        Inputs (T_i, 2) ``[pressure_mpa, theta_rad]``, targets (T_i, 3) from ``y_cols``,
        step times (T_i,) s, and the ``(theta_deg, sequence_id)`` of each sequence.
    """
    X, Y, T, keys = [], [], [], []
    for key, g in df.sort_values(["theta_deg", "sequence_id", "step"]).groupby(
            ["theta_deg", "sequence_id"], sort=True):
        X.append(np.column_stack([g["pressure_mpa"].to_numpy(float),
                                  np.deg2rad(g["theta_deg"].to_numpy(float))]))
        Y.append(g[y_cols].to_numpy(float))
        T.append(g["time_s"].to_numpy(float))
        keys.append(key)
    return X, Y, T, keys


def _load_experiment(cfg: GeneralisationConfig) -> tuple[pd.DataFrame, dict]:
    from studies.schema import read_dataset

    if cfg.experiment_path is None:
        from studies.shipped import bench_dataset_path

        path = bench_dataset_path()
    else:
        path = Path(cfg.experiment_path)
    df, meta = read_dataset(path)
    if "split" not in df.columns:
        raise ValueError(f"{path}: the study needs a 'split' column (train/test) per sequence")
    meta = dict(meta, path=str(path))
    return df, meta


def _fea_scoring_data(cfg: GeneralisationConfig, test: pd.DataFrame, exp_meta: dict):
    """FEA tip of every test pressure sequence at every angle (one tidy table).

    When the experimental data is a bench dataset whose nominal FEA curves lie beside it and
    were solved with exactly ``cfg``'s settings (same content hash), they seed the curve cache
    instead of being solved again."""
    from studies.pool import local_pool
    from studies.shipped import bench_curves_path, read_curves_table
    from studies.sweep import fea_dataset, seed_cache

    seqs = (test.drop_duplicates(["sequence_id", "step"])
            [["sequence_id", "step", "time_s", "pressure_mpa"]].reset_index(drop=True))
    nominal = bench_curves_path(exp_meta, exp_meta["path"]) if exp_meta.get("path") else None
    if nominal is not None:
        seeded = seed_cache(read_curves_table(nominal), mesh=cfg.mesh, solver=cfg.solver,
                            cache_dir=cfg.cache_dir)
        logger.info("FEA curves of %d angle(s) taken from %s (same settings hash)", len(seeded),
                    nominal)
    executor = local_pool(cfg.workers) if cfg.workers > 1 else None
    try:
        result = fea_dataset(cfg.thetas_deg, seqs, mesh=cfg.mesh, solver=cfg.solver,
                             cache_dir=cfg.cache_dir, executor=executor,
                             progress=cfg.progress)
    finally:
        if executor is not None:
            executor.shutdown()
    return result


def _bench_truth_data(exp_meta: dict, test: pd.DataFrame, thetas: tuple[float, ...]
                      ) -> pd.DataFrame | None:
    """The bench actuator's truth for every test sequence at every angle, if the data is
    the bench's and its nominal curves cover the angles."""
    if exp_meta.get("source") != "bench" or "hold_s" not in test.columns:
        return None
    from studies.bench import bench_truth
    from studies.bench_params import BenchParams
    from studies.shipped import bench_curves

    interp = bench_curves(exp_meta, exp_meta["path"])
    if interp is None or min(thetas) < interp.thetas.min() or max(thetas) > interp.thetas.max():
        logger.warning("bench nominal curves do not span %s; no bench-truth scores", thetas)
        return None
    params = BenchParams(**exp_meta["bench_params"])
    seqs = test.drop_duplicates(["sequence_id", "step"]).sort_values(["sequence_id", "step"])
    frames = []
    for theta in thetas:
        for sid, g in seqs.groupby("sequence_id", sort=True):
            truth = bench_truth(interp, theta, g["pressure_mpa"], g["hold_s"], params)
            frames.append(pd.DataFrame({
                "theta_deg": theta, "sequence_id": sid, "step": g["step"].to_numpy(),
                "time_s": g["time_s"].to_numpy(), "pressure_mpa": g["pressure_mpa"].to_numpy(),
                **{c: truth[:, i] for i, c in enumerate(POSITION)},
            }))
    return pd.concat(frames, ignore_index=True)


def _score_rows(model: str, source: str, Y: list[np.ndarray], P: list[np.ndarray],
                **extra) -> list[dict]:
    r, n, m = rmse(Y, P), nrmse(Y, P), max_abs_error(Y, P)
    steps = int(sum(len(y) for y in Y))
    return [dict(model=model, source=source, axis=a, rmse_mm=float(r[i]), nrmse=float(n[i]),
                 max_abs_mm=float(m[i]), n_steps=steps, **extra) for i, a in enumerate(AXES)]


def _score_source(models: list[Surrogate], source: str, df: pd.DataFrame,
                  y_cols: list[str] = POSITION):
    """Scores pooled, per angle, per-step errors and predictions of every model on a source."""
    X, Y, T, keys = sequences_of(df, y_cols)
    thetas = np.array([k[0] for k in keys])
    pooled, by_theta, errors, preds = [], [], [], []
    for m in models:
        P = m.predict(X, T, Y)
        pooled += _score_rows(m.name, source, Y, P)
        for theta in np.unique(thetas):
            idx = np.flatnonzero(thetas == theta)
            by_theta += _score_rows(m.name, source, [Y[i] for i in idx], [P[i] for i in idx],
                                    theta_deg=float(theta))
        err = np.abs(np.concatenate(Y) - np.concatenate(P))
        th = np.concatenate([np.full(len(y), t) for y, t in zip(Y, thetas, strict=True)])
        errors.append(pd.DataFrame({"model": m.name, "source": source, "theta_deg": th,
                                    **{f"abs_error_{a}_mm": err[:, i]
                                       for i, a in enumerate(AXES)}}))
        for (theta, sid), t, y, p in zip(keys, T, Y, P, strict=True):
            preds.append(pd.DataFrame({
                "model": m.name, "source": source, "theta_deg": theta, "sequence_id": sid,
                "time_s": t, **{f"{a}_mm": y[:, i] for i, a in enumerate(AXES)},
                **{f"{a}_pred_mm": p[:, i] for i, a in enumerate(AXES)}}))
    return pooled, by_theta, errors, preds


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
    if Path(cfg.cache_dir).resolve().is_relative_to(out.resolve()):
        raise StudiesError(f"cache_dir {cfg.cache_dir} is inside out_dir {out}, which is "
                           "replaced whole by every run; put the cache elsewhere")
    with output_set() as outs:
        return _run(cfg, out, outs.folder(out))


def _run(cfg: GeneralisationConfig, out: Path, stage: Path) -> GeneralisationResult:
    """The study, writing everything into ``stage`` (swapped in at ``out`` by the caller)."""
    from studies.report import write_report

    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    exp, exp_meta = _load_experiment(cfg)
    train, test = exp[exp["split"] == "train"], exp[exp["split"] == "test"]
    X, Y, T, _ = sequences_of(train)
    timings["load_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    # a fresh tuning study per run (the staged folder starts empty): optuna resumes a stored
    # study by adding trials, so a rerun on the old file would tune further (and after a
    # config change, on stale trials) and not reproduce the first run; the file stays as the
    # record of this run's trials
    db = stage / "tuning.db"
    storage = f"sqlite:///{db.resolve()}"
    models = train_surrogates(X, Y, T, cfg.surrogates, storage=storage,
                              progress=cfg.progress)
    timings["train_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    fea = _fea_scoring_data(cfg, test, exp_meta)
    timings["fea_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    sources = {"experiment": test, "fea": fea.data}
    truth = _bench_truth_data(exp_meta, test, tuple(sorted(fea.data["theta_deg"].unique())))
    if truth is not None:
        sources["bench-truth"] = truth
    pooled, by_theta, errors, preds = [], [], [], []
    for name, df in sources.items():
        p, b, e, tr = _score_source(models, name, df)
        pooled += p
        by_theta += b if name != "experiment" else []
        errors += e
        preds += tr
    timings["score_s"] = time.perf_counter() - t0

    result = GeneralisationResult(
        scores=pd.DataFrame(pooled), scores_by_theta=pd.DataFrame(by_theta),
        errors=pd.concat(errors, ignore_index=True), models=models,
        fea_failures=list(fea.failures), timings_s=timings, out_dir=out,
        trajectories=pd.concat(preds, ignore_index=True),
        meta={"config": cfg.to_dict(), "experiment": {k: exp_meta.get(k) for k in
              ("path", "source", "synthetic", "seed", "n_sequences", "n_steps")},
              "fea": {k: fea.meta.get(k) for k in ("mesh", "solver", "material",
                                                   "thetas_done_deg", "failures")}},
    )
    for m in models:
        m.save(stage / "models")
    (stage / "models" / "inputs.json").write_text(json.dumps(
        {"inputs": ["pressure_mpa", "theta_rad"], "outputs": POSITION}, indent=2))
    t0 = time.perf_counter()
    write_report(result, cfg, folder=stage)
    timings["report_s"] = time.perf_counter() - t0
    return result


def compare_at_theta(model, name: str, cfg: GeneralisationConfig, png: Path) -> pd.DataFrame:
    """Score one fitted model against the FEA at ``cfg.thetas_deg`` and plot a trajectory.

    Returns the per-axis scores (``rmse_mm``, ``nrmse``, ``max_abs_mm``).
    """
    from studies.report import plot_trajectories

    exp, exp_meta = _load_experiment(cfg)
    fea = _fea_scoring_data(cfg, exp[exp["split"] == "test"], exp_meta)
    if fea.failures:
        raise ValueError(f"FEA failed at theta = {fea.failures}")
    from studies.atomic import atomic_path

    surrogate = Surrogate(name, model, needs_true_past=getattr(model, "protocol", None) == "A")
    pooled, _, _, preds = _score_source([surrogate], "fea", fea.data)
    with atomic_path(png) as tmp:
        plot_trajectories(pd.concat(preds, ignore_index=True), cfg.thetas_deg, tmp)
    return pd.DataFrame(pooled)
