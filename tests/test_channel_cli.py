"""spatwin predict (and fit) on generic channel recordings: warm start, scores, clear errors."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pytest

from esn import ARX
from esn.io import save_model
from studies.cli import main


def _plant(n=120, seed=0, y0=5.0):
    """A first-order linear rig with two inputs that starts away from rest (y(0) = y0)."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(0, 7, (n, 2))
    y = np.empty((n, 1))
    y[0] = y0
    for k in range(1, n):
        y[k] = 0.9 * y[k - 1] + 0.05 * u[k, 0] - 0.02 * u[k, 1] + 0.1
    return pd.DataFrame({"time_s": np.arange(n) / 12, "u1": u[:, 0], "u2": u[:, 1],
                         "x_cm": y[:, 0]})


@pytest.fixture
def rig(tmp_path):
    frames = [_plant(seed=s) for s in range(3)]
    for k, f in enumerate(frames):
        f.to_csv(tmp_path / f"trial{k}.csv", index=False)
    model = ARX(na=1, nb=1).fit([f[["u1", "u2"]].to_numpy() for f in frames],
                                [f[["x_cm"]].to_numpy() for f in frames])
    save_model(model, tmp_path / "m.npz",
               info={"inputs": ["u1", "u2"], "outputs": ["x_cm"], "time": "time_s"})
    return tmp_path


def test_predict_after_a_warm_up_follows_a_rig_that_starts_away_from_rest(rig, capsys):
    out = rig / "pred.csv"
    assert main(["predict", "--model", str(rig / "m.npz"), "--data", str(rig / "trial*.csv"),
                 "--warmup", "1", "--out", str(out)]) == 0
    table = pd.read_csv(out)
    assert set(table["trial"]) == {"trial0", "trial1", "trial2"}
    free = table[~table["warmup"]]
    np.testing.assert_allclose(free["x_cm_pred"], free["x_cm"], atol=1e-8)
    assert "free-run RMSE after a 1-sample warm-up" in capsys.readouterr().out


def test_without_warm_up_the_same_model_starts_visibly_off(rig):
    out = rig / "cold.csv"
    assert main(["predict", "--model", str(rig / "m.npz"), "--data", str(rig / "trial0.csv"),
                 "--warmup", "0", "--out", str(out)]) == 0
    table = pd.read_csv(out)
    assert abs(table["x_cm_pred"][0] - table["x_cm"][0]) > 1.0  # y(0) = 5 cm, the model 0


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--inputs", "u1"], r"1 input channels, the model was fitted on 2"),
        (["--warmup", "500"], r"not more than the --warmup of 500"),
        (["--out", "p.txt"], r"p.txt"),
        (["--outputs", "z_cm"], r"no output column 'z_cm'"),
    ],
)
def test_predict_refuses_in_one_line(rig, capsys, extra, match, monkeypatch):
    monkeypatch.chdir(rig)
    argv = ["predict", "--model", "m.npz", "--data", "trial0.csv", "--out", "p.csv", *extra]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("spatwin predict: error:")
    assert re.search(match, err[0])
    assert not (rig / "p.csv").exists()


def test_fit_picks_the_linear_anchor_for_a_linear_rig_and_predict_reads_its_channels(rig, capsys):
    out = rig / "fit.npz"
    assert main(["fit", "--data", str(rig / "trial*.csv"), "--inputs", "u1,u2",
                 "--outputs", "x_cm", "--time", "time_s", "--warmup", "2", "--folds", "3",
                 "--trials", "1", "--budget", "30", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "arx **winner**" in text and "| esn |" in text
    assert main(["predict", "--model", str(out), "--data", str(rig / "trial1.csv"),
                 "--warmup", "2", "--out", str(rig / "p.parquet")]) == 0
    free = pd.read_parquet(rig / "p.parquet").query("~warmup")
    np.testing.assert_allclose(free["x_cm_pred"], free["x_cm"], atol=1e-6)


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--families", "arx,gru"], r"--families: unknown gru"),
        (["--folds", "5"], r"3 trial\(s\) for 5 CV folds"),
        (["--outputs", "u1"], r"given as both input and output"),
        (["--where", "split=train"], r"no column 'split' to select rows by"),
    ],
)
def test_fit_refuses_in_one_line_before_searching(rig, capsys, extra, match, monkeypatch):
    monkeypatch.chdir(rig)
    argv = ["fit", "--data", "trial*.csv", "--inputs", "u1,u2", "--outputs", "x_cm",
            "--out", "f.npz", *extra]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(match, err[0]), err
    assert not (rig / "f.npz").exists()
