"""End-to-end generalisation study at tiny scale: real FEA (coarse P1), bench data, all models."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from fea import SolverSettings
from geometry import MeshSettings
from studies.bench import bench_dataset, bench_truth
from studies.bench_params import BenchParams
from studies.calibration import settled_rows
from studies.curves import AngleInterpolatedCurves
from studies.generalisation import CALIBRATED_FEA, REFERENCE_GAP, GeneralisationConfig, run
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
    result = run(cfg)
    # what the reference-gap test recomputes the gap from
    result.curves, result.test = curves, df[df["split"] == "test"]
    result.train = df[df["split"] == "train"]
    result.params = BenchParams(**meta["bench_params"])
    return result


def test_every_cell_is_filled_with_a_finite_number(study):
    models = {m.name for m in study.models}
    assert models == {"ESN-fixed", "ESN-tuned", "Linear-window", "LSTM-A", "LSTM-A-free"}
    s = study.scores[~study.scores["model"].isin([REFERENCE_GAP, CALIBRATED_FEA])]
    # the bench's recordings are synthetic: source "bench", never "experiment"
    full = pd.MultiIndex.from_product([sorted(models), ["bench", "bench-truth", "fea"],
                                       ["x", "y", "z"]])
    got = pd.MultiIndex.from_frame(s[["model", "source", "axis"]]).sort_values()
    assert got.equals(full.sort_values())
    assert np.isfinite(s[["rmse_mm", "nrmse", "max_abs_mm"]].to_numpy()).all()
    by = study.scores_by_theta
    assert set(by["theta_deg"]) == set(THETAS)
    assert np.isfinite(by["rmse_mm"]).all()


def test_the_reference_gap_is_the_bench_truth_against_the_nominal_fea(study):
    """Recomputed here from the curves and the bench model, sequence by sequence."""
    interp = AngleInterpolatedCurves(study.curves)
    sq = np.zeros(3)
    n = 0
    for theta in THETAS:
        for _, g in study.test.drop_duplicates(["sequence_id", "step"]).groupby("sequence_id"):
            g = g.sort_values("step")
            truth = bench_truth(interp, theta, g["pressure_mpa"], g["hold_s"], study.params)
            fea = study.curves[theta].tip_at(g["pressure_mpa"].to_numpy())
            sq += ((truth - fea) ** 2).sum(axis=0)
            n += len(g)
    gap = study.scores[(study.scores["model"] == REFERENCE_GAP)]
    assert set(gap["source"]) == {"fea"}
    np.testing.assert_allclose(gap.sort_values("axis")["rmse_mm"], np.sqrt(sq / n), rtol=1e-9)
    assert (gap["rmse_mm"] > 0.05).all()  # the bench is warped away from the FEA


def test_the_calibrated_fea_learns_from_the_training_recordings_only_and_nears_the_truth(
        study):
    cal = study.meta["calibration"]["printed-split"]
    assert cal["n_rows"] == len(settled_rows(study.train)) and cal["n_solves"] == 0
    assert cal["residual_mm"]["3d"] < cal["nominal_residual_mm"]["3d"]
    s = study.scores.set_index(["model", "source", "axis"])["rmse_mm"].sort_index()
    gap = np.sqrt((s.loc[REFERENCE_GAP, "fea"] ** 2).sum())
    calibrated = np.sqrt((s.loc[CALIBRATED_FEA, "bench-truth"] ** 2).sum())
    assert calibrated < gap  # the bench is a stiffened, warped FEA: a stiffness scale helps
    assert set(study.scores.loc[study.scores["model"] == CALIBRATED_FEA, "source"]) == \
        {"bench-truth"}


def test_report_files_are_written(study):
    out = study.out_dir
    for name in ("report.md", "scores.parquet", "scores.csv", "scores_by_theta.csv",
                 "table3.csv", "error_histograms.png", "rmse_vs_theta.png", "trajectories.png"):
        assert (out / name).is_file(), name
    report = (out / "report.md").read_text()
    assert "Table 3" in report and "5.722" in report  # the source study's numbers beside ours
    assert (out / "models" / "ESN-tuned.npz").is_file()
    assert "- **Data**: SYNTHETIC" in report and "- **Bench profile**: default" in report
    assert "- **Mode**: not stated" in report  # a configuration that does not say
    assert "## Reading the table" in report and REFERENCE_GAP in report


def test_synthetic_data_is_never_called_experiment_in_the_outputs(study):
    out = study.out_dir
    for name in ("report.md", "scores.csv", "scores_by_theta.csv", "table3.csv"):
        assert "experiment" not in (out / name).read_text().lower(), name
    traj = study.trajectories
    assert {"pressure_mpa", "time_s"} <= set(traj.columns)


def test_seen_angles_score_better_than_unseen_for_the_esn_on_bench_truth(study):
    by = study.scores_by_theta
    esn = by[(by["model"] == "ESN-fixed") & (by["source"] == "bench-truth")]
    per_theta = esn.groupby("theta_deg")["rmse_mm"].mean()
    seen = per_theta.loc[list(PRINTED)].mean()
    unseen = per_theta.drop(list(PRINTED)).mean()
    assert seen < unseen
