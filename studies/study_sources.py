"""The data a generalisation study trains and scores on: the recordings, the FEA, the truth.

- :func:`load_experiment`: the tidy recordings with their train/test split column (the shipped
  bench dataset of a profile, or the user's file); :func:`recordings_source` names them
  (``bench`` for synthetic recordings, ``experiment`` for real ones).
- :func:`fea_scoring_data`: the FEA tip of every test pressure sequence at every scored angle,
  through the curve sweep (:func:`studies.sweep.fea_dataset`: cached, local processes or Dask).
- :func:`bench_truth_data`: on the virtual bench, its actuator's noise-free truth there.
- :func:`calibrated_fea_data`: the FEA of the material calibrated on a fold's training
  recordings (:func:`studies.calibration.calibrate`, the stiffness scale), there too.

``cfg`` is a :class:`studies.generalisation.GeneralisationConfig`.
"""

from __future__ import annotations

import logging
from pathlib import Path

import pandas as pd

from studies import bench_params
from studies.scoring import POSITION

__all__ = ["BENCH_PROFILES", "bench_truth_data", "calibrated_fea_data", "fea_scoring_data",
           "load_experiment", "material_preset", "recordings_source"]

logger = logging.getLogger(__name__)


#: The bench profiles a study can take its shipped recordings from (those of the bench).
BENCH_PROFILES = tuple(bench_params.BENCH_PROFILES)
_STEP_COLUMNS = ["sequence_id", "step", "time_s", "pressure_mpa"]


def recordings_source(meta: dict) -> str:
    """The ``source`` label of a dataset's test recordings in the study's tables: ``bench``
    for synthetic recordings (the virtual bench), ``experiment`` for real ones only."""
    return "bench" if meta.get("synthetic") or meta.get("source") == "bench" else "experiment"


def load_experiment(cfg) -> tuple[pd.DataFrame, dict]:
    """The recordings of ``cfg`` (a table with a ``split`` column) and their metadata (with
    ``path``); the shipped bench dataset of ``cfg.bench_profile`` if no path is given."""
    from studies.errors import StudiesError
    from studies.schema import read_dataset

    if cfg.experiment_path is None:
        from studies.shipped import bench_dataset_path

        path = bench_dataset_path(cfg.bench_profile)
    else:
        path = Path(cfg.experiment_path)
    df, meta = read_dataset(path)
    col = cfg.split_column
    if col not in df.columns:
        raise StudiesError(f"{path}: the study needs a {col!r} column (train/test) per "
                           "sequence; name the data's split column with [data] split_column")
    values = set(df[col].astype(str).unique())
    if not {"train", "test"} <= values or values - {"train", "test"}:
        raise StudiesError(f"{path}: column {col!r} must hold 'train' and 'test' (one per "
                           f"sequence), got {sorted(values)}")
    if col != "split":
        df = df.rename(columns={col: "split"})
    meta = dict(meta, path=str(path))
    return df, meta


def fea_scoring_data(cfg, test: pd.DataFrame, exp_meta: dict,
                      thetas: tuple[float, ...] | None = None):
    """FEA tip of every test pressure sequence at every angle (one tidy table).

    When the experimental data is a bench dataset whose nominal FEA curves lie beside it and
    were solved with exactly ``cfg``'s settings (same content hash), they seed the curve cache
    instead of being solved again. ``thetas``: the angles, degrees (default
    ``cfg.thetas_deg``)."""
    from studies.commands.fea_dataset import executor_for
    from studies.shipped import bench_curves_path, read_curves_table
    from studies.sweep import fea_dataset, seed_cache

    material = material_preset(cfg.material)
    nominal = bench_curves_path(exp_meta, exp_meta["path"]) if exp_meta.get("path") else None
    if nominal is not None:
        seeded = seed_cache(read_curves_table(nominal), design=cfg.design,
                            material=material, mesh=cfg.mesh,
                            solver=cfg.solver, cache_dir=cfg.cache_dir)
        logger.info("FEA curves of %d angle(s) taken from %s (same settings hash)", len(seeded),
                    nominal)
    with executor_for(cfg.workers, cfg.dask) as executor:
        return fea_dataset(cfg.thetas_deg if thetas is None else thetas,
                           test.drop_duplicates(["sequence_id", "step"])[_STEP_COLUMNS],
                           design=cfg.design, material=material, mesh=cfg.mesh,
                           solver=cfg.solver, cache_dir=cfg.cache_dir, executor=executor,
                           progress=cfg.progress)


def material_preset(name: str | None):
    """The material of ``name``: a preset of :mod:`fea.presets` or a material file
    (`fea.material_file.load_material`); None: None, the sweep's default."""
    if name is None:
        return None
    from fea.material_file import load_material

    return load_material(name)[0]


def bench_truth_data(exp_meta: dict, test: pd.DataFrame, thetas: tuple[float, ...]
                      ) -> pd.DataFrame | None:
    """The bench actuator's truth for every test sequence at every angle, if the data is
    the bench's and its nominal curves cover the angles."""
    if exp_meta.get("source") != "bench" or "hold_s" not in test.columns:
        return None
    from studies.bench import bench_settings, bench_truth
    from studies.shipped import bench_curves

    interp = bench_curves(exp_meta, exp_meta["path"])
    if interp is None or min(thetas) < interp.thetas.min() or max(thetas) > interp.thetas.max():
        logger.warning("bench nominal curves do not span %s; no bench-truth scores", thetas)
        return None
    params, effects, seed = bench_settings(exp_meta)  # the profile's prints and effects too
    seqs = _steps(test, ["hold_s"])
    frames = []
    for theta in thetas:
        for _, g in seqs.groupby("sequence_id", sort=True):
            truth = bench_truth(interp, theta, g["pressure_mpa"], g["hold_s"], params,
                                profile=effects, seed=seed)
            frames.append(_tip_table(theta, g, truth))
    return pd.concat(frames, ignore_index=True)


def calibrated_fea_data(cfg, train: pd.DataFrame, test: pd.DataFrame,
                        thetas: tuple[float, ...]) -> tuple[pd.DataFrame, dict]:
    """The FEA tip of every test sequence at ``thetas`` for the material calibrated on
    ``train`` (a fold's training recordings only; never the test split).

    The stiffness scale (:func:`studies.calibration.calibrate`, ``params=("scale",)``: no FEA
    solve) is fitted to the settled training samples, with a tip offset per printed angle,
    over the nominal curves of ``cfg``'s settings (from the curve cache the FEA scoring
    filled). Returns the table and what the calibration found (``scale``, ``residual_mm``,
    ``nominal_residual_mm``, ``n_solves``, ``n_rows``).
    """
    from fea.presets import TPU_95A
    from studies.calibration import calibrate
    from studies.sweep import sweep_curves

    material = material_preset(cfg.material) or TPU_95A
    angles = set(thetas) | set(train["theta_deg"].astype(float))
    curves = sweep_curves(angles, design=cfg.design, material=material, mesh=cfg.mesh,
                          solver=cfg.solver, cache_dir=cfg.cache_dir, progress=False).curves
    cal = calibrate(train, curves, material, params=("scale",))
    logger.info("calibrated on %d settled training samples: stiffness scale %.4f, residual "
                "%.3f mm (nominal %.3f mm)", cal.n_rows, cal.scale, cal.residual_mm["3d"],
                cal.nominal_residual_mm["3d"])
    seqs = _steps(test)
    frames = [_tip_table(theta, g, cal.curves.tip_at(theta, g["pressure_mpa"].to_numpy()))
              for theta in thetas for _, g in seqs.groupby("sequence_id", sort=True)]
    found = {"scale": cal.scale, "residual_mm": cal.residual_mm,
             "nominal_residual_mm": cal.nominal_residual_mm, "n_solves": cal.n_solves,
             "n_rows": cal.n_rows}
    return pd.concat(frames, ignore_index=True), found


def _steps(test: pd.DataFrame, extra: list[str] = ()) -> pd.DataFrame:
    """The test split's steps, once each (every angle of the recordings runs the same
    sequences), sorted by sequence and step."""
    return (test.drop_duplicates(["sequence_id", "step"]).sort_values(["sequence_id", "step"])
            [_STEP_COLUMNS + list(extra)].reset_index(drop=True))


def _tip_table(theta: float, steps: pd.DataFrame, tip_mm) -> pd.DataFrame:
    """A tidy table of one sequence's tip (n, 3) mm at ``theta`` over its ``steps``."""
    return pd.DataFrame({"theta_deg": theta, **{c: steps[c].to_numpy() for c in _STEP_COLUMNS},
                         **{c: tip_mm[:, i] for i, c in enumerate(POSITION)}})
