"""``spatwin twin-model``: the hold-aware hybrid fitted from recordings, saved, and replayed by
``spatwin twin --model FOLDER``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from fea.surface import AngleInterpolatedCurves
from studies import cli
from studies.bench_faults import with_holds
from studies.schema import read_dataset, write_dataset
from studies.scoring import sequences_of
from studies.shipped import read_curves_table
from twin.settling import SettlingHybrid, default_learner

BENCH = Path(__file__).resolve().parents[1] / "studies" / "data" / "bench.parquet"
CURVES = BENCH.with_name("bench_curves.parquet")


def test_the_saved_model_is_the_one_the_api_fits(tmp_path, capsys) -> None:
    """The folder loads as the SettlingHybrid fitted directly on the same train rows, and
    its fit.json names the data, its hash and that it is synthetic."""
    out = tmp_path / "model"
    assert cli.main(["twin-model", "--data", str(BENCH), "--split", "train",
                     "--n-reservoir", "40", "--out", str(out)]) == 0
    assert "SYNTHETIC" in capsys.readouterr().out
    df, _ = read_dataset(BENCH)
    train = df[df["split"] == "train"]
    X, Y, _, _ = sequences_of(train)
    X = with_holds(train, X)
    direct = SettlingHybrid(default_learner(40),
                            prior=AngleInterpolatedCurves(read_curves_table(CURVES))).fit(X, Y)
    loaded = SettlingHybrid.load(out)
    np.testing.assert_allclose(loaded.predict(X[:2])[1], direct.predict(X[:2])[1], atol=1e-9)
    record = json.loads((out / "fit.json").read_text())
    assert record["data_synthetic"] is True and record["split"] == "train"
    assert record["n_sequences"] == len(X) and len(record["data_sha256"]) == 64


def test_holds_come_from_the_step_times_without_a_hold_column(tmp_path) -> None:
    """A recording without ``hold_s`` gets each step's hold from the time to the next step,
    which for the bench's steps is the hold itself (but for each sequence's last step)."""
    df, meta = read_dataset(BENCH)
    train = df[(df["split"] == "train") & (df["theta_deg"] == 60.0)]
    path = tmp_path / "rec.parquet"
    write_dataset(train.drop(columns=["hold_s"]), path, meta)
    out = tmp_path / "model"
    assert cli.main(["twin-model", "--data", str(path), "--n-reservoir", "30",
                     "--out", str(out)]) == 0
    model = SettlingHybrid.load(out)
    x = np.column_stack([train["pressure_mpa"].iloc[:8], np.deg2rad(train["theta_deg"].iloc[:8]),
                         train["hold_s"].iloc[:8]])
    assert np.isfinite(model.predict([x])[0]).all()


def test_a_bad_split_is_one_line_and_writes_nothing(tmp_path, capsys) -> None:
    out = tmp_path / "model"
    code = cli.main(["twin-model", "--data", str(BENCH), "--split", "calibration",
                     "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert "its splits are test, train" in err[0]
    assert not out.exists()


def test_the_twin_replays_a_run_with_the_fitted_folder(tmp_path) -> None:
    """End to end: fit, then replay one bench test sequence at 60 deg through the twin."""
    out = tmp_path / "model"
    assert cli.main(["twin-model", "--data", str(BENCH), "--split", "train",
                     "--n-reservoir", "40", "--out", str(out)]) == 0
    df, meta = read_dataset(BENCH)
    run = df[(df["split"] == "test") & (df["theta_deg"] == 60.0)]
    run = run[run["sequence_id"] == run["sequence_id"].iloc[0]]
    replay = tmp_path / "run.parquet"
    write_dataset(run, replay, meta)
    table = tmp_path / "table.npz"
    assert cli.main(["twin", "--make-table", "--curves", str(CURVES), "--table", str(table),
                     "--thetas", "35:90:5"]) == 0
    twin_out = tmp_path / "twin"
    assert cli.main(["twin", "--theta", "60", "--model", str(out), "--table", str(table),
                     "--replay", str(replay), "--out", str(twin_out), "--no-progress"]) == 0
    logs = list(twin_out.glob("*.parquet"))
    assert logs
    log = pd.read_parquet(logs[0])
    assert len(log) == len(run) and np.isfinite(log["model_x_mm"]).all()
