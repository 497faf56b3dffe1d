"""The twin's alarms on the virtual bench: silent on clean runs (with or without a rest first),
firing on a fault within a bounded delay."""

from __future__ import annotations

import pytest

from esn import ESN
from studies.bench_faults import REST_SEQUENCE_ID, bench_run, shipped_bench
from studies.generalisation import sequences_of
from twin import ResponseTableSimulator, Twin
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
    return model, table, X, Y


def alarmed_steps(log) -> int:
    return int((log["n_alarms"] > 0).sum())


def test_a_rest_before_the_test_sequences_raises_no_alarm(bench) -> None:
    """The rig sits still for 300 steps at 0 MPa, then runs the bench's test sequences at
    theta = 60: no step may alarm (the k-sigma monitor alarmed on every one of them)."""
    model, table, X, Y = bench
    run = bench_run(THETA, rest_steps=300, seed=3)
    twin = Twin(model, table, THETA)
    log = replay(twin, run, progress=False)
    after = log[log["sequence_id"] != REST_SEQUENCE_ID]
    assert alarmed_steps(after) == 0
