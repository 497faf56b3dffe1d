"""The twin's alarms on the virtual bench: silent on clean runs (with or without a rest first),
firing on a fault within a bounded delay."""

from __future__ import annotations

import pytest

from esn import ESN
from studies.bench_faults import REST_SEQUENCE_ID, bench_responder, bench_run, shipped_bench
from studies.generalisation import sequences_of
from twin import PredictiveSpread, ResponseTableSimulator, Twin, cv_residuals
from twin.faults import Fault, inject
from twin.replay import replay

THETA = 60.0


@pytest.fixture(scope="module")
def bench():
    data, interp = shipped_bench()
    X, Y, _, _ = sequences_of(data[data["split"] == "train"])
    model = ESN(n_reservoir=100, spectral_radius=0.95, sparsity=0.97, ridge=0.1,
                readout="1_u_x", seed=42).fit(X, Y)
    from studies.shipped import read_curves_table

    curves = read_curves_table("studies/data/bench_curves.parquet")
    table = ResponseTableSimulator.from_curves(list(curves.values()))
    spread = PredictiveSpread.from_residuals(*cv_residuals(model, X, Y, n_folds=5))
    return model, table, spread


def alarmed_steps(log) -> int:
    return int((log["n_alarms"] > 0).sum())


def test_a_rest_before_the_test_sequences_raises_no_alarm(bench) -> None:
    """The rig sits still for 300 steps at 0 MPa, then runs the bench's test sequences at
    theta = 60: no step may alarm (the k-sigma monitor alarmed on every one of them)."""
    model, table, spread = bench
    run = bench_run(THETA, rest_steps=300, seed=3)
    for kw in ({}, {"spread": spread}):  # a scale learned by the run, or the model's CV spread
        log = replay(Twin(model, table, THETA, **kw), run, progress=False)
        after = log[log["sequence_id"] != REST_SEQUENCE_ID]
        assert alarmed_steps(after) == 0
        assert (log["sequence_id"] == REST_SEQUENCE_ID).sum() == 300


@pytest.mark.parametrize("fault", [Fault("leak", 150), Fault("offset", 150, axis="z"),
                                   Fault("marker_swap", 150), Fault("stiffening", 200)],
                         ids=lambda f: f.kind)
def test_a_fault_is_found_within_20_steps(bench, fault: Fault) -> None:
    model, table, spread = bench
    run = inject(bench_run(THETA, seed=4), fault, bench_responder(THETA))
    log = replay(Twin(model, table, THETA, spread=spread), run, progress=False)
    assert alarmed_steps(log[: fault.step]) == 0
    onsets = log.index[log["events"].str.contains("fault:measurement")]
    assert 0 <= onsets[0] - fault.step <= 20, onsets[:3]


def test_a_dropout_is_reported_as_a_dropout(bench) -> None:
    model, table, spread = bench
    run = inject(bench_run(THETA, seed=5), Fault("dropout", 150, size=1.0))
    assert run["fault"].sum() >= 1 and run.loc[150, ["x_mm", "y_mm", "z_mm"]].isna().all()
    log = replay(Twin(model, table, THETA, spread=spread), run, progress=False)
    assert log.loc[150, "events"] == "dropout:measurement:xyz"
    assert log["events"].str.contains("dropout_end").sum() == 1
    assert alarmed_steps(log) == 0


def test_with_an_exact_model_a_stiffening_is_found_within_20_steps() -> None:
    """The stiffening's slow runs are the model's, not the detector's: with the bench's
    noise-free truth as the model (the residual is the camera's 0.3 mm noise), the same
    detector finds a 10 % stiffening within 20 steps at 90 deg, also at test steps 150 and 250,
    where the study's ESN needs 45 and 53 (benchmarks/RESULTS.md, issue 19)."""
    from twin.detect import ResidualDetector

    cols, true_cols = ["x_mm", "y_mm", "z_mm"], ["x_true_mm", "y_true_mm", "z_true_mm"]
    train = bench_run(THETA, seed=3, split="train")
    spread = PredictiveSpread.from_residuals(  # the camera's spread
        train[true_cols].to_numpy() - train[cols].to_numpy(), train["pressure_mpa"].to_numpy(),
        train.groupby("sequence_id").cumcount().to_numpy())
    clean = bench_run(90.0, seed=2015)
    truth = clean[true_cols].to_numpy()  # the actuator as built
    p = clean["pressure_mpa"].to_numpy()
    seq_step = clean.groupby("sequence_id").cumcount().to_numpy()
    for fault in (None, Fault("stiffening", 150), Fault("stiffening", 250)):
        run = clean if fault is None else inject(clean, fault, bench_responder(90.0))
        meas = run[cols].to_numpy()
        det = ResidualDetector("measurement", spread, nan_is_dropout=True)
        onsets = [e.step for k in range(len(run))
                  for e in det.check(k, truth[k] - meas[k], p[k], int(seq_step[k]), truth[k])
                  if e.kind == "fault"]
        if fault is None:
            assert onsets == []
        else:
            assert onsets and 0 <= onsets[0] - fault.step <= 20, onsets
