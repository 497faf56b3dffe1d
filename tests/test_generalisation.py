"""End-to-end generalisation study at tiny scale: real FEA (coarse P1), bench data, all models."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from fea import SolverSettings
from geometry import MeshSettings
from studies.bench import bench_dataset
from studies.generalisation import GeneralisationConfig, run
from studies.schema import write_dataset
from studies.sequences import generate_sequences
from studies.shipped import write_curves_table
from studies.surrogates import SurrogateConfig
from studies.sweep import sweep_curves

THETAS = (35.0, 90.0, 145.0)
PRINTED = (35.0, 145.0)
MESH = MeshSettings(size_mm=8.0, order=1, wall_size_mm=8.0)   # coarse P1: seconds per angle
SOLVER = SolverSettings(order=1, mixed=False)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("study")
    cache = tmp / "cache"
    curves = sweep_curves(THETAS, mesh=MESH, solver=SOLVER, cache_dir=cache,
                          progress=False).curves
    assert sorted(curves) == list(THETAS)
    write_curves_table(curves, tmp / "bench_curves.parquet")
    seqs = generate_sequences(n_sequences=12, n_steps=180, seed=1)
    df, meta = bench_dataset(curves, seqs, seed=0, thetas=PRINTED, n_test=4)
    meta["curves_file"] = "bench_curves.parquet"
    write_dataset(df, tmp / "bench.parquet", meta)
    cfg = GeneralisationConfig(
        out_dir=str(tmp / "out"), experiment_path=str(tmp / "bench.parquet"),
        thetas_deg=THETAS, mesh=MESH, solver=SOLVER, cache_dir=str(cache),
        surrogates=SurrogateConfig(esn_sizes=(60, 120), n_folds=2, tune_trials=3,
                                   tune_rounds=1, lstm_hidden=8, lstm_epochs=3),
        trajectory_thetas_deg=(90.0,), progress=False, model_cache_dir=str(tmp / "models"))
    return run(cfg)


def test_every_cell_is_filled_with_a_finite_number(study):
    models = {m.name for m in study.models}
    assert models == {"ESN-fixed", "ESN-tuned", "Linear-window", "LSTM-A", "LSTM-A-free"}
    s = study.scores
    full = pd.MultiIndex.from_product([sorted(models), ["bench-truth", "experiment", "fea"],
                                       ["x", "y", "z"]])
    got = pd.MultiIndex.from_frame(s[["model", "source", "axis"]]).sort_values()
    assert got.equals(full.sort_values())
    assert np.isfinite(s[["rmse_mm", "nrmse", "max_abs_mm"]].to_numpy()).all()
    by = study.scores_by_theta
    assert set(by["theta_deg"]) == set(THETAS)
    assert np.isfinite(by["rmse_mm"]).all()


def test_report_files_are_written(study):
    out = study.out_dir
    for name in ("report.md", "scores.parquet", "scores.csv", "scores_by_theta.csv",
                 "table3.csv", "error_histograms.png", "rmse_vs_theta.png", "trajectories.png"):
        assert (out / name).is_file(), name
    report = (out / "report.md").read_text()
    assert "Table 3" in report and "5.722" in report  # the source study's numbers beside ours
    assert (out / "models" / "ESN-tuned.npz").is_file()


def test_seen_angles_score_better_than_unseen_for_the_esn_on_bench_truth(study):
    by = study.scores_by_theta
    esn = by[(by["model"] == "ESN-fixed") & (by["source"] == "bench-truth")]
    per_theta = esn.groupby("theta_deg")["rmse_mm"].mean()
    seen = per_theta.loc[list(PRINTED)].mean()
    unseen = per_theta.drop(list(PRINTED)).mean()
    assert seen < unseen
