"""The data a generalisation study trains and scores on: the recordings, the FEA, the truth.

- :func:`load_experiment`: the tidy recordings with their train/test split column (the shipped
  bench dataset of a profile, or the user's file); :func:`recordings_source` names them
  (``bench`` for synthetic recordings, ``experiment`` for real ones).
- :func:`fea_scoring_data`: the FEA tip of every test pressure sequence at every scored angle,
  through the curve sweep (:func:`studies.sweep.fea_dataset`: cached, local processes or Dask).
- :func:`bench_truth_data`: on the virtual bench, its actuator's noise-free truth there.

``cfg`` is a :class:`studies.generalisation.GeneralisationConfig`.
"""

from __future__ import annotations

import logging
from pathlib import Path

import pandas as pd

from studies.scoring import POSITION

__all__ = ["BENCH_PROFILES", "bench_truth_data", "fea_scoring_data", "load_experiment",
           "material_preset", "recordings_source"]

logger = logging.getLogger(__name__)


#: The bench profiles a study can take its shipped recordings from.
BENCH_PROFILES = ("default", "hard")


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

        path = bench_dataset_path() if cfg.bench_profile == "default" else \
            bench_dataset_path(cfg.bench_profile)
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

    seqs = (test.drop_duplicates(["sequence_id", "step"])
            [["sequence_id", "step", "time_s", "pressure_mpa"]].reset_index(drop=True))
    material = material_preset(cfg.material)
    nominal = bench_curves_path(exp_meta, exp_meta["path"]) if exp_meta.get("path") else None
    if nominal is not None:
        seeded = seed_cache(read_curves_table(nominal), design=cfg.design,
                            material=material, mesh=cfg.mesh,
                            solver=cfg.solver, cache_dir=cfg.cache_dir)
        logger.info("FEA curves of %d angle(s) taken from %s (same settings hash)", len(seeded),
                    nominal)
    with executor_for(cfg.workers, cfg.dask) as executor:
        return fea_dataset(cfg.thetas_deg if thetas is None else thetas, seqs,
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
    seqs = test.drop_duplicates(["sequence_id", "step"]).sort_values(["sequence_id", "step"])
    frames = []
    for theta in thetas:
        for sid, g in seqs.groupby("sequence_id", sort=True):
            truth = bench_truth(interp, theta, g["pressure_mpa"], g["hold_s"], params,
                                profile=effects, seed=seed)
            frames.append(pd.DataFrame({
                "theta_deg": theta, "sequence_id": sid, "step": g["step"].to_numpy(),
                "time_s": g["time_s"].to_numpy(), "pressure_mpa": g["pressure_mpa"].to_numpy(),
                **{c: truth[:, i] for i, c in enumerate(POSITION)},
            }))
    return pd.concat(frames, ignore_index=True)
