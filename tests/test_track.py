"""The trajectory inverse: receding-horizon inversion through a forward model, inverse ESN."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from studies.cli import main
from twin.inverse import InverseInputError
from twin.track import InverseESN, limit_pressures, receding_horizon, tracking_rmse_mm


class Lag:
    """A known plant: tip z = -40 mm/MPa * p (theta-dependent y), first-order lag 0.5/step."""

    def initial_state(self):
        return np.zeros(3)

    def step(self, s, u):
        p, theta_rad = u
        goal = np.array([140.0, -8.0 * math.cos(theta_rad) * p, -40.0 * p])
        y = 0.5 * s + 0.5 * goal
        return y, y

    def run(self, pressures, theta_deg):
        s, out = self.initial_state(), []
        for p in pressures:
            s, y = self.step(s, [p, math.radians(theta_deg)])
            out.append(y)
        return np.array(out)


def _pressures(n=30, seed=0):
    k = np.arange(n)
    return 0.35 + 0.15 * np.sin(2 * np.pi * k / 17.0 + np.random.default_rng(seed).uniform(0, 6))


@pytest.mark.parametrize("horizon", [1, 3])
def test_model_based_inversion_recovers_the_commands_of_a_reachable_path(horizon):
    plant, p_true = Lag(), _pressures()
    target = plant.run(p_true, 60.0)
    out = receding_horizon(plant, 60.0, target, horizon=horizon)
    np.testing.assert_allclose(out.pressures_mpa, p_true, atol=1e-4)
    assert tracking_rmse_mm(plant.run(out.pressures_mpa, 60.0), target) < 1e-3


def test_inversion_stays_in_the_valve_range_and_the_slew_limit():
    plant = Lag()
    target = plant.run(np.r_[np.full(10, 0.2), np.full(10, 0.58)], 90.0)
    target[15:] += [0.0, 0.0, -30.0]  # unreachable: deeper than 0.6 MPa bends
    out = receding_horizon(plant, 90.0, target, slew_mpa=0.05, horizon=2)
    assert out.pressures_mpa.min() >= 0.1 - 1e-12 and out.pressures_mpa.max() <= 0.6 + 1e-12
    assert np.max(np.abs(np.diff(out.pressures_mpa))) <= 0.05 + 1e-9
    assert out.pressures_mpa[-1] == pytest.approx(0.6)  # pushes to the limit, no further


def test_a_horizon_anticipates_a_slew_limited_step():
    """With a rate limit, planning ahead starts the climb earlier and tracks better."""
    plant = Lag()
    target = plant.run(np.r_[np.full(8, 0.2), np.full(8, 0.5)], 60.0)
    one = receding_horizon(plant, 60.0, target, slew_mpa=0.04, horizon=1)
    four = receding_horizon(plant, 60.0, target, slew_mpa=0.04, horizon=4)
    assert four.pressures_mpa[7] > one.pressures_mpa[7] + 0.01
    assert (tracking_rmse_mm(plant.run(four.pressures_mpa, 60.0), target)
            < tracking_rmse_mm(plant.run(one.pressures_mpa, 60.0), target))


def test_mirror_angles_get_the_same_commands():
    plant = Lag()
    target = plant.run(_pressures(seed=3), 50.0)
    a = receding_horizon(plant, 50.0, target)
    b = receding_horizon(plant, 130.0, target * [1.0, -1.0, 1.0])
    np.testing.assert_allclose(b.pressures_mpa, a.pressures_mpa, atol=1e-6)


def test_limit_pressures_clips_range_then_slew():
    out = limit_pressures([0.0, 0.5, 0.9, 0.2], slew_mpa=0.15)
    np.testing.assert_allclose(out, [0.1, 0.25, 0.4, 0.25])


def test_inverse_esn_learns_the_inverse_of_a_known_plant():
    plant = Lag()
    rng = np.random.default_rng(0)
    seqs = [rng.choice(np.arange(0.1, 0.601, 0.05), 25) for _ in range(24)]
    thetas = [35.0, 60.0, 120.0, 145.0] * 6
    tips = [plant.run(p, t) for p, t in zip(seqs, thetas, strict=True)]
    inverse = InverseESN(n_reservoir=100, ridge=1e-6).fit(tips, thetas, seqs)
    p_test = _pressures(seed=5)
    p_hat = inverse.predict(plant.run(p_test, 60.0), 60.0)
    assert np.sqrt(np.mean((p_hat - p_test) ** 2)) < 0.02  # MPa, against a 0.3 MPa swing
    assert p_hat.min() >= 0.1 and p_hat.max() <= 0.6


@pytest.mark.parametrize("call, match", [
    (lambda: receding_horizon(Lag(), 60.0, np.zeros((4, 2))), r"shape \(T, 3\)"),
    (lambda: receding_horizon(Lag(), 60.0, np.full((4, 3), np.nan)), "non-finite"),
    (lambda: receding_horizon(Lag(), 20.0, np.zeros((4, 3))), "theta must be"),
    (lambda: receding_horizon(Lag(), 60.0, np.zeros((4, 3)), slew_mpa=-1.0), "slew"),
    (lambda: receding_horizon(Lag(), 60.0, np.zeros((4, 3)), horizon=0), "horizon"),
    (lambda: InverseESN().predict(np.zeros((4, 3)), 60.0), "not fitted"),
])
def test_bad_input_is_refused(call, match):
    with pytest.raises(InverseInputError, match=match):
        call()


@pytest.fixture(scope="module")
def forward_model(tmp_path_factory):
    """A small forward ESN fitted on the shipped bench data's train split, saved."""
    from esn import ESN, save_model
    from studies.schema import read_dataset
    from studies.shipped import bench_dataset_path

    df, _ = read_dataset(bench_dataset_path())
    groups = [g for _, g in df[df["split"] == "train"].groupby("sequence_id")]
    X = [np.column_stack([g["pressure_mpa"], np.radians(g["theta_deg"])]) for g in groups]
    Y = [g[["x_mm", "y_mm", "z_mm"]].to_numpy() for g in groups]
    model = ESN(n_reservoir=100, ridge=0.1, readout="1_u_x", seed=1).fit(X, Y)
    path = tmp_path_factory.mktemp("model") / "fwd.npz"
    save_model(model, path)
    return model, path


def test_track_cli_writes_commands_and_scores_them_through_the_bench(forward_model, tmp_path,
                                                                      capsys):
    from studies.commands.track import bench_tip_mm

    model, path = forward_model
    holds = np.full(20, 3.0)
    tip = bench_tip_mm(60.0, _pressures(20), holds)
    csv = tmp_path / "path.csv"
    pd.DataFrame({"time_s": np.cumsum(holds) - 3.0, "x_mm": tip[:, 0], "y_mm": tip[:, 1],
                  "z_mm": tip[:, 2]}).to_csv(csv, index=False)
    out = tmp_path / "cmd.csv"
    assert main(["track", "--theta", "60", "--target", str(csv), "--model", str(path),
                 "--horizon", "1", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    cmd = pd.read_csv(out)
    assert {"time_s", "hold_s", "pressure_mpa", "bench_x_mm", "model_z_mm"} <= set(cmd.columns)
    assert cmd["pressure_mpa"].between(0.1, 0.6).all()
    bench = bench_tip_mm(60.0, cmd["pressure_mpa"].to_numpy(), cmd["hold_s"].to_numpy())
    rmse = tracking_rmse_mm(bench, tip)
    assert f"{rmse:.3f} mm" in text
    assert rmse < 2.0  # a printed angle, a small model: tracks to about a millimetre


@pytest.mark.parametrize("frame, match", [
    ({"time_s": [0, 1], "x_mm": [140, 140], "y_mm": [0, 0]}, "missing column"),
    ({"time_s": [0, 1], "x_mm": [140, 140], "y_mm": [0, 0], "z_mm": [0, "x"]}, "z_mm"),
    ({"time_s": [1, 0], "x_mm": [140, 140], "y_mm": [0, 0], "z_mm": [0, -1]}, "increase"),
])
def test_track_cli_refuses_a_bad_path_in_one_line(frame, match, tmp_path, capsys):
    csv = tmp_path / "bad.csv"
    pd.DataFrame(frame).to_csv(csv, index=False)
    assert main(["track", "--theta", "60", "--target", str(csv), "--method", "inverse-esn"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("spatwin track: error:") and match in err[0]


def test_module_walkthrough_runs():
    import doctest

    import twin.track

    assert doctest.testmod(twin.track).failed == 0
