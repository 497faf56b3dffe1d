"""Calibration of the material to recordings: the scale identity the free stiffness scale
rests on (checked with the solver), recovery of a known material, Drucker stability, the
material file, the CLI, and what it achieves on the shipped bench at unseen angles."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from _settled import PRINTED, settled_recordings

from fea.errors import MaterialError
from fea.presets import TPU_95A
from studies.bench import bench_settings, bench_truth
from studies.calibration import (
    CalibrationError,
    ScaledCurve,
    calibrate,
    calibrated_material,
    rest_zero_offset,
    rest_zeroed,
    settled_rows,
)
from studies.calibration_solves import stable_ratio_bracket
from studies.schema import read_dataset
from studies.shipped import (
    bench_curves,
    bench_dataset_path,
    read_curves_table,
    shipped_curves_path,
)


@pytest.fixture(scope="module")
def nominal():
    return read_curves_table(shipped_curves_path())


def test_scaling_the_energy_is_the_nominal_solve_at_p_over_s_on_a_tube():
    """W -> s W (five constants and K) under follower pressure p: exactly the nominal solution
    at p / s (thick tube sector, the default mixed P2 solver)."""
    from fea import solve
    from fea.verification import TUBE_SECTOR_SUPPORTS, tube_sector_mesh

    mesh = tube_sector_mesh(0.010, 0.020, 0.002, (1, 4, 1))
    s, p_pa = 1.6, 4e6
    kw = dict(pressure_on="inner", fixed=TUBE_SECTOR_SUPPORTS, tip="z1")
    scaled = solve(mesh, calibrated_material(TPU_95A, s), [p_pa], **kw)
    nominal = solve(mesh, TPU_95A, [p_pa / s], **kw)
    assert scaled.converged and nominal.converged
    travel = np.linalg.norm(nominal.tip_m[-1] - nominal.reference_tip_m)
    assert travel > 1e-3  # 1.3 mm on a 10 mm bore: well into the nonlinear range
    np.testing.assert_allclose(scaled.tip_m[-1], nominal.tip_m[-1], rtol=0, atol=1e-6 * travel)
    np.testing.assert_allclose(scaled.cavity_volume_m3, nominal.cavity_volume_m3, rtol=1e-8)


@pytest.mark.slow
def test_scaling_the_energy_is_the_nominal_solve_at_p_over_s_on_the_spa():
    """The same on the actuator itself (coarse P1 mesh, tight tolerance)."""
    from fea import SolverSettings, solve
    from geometry import MeshSettings, SPADesign, mesh_design

    spa = mesh_design(SPADesign(theta_deg=60.0), MeshSettings(size_mm=10.0, wall_size_mm=10.0,
                                                              order=1))
    settings = SolverSettings(order=1, mixed=False, rtol=1e-9)
    s, p_pa = 1.6, 0.3e6
    scaled = solve(spa, calibrated_material(TPU_95A, s), [p_pa], settings=settings)
    nominal = solve(spa, TPU_95A, [p_pa / s], settings=settings)
    other = solve(spa, TPU_95A, [p_pa], settings=settings)
    assert scaled.converged and nominal.converged and other.converged
    travel = np.linalg.norm(nominal.tip_m[-1] - nominal.reference_tip_m)
    assert travel > 1e-4
    np.testing.assert_allclose(scaled.tip_m[-1], nominal.tip_m[-1], rtol=0,
                               atol=1e-6 * travel)
    np.testing.assert_allclose(scaled.cavity_volume_m3[-1], nominal.cavity_volume_m3[-1],
                               rtol=1e-9)
    # and it is not trivially so: at the same pressure the scaled material moves less
    assert np.linalg.norm(other.tip_m[-1] - nominal.tip_m[-1]) > 0.3 * travel


def test_calibrated_material_scales_all_six_constants_and_keeps_drucker_stability():
    m = calibrated_material(TPU_95A, 1.3, 0.8)
    np.testing.assert_allclose(m.constants_pa, TPU_95A.constants_pa * [1.3, 1.3, 1.04, 1.04,
                                                                       1.04])
    assert m.bulk_modulus_pa == pytest.approx(1.3 * TPU_95A.bulk_modulus_pa)
    with pytest.raises(MaterialError, match="Drucker-unstable"):
        calibrated_material(TPU_95A, 1.0, 0.1)
    lo, hi = stable_ratio_bracket(TPU_95A, 0.1, 2.0)
    assert 0.1 < lo < 0.5 and hi == 2.0
    calibrated_material(TPU_95A, 1.0, lo)  # stable at the raised end
    with pytest.raises(MaterialError):
        calibrated_material(TPU_95A, 1.0, 0.98 * lo)


def test_scale_only_recovers_a_known_stiffer_material_with_its_offsets_and_no_solve(nominal):
    offsets = np.array([[0.3, -0.2, 0.1], [0.0, 0.4, -0.3], [-0.2, 0.0, 0.2], [0.1, 0.1, 0.1]])
    cal = calibrate(settled_recordings(nominal, 1.18, offsets), nominal, TPU_95A)
    assert cal.scale == pytest.approx(1.18, rel=1e-6)
    assert cal.n_solves == 0 and cal.ratio == 1.0 and cal.params == ("scale",)
    np.testing.assert_allclose([cal.offsets_mm[t] for t in PRINTED], offsets, atol=1e-6)
    assert cal.residual_mm["3d"] < 1e-6 < cal.nominal_residual_mm["3d"]
    assert cal.material == calibrated_material(TPU_95A, cal.scale)
    # the calibrated curves at an angle never recorded: the nominal curve at p / s
    np.testing.assert_allclose(cal.curves.tip_at(90.0, [0.6]),
                               nominal[90.0].tip_at([0.6 / cal.scale]))
    assert cal.curves.thetas.tolist() == sorted(nominal)


def test_noisy_recordings_give_the_scale_within_its_uncertainty(nominal):
    cal = calibrate(settled_recordings(nominal, 1.25, noise_mm=0.3, seed=4), nominal, TPU_95A)
    assert cal.scale == pytest.approx(1.25, rel=0.02)
    assert cal.residual_mm["3d"] == pytest.approx(0.3 * np.sqrt(3), rel=0.15)


def test_a_softer_material_is_not_extrapolated_beyond_the_curves(nominal, caplog):
    rec = settled_recordings(nominal, 1.0)
    for t in PRINTED:  # 25 % more travel than the nominal FEA
        rows = rec["theta_deg"] == t
        rest = nominal[t].tip_at([0.0])[0]
        rec.loc[rows, ["x_mm", "y_mm", "z_mm"]] = rest + 1.25 * (rec.loc[rows, ["x_mm", "y_mm",
                                                                            "z_mm"]] - rest)
    cal = calibrate(rec, nominal, TPU_95A, fit_offsets=False)
    assert cal.scale == pytest.approx(1.0, abs=2e-3)  # held at max p / p_max
    assert "lower bound" in caplog.text
    with pytest.raises(CalibrationError, match="answers pressures up to 0.48"):
        ScaledCurve(nominal[60.0], 0.8).tip_at([0.5])


def test_settled_rows_take_the_last_sample_of_each_step_held_long_enough():
    rec = pd.DataFrame({"sequence_id": [0, 0, 0, 0, 1], "step": [0, 0, 1, 2, 0],
                        "time_s": [0.0, 1.0, 2.0, 3.0, 0.0], "hold_s": [3.0, 3.0, 1.0, 5.0, 2.5],
                        "theta_deg": 60.0, "pressure_mpa": [0.2, 0.2, 0.4, 0.3, 0.5],
                        "x_mm": [1.0, 2.0, 3.0, 4.0, 5.0], "y_mm": 0.0, "z_mm": 0.0})
    rows = settled_rows(rec, min_hold_s=2.0)
    assert rows["x_mm"].tolist() == [2.0, 4.0, 5.0]
    with pytest.raises(CalibrationError, match="no settled sample"):
        settled_rows(rec, min_hold_s=10.0)
    with pytest.raises(CalibrationError, match=r"missing column\(s\) \['z_mm'\]"):
        settled_rows(rec.drop(columns="z_mm"))


def test_calibrate_refuses_unknown_params_and_angles_without_curves(nominal):
    rec = settled_recordings(nominal, 1.1)
    with pytest.raises(CalibrationError, match="params must be one of scale, scale,nonlinear"):
        calibrate(rec, nominal, TPU_95A, params=("nonlinear",))
    some = {t: nominal[t] for t in (35.0, 60.0)}
    with pytest.raises(CalibrationError, match="recordings at 120, 145 deg have no FEA curve"):
        calibrate(rec, some, TPU_95A)


def _unseen_rmse(curves, test, interp, meta, thetas=None, settled=False) -> float:
    """3D RMSE (mm) of ``curves`` against the bench truth of the test sequences at the unseen
    angles (or ``thetas``): every sample, or (``settled``) the ones :func:`settled_rows` keeps."""
    params, effects, seed = bench_settings(meta)
    errors = []
    for theta in interp.thetas if thetas is None else thetas:
        if theta in PRINTED:
            continue
        for _, g in test.groupby("sequence_id"):
            truth = bench_truth(interp, theta, g["pressure_mpa"], g["hold_s"], params,
                                profile=effects, seed=seed)
            rows = g.assign(theta_deg=theta, **dict(zip(("x_mm", "y_mm", "z_mm"), truth.T,
                                                        strict=True)))
            if settled:
                rows = settled_rows(rows)
            errors.append(curves.tip_at(theta, rows["pressure_mpa"].to_numpy())
                          - rows[["x_mm", "y_mm", "z_mm"]].to_numpy())
    e = np.vstack(errors)
    return float(np.sqrt(np.mean(np.sum(e**2, axis=1))))


@pytest.mark.parametrize("profile, closes", [("default", 0.6), ("hard", 0.45)])
def test_calibration_on_the_bench_closes_most_of_the_nominal_gap_at_unseen_angles(
        profile, closes):
    path = bench_dataset_path(profile)
    df, meta = read_dataset(path)
    interp = bench_curves(meta, path)
    cal = calibrate(df[df["split"] == "train"], interp, TPU_95A)
    test = df[df["split"] == "test"]
    nominal, calibrated = (_unseen_rmse(c, test, interp, meta) for c in (interp, cal.curves))
    assert calibrated < (1 - closes) * nominal
    assert 1.15 < cal.scale < 1.5  # the bench is stiffer than the nominal FEA
    assert cal.residual_mm["3d"] < 0.5 * cal.nominal_residual_mm["3d"]


@pytest.mark.parametrize("profile, closes", [("default", 0.68), ("hard", 0.52)])
def test_calibration_closes_more_of_the_gap_on_settled_samples_than_on_all(profile, closes):
    """The FEA is quasi-static and the calibration fits settled positions: at unseen angles
    (5 of the 19, to stay fast) it closes more of the nominal gap on the settled samples than
    on all of them, transients included (at these 5: 72 / 56 % settled, 66 / 49 % all, default /
    hard; benchmarks/bench_calibration.py at all 19: 71 / 61 % settled, 66 / 53 % all)."""
    path = bench_dataset_path(profile)
    df, meta = read_dataset(path)
    interp = bench_curves(meta, path)
    cal = calibrate(df[df["split"] == "train"], interp, TPU_95A)
    test = df[df["split"] == "test"]
    thetas = (50.0, 75.0, 90.0, 105.0, 130.0)
    gap = {settled: [_unseen_rmse(c, test, interp, meta, thetas, settled)
                     for c in (interp, cal.curves)] for settled in (False, True)}
    closed = {k: 1 - calibrated / nominal for k, (nominal, calibrated) in gap.items()}
    assert closed[True] > closed[False] + 0.04
    assert closed[True] > closes, closed


def test_record_is_a_material_file_that_loads_back(nominal, tmp_path):
    from fea.material_file import CONSTANT_KEYS, load_material

    cal = calibrate(settled_recordings(nominal, 1.2), nominal, TPU_95A)
    record = cal.record(data_sha256="abc")
    assert set(CONSTANT_KEYS) <= set(record)
    assert record["calibration"]["n_solves"] == 0
    assert record["calibration"]["data_sha256"] == "abc"
    path = tmp_path / "m.json"
    path.write_text(json.dumps(record))
    material, _ = load_material(str(path))
    assert material == cal.material


def test_cli_calibrate_writes_the_material_file(tmp_path, capsys):
    from fea.material_file import load_material
    from studies.cli import main

    out = tmp_path / "material.json"
    assert main(["calibrate", "--data", str(bench_dataset_path()), "--out", str(out)]) == 0
    record = json.loads(out.read_text())
    text = capsys.readouterr().out
    assert "scale" in text and "0 FEA solves" in text
    assert record["calibration"]["params"] == ["scale"]
    assert len(record["calibration"]["data_sha256"]) == 64
    assert record["calibration"]["residual_mm"]["3d"] < 1.5
    material, _ = load_material(str(out))
    assert material.shear_modulus_pa > TPU_95A.shear_modulus_pa


def test_cli_calibrate_refuses_data_without_positions(tmp_path, capsys):
    from studies.cli import main

    df, meta = read_dataset(bench_dataset_path())
    bad = tmp_path / "bad.csv"
    df.drop(columns=["z_mm"]).to_csv(bad, index=False)
    assert main(["calibrate", "--data", str(bad), "--out", str(tmp_path / "m.json")]) == 2
    assert "spatwin calibrate: error:" in capsys.readouterr().err


@pytest.mark.slow
def test_nonlinear_ratio_is_fitted_by_cached_solves_and_beats_the_scale_alone(tmp_path):
    """Recordings of a material with softer second-order constants (r = 0.7, s = 1.2), coarse
    P1 mesh at two "printed" angles: the 2-parameter fit lowers the residual the scale alone
    leaves, stays Drucker-stable, counts its solves, and a rerun solves nothing."""
    import dataclasses

    from fea import SolverSettings
    from geometry import MeshSettings
    from studies.curve_sweep import sweep_curves

    mesh = MeshSettings(size_mm=10.0, wall_size_mm=10.0, order=1)
    solver = dataclasses.replace(SolverSettings(), order=1, mixed=False)
    kw = dict(mesh=mesh, solver=solver, cache_dir=tmp_path / "cache", progress=False)
    printed = (60.0, 120.0)
    base = sweep_curves(printed, material=TPU_95A, **kw).curves
    truth = sweep_curves(printed, material=calibrated_material(TPU_95A, 1.0, 0.7), **kw).curves
    p = np.tile(np.arange(0.1, 0.61, 0.05), 2)
    rec = pd.concat([pd.DataFrame(dict(theta_deg=t, pressure_mpa=p, **dict(zip(
        ("x_mm", "y_mm", "z_mm"), ScaledCurve(truth[t], 1.2).tip_at(p).T, strict=True))))
        for t in printed], ignore_index=True)
    scale_only = calibrate(rec, base, TPU_95A, fit_offsets=False)
    two = calibrate(rec, base, TPU_95A, ("scale", "nonlinear"), fit_offsets=False,
                    final_thetas=(60.0, 90.0, 120.0), cache_dir=tmp_path / "cache")
    assert two.params == ("scale", "nonlinear") and 0.5 <= two.ratio < 1.0
    assert two.residual_mm["3d"] < 0.5 * scale_only.residual_mm["3d"]
    assert two.scale == pytest.approx(1.2, rel=0.05)
    assert len(two.history) in (3, 4)  # bracket ends, nominal, maybe the vertex
    new_ratios = len(two.history) - 1
    assert two.n_solves == 2 * new_ratios + 1  # + the calibrated material at 90 deg
    assert two.curves.thetas.tolist() == [60.0, 90.0, 120.0]
    again = calibrate(rec, base, TPU_95A, ("scale", "nonlinear"), fit_offsets=False,
                      final_thetas=(60.0, 90.0, 120.0), cache_dir=tmp_path / "cache")
    assert again.n_solves == 0 and again.ratio == two.ratio


def test_the_module_walkthrough_runs_as_written():
    import doctest

    import studies.calibration

    result = doctest.testmod(studies.calibration, raise_on_error=False)
    assert result.attempted > 0 and result.failed == 0


def test_cli_calibrate_names_a_split_the_data_does_not_have(tmp_path, capsys):
    from studies.cli import main

    assert main(["calibrate", "--data", str(bench_dataset_path()), "--split", "tran",
                 "--out", str(tmp_path / "m.json")]) == 2
    assert "no row has split 'tran'; its splits are test, train" in capsys.readouterr().err


def test_rest_zero_offset_recovers_a_tracker_zero_error_when_the_prints_offsets_average_out(
        nominal):
    """A stiffer material seen through a shifted tracker, the prints' own offsets summing to
    zero over the printed angles: the estimate is the shift, exactly; subtracting it gives the
    true-frame recordings back."""
    zero = np.array([0.8, 0.2, -0.4])
    prints = np.array([[0.3, -0.2, 0.1], [0.0, 0.4, -0.3], [-0.2, 0.0, 0.2], [-0.1, -0.2, 0.0]])
    true = settled_recordings(nominal, 1.18, prints)
    seen = rest_zeroed(true, -zero)
    np.testing.assert_allclose(rest_zero_offset(seen, nominal), zero, atol=1e-6)
    back = rest_zeroed(seen, rest_zero_offset(seen, nominal))
    np.testing.assert_allclose(back[["x_mm", "y_mm", "z_mm"]], true[["x_mm", "y_mm", "z_mm"]],
                               atol=1e-6)


def test_rest_zero_offset_on_the_hard_bench_finds_its_camera_bias_at_rest():
    """On the hard bench's training split (synthetic) the estimate minus the same estimate on
    the truth columns is the camera's bias at the rest tip (scale, rotation and offset of
    ``camera_frame`` at (140, 0, 0) mm: +0.86 / +0.17 / -0.36 mm) within 0.05 mm; the estimate
    itself is within 0.1 mm of it in x, but 0.6 mm off in z: the scaled FEA's misfit of the
    hard profile's dynamics (Mullins, rate-dependent settling) leaks into it."""
    from studies.bench import camera_frame

    path = bench_dataset_path("hard")
    df, meta = read_dataset(path)
    train = df[df["split"] == "train"]
    curves = bench_curves(meta, path)
    _, effects, _ = bench_settings(meta)
    rest = curves.tip_at(90.0, [0.0])
    camera = (camera_frame(rest, effects) - rest)[0]
    found = rest_zero_offset(train, curves)
    truth = train.drop(columns=["x_mm", "y_mm", "z_mm"]).rename(
        columns={f"{a}_true_mm": f"{a}_mm" for a in "xyz"})
    np.testing.assert_allclose(found - rest_zero_offset(truth, curves), camera, atol=0.05)
    assert abs(found[0] - camera[0]) < 0.1
    assert 0.4 < camera[2] - found[2] < 0.7
    # the default bench has no camera bias: the estimate is within 0.1 mm of zero
    df0, meta0 = read_dataset(bench_dataset_path())
    assert np.abs(rest_zero_offset(df0[df0["split"] == "train"], curves)).max() < 0.1
