"""Replay and the ``spatwin twin`` command on a small synthetic table, model and run."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from esn import ESN, save_model
from studies.cli import main
from studies.schema import write_dataset
from studies.sequences import generate_sequences
from twin import ResponseTableSimulator, Twin
from twin.replay import LOG_COLUMNS, replay

THETA = np.arange(35.0, 91.0, 5.0)
P = np.linspace(0.0, 0.6, 13)


def smooth_tip(p: np.ndarray, theta_deg: np.ndarray) -> np.ndarray:
    r = np.radians(theta_deg)
    return np.stack([100.0 - 12.0 * p**2 * np.sin(r) ** 2, 25.0 * p * np.cos(r),
                     -40.0 * p * np.sin(r) - 15.0 * p**2], axis=-1)


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    root = tmp_path_factory.mktemp("twin")
    pp, tt = np.meshgrid(P, THETA)
    table = ResponseTableSimulator(THETA, P, smooth_tip(pp, tt))
    table.save(root / "table.npz")
    seqs = generate_sequences(6, 90, seed=1)
    run = seqs.assign(source="bench", design_id="synthetic", theta_deg=60.0)
    tip = table.tip_mm(run["pressure_mpa"].to_numpy(), 60.0)
    tip[40, 2] += 5.0  # one tracking outlier: clipped, not a fault
    run[["x_mm", "y_mm", "z_mm"]] = tip
    write_dataset(run, root / "run.parquet")
    X = [np.c_[g["pressure_mpa"], np.full(len(g), math.radians(60.0))]
         for _, g in run.groupby("sequence_id")]
    Y = [table.tip_mm(x[:, 0], 60.0) for x in X]
    model = ESN(n_reservoir=40, sparsity=0.9, ridge=1e-4, seed=2).fit(X, Y)
    save_model(model, root / "m.npz")
    return root, table, run, model


def test_replay_log_columns_and_numbers(setup) -> None:
    _, table, run, model = setup
    twin = Twin(model, table, 60.0)
    log = replay(twin, run.sample(frac=1.0, random_state=0), progress=False)  # any row order
    assert list(log.columns) == list(LOG_COLUMNS) and len(log) == len(run)
    ordered = run.sort_values(["sequence_id", "step"]).reset_index(drop=True)
    np.testing.assert_array_equal(log["pressure_mpa"], ordered["pressure_mpa"])
    first = ordered[ordered["sequence_id"] == ordered["sequence_id"].iloc[0]]
    pred = model.predict(np.c_[first["pressure_mpa"], np.full(len(first), math.radians(60))])
    np.testing.assert_allclose(log.loc[: len(first) - 1, ["model_x_mm", "model_y_mm",
                                                           "model_z_mm"]], pred[0], atol=1e-10)
    res = log[["model_x_mm", "model_y_mm", "model_z_mm"]].to_numpy() - log[
        ["meas_x_mm", "meas_y_mm", "meas_z_mm"]].to_numpy()
    np.testing.assert_allclose(res, log[["res_meas_x_mm", "res_meas_y_mm", "res_meas_z_mm"]])
    assert (log["n_alarms"] == 0).all()  # one outlier is clipped, not a fault
    assert (log["twin_step"] == np.arange(len(log))).all() and (log["lag_steps"] == 0).all()


def test_cli_writes_log_and_png(setup, capsys) -> None:
    root, _, run, _ = setup
    out = root / "out"
    code = main(["twin", "--theta", "60", "--model", str(root / "m.npz"), "--replay",
                 str(root / "run.parquet"), "--table", str(root / "table.npz"), "--out",
                 str(out), "--no-progress", "--adapt", "--forgetting", "0.99"])
    assert code == 0
    log = pd.read_parquet(out / "twin-log.parquet")
    assert len(log) == len(run) and (out / "twin.png").stat().st_size > 10_000
    text = capsys.readouterr().out
    assert f"replayed {len(run)} steps" in text and "alarms:" in text
    models = {}
    for dtype in ("float64", "float32"):  # no adaptation: the same model in two precisions
        assert main(["twin", "--theta", "60", "--model", str(root / "m.npz"), "--replay",
                     str(root / "run.parquet"), "--table", str(root / "table.npz"), "--out",
                     str(root / dtype), "--no-progress", "--dtype", dtype]) == 0
        models[dtype] = pd.read_parquet(root / dtype / "twin-log.parquet")[
            ["model_x_mm", "model_y_mm", "model_z_mm"]].to_numpy()
    assert not np.array_equal(models["float32"], models["float64"])
    np.testing.assert_allclose(models["float32"], models["float64"],
                               atol=1e-4 * np.abs(models["float64"]).max())


@pytest.mark.parametrize(
    ("change", "message"),
    [({"--model": "missing.npz"}, "spatwin study generalisation"),
     ({"--replay": "missing.parquet"}, "spatwin bench --out"),
     ({"--table": "missing.npz"}, "spatwin twin --make-table"),
     ({"--theta": "45"}, r"has no rows at that angle; it has \[60.0\] deg")],
)
def test_cli_says_what_to_run_when_inputs_are_missing(setup, capsys, change, message) -> None:
    root, *_ = setup
    args = {"--theta": "60", "--model": str(root / "m.npz"),
            "--replay": str(root / "run.parquet"), "--table": str(root / "table.npz")}
    args |= {k: str(root / v) if k != "--theta" else v for k, v in change.items()}
    argv = ["twin", "--no-progress", "--out", str(root / "o2")]
    for k, v in args.items():
        argv += [k, v]
    assert main(argv) == 2
    import re

    assert re.search(message, capsys.readouterr().err)


def test_cli_makes_the_table_from_a_curves_table(tmp_path, capsys) -> None:
    from studies.shipped import write_curves_table

    class Curve:
        def __init__(self, theta: float) -> None:
            self.pressures_mpa = P
            self.tip_mm = smooth_tip(P, np.full(P.size, theta))
            self.cavity_volume_mm3 = np.zeros(P.size)

    write_curves_table({t: Curve(t) for t in (35.0, 60.0, 90.0)}, tmp_path / "curves.parquet")
    out = tmp_path / "table.npz"
    assert main(["twin", "--make-table", "--curves", str(tmp_path / "curves.parquet"),
                 "--table", str(out), "--no-progress"]) == 0
    table = ResponseTableSimulator.load(out)
    assert table.theta_range_deg == (35.0, 145.0)
    np.testing.assert_allclose(table.tip_mm(P, 60.0), smooth_tip(P, np.full(P.size, 60.0)),
                               atol=1e-12)
    assert "5 angles" in capsys.readouterr().out


def test_the_plot_of_a_synthetic_run_says_synthetic(setup, monkeypatch, capsys) -> None:
    """A bench (synthetic) run is titled and labelled synthetic; a real one is not."""
    from studies.commands import twin as twin_command

    root, _, run, _ = setup
    seen, plot_log = {}, twin_command.plot_log

    def spy(log, path, title, measured="measurement"):
        seen.update(title=title, measured=measured)
        return plot_log(log, path, title, measured)

    monkeypatch.setattr(twin_command, "plot_log", spy)
    for meta, synthetic in (({"source": "bench", "synthetic": True}, True),
                            ({"source": "experiment", "synthetic": False}, False)):
        path = root / f"run-{synthetic}.parquet"
        write_dataset(run.assign(source=meta["source"]), path, meta)
        assert main(["twin", "--theta", "60", "--model", str(root / "m.npz"), "--replay",
                     str(path), "--table", str(root / "table.npz"), "--out",
                     str(root / f"label-{synthetic}"), "--no-progress"]) == 0
        assert ("SYNTHETIC" in seen["title"]) == synthetic
        assert seen["measured"] == ("synthetic measurement" if synthetic else "measurement")
