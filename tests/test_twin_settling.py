"""The hold-aware hybrid (twin.settling): its lag and hysteresis against the bench's physics,
its online runner against its batch prediction, and the twin running it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from esn import ESN
from studies.bench import BenchParams, bench_truth, play_hysteresis
from studies.bench_faults import bench_responder, bench_run, shipped_bench
from twin import PredictiveSpread, Twin
from twin.errors import TwinError
from twin.faults import Fault, inject
from twin.replay import replay
from twin.settling import Relaxation, SettlingHybrid, play_operators
from twin.simulator import Simulator, SimulatorReading

THETA = 90.0


def test_the_lag_is_the_benchs_two_stage_settling() -> None:
    """A static target followed through the two stages equals the bench's own settling and
    creep (studies.bench, hysteresis off) at the end of every hold, to round-off."""
    _, interp = shipped_bench()
    params = BenchParams(hysteresis_mpa=0.0, nonlinearity=1.0, stiffness_ratio=1.0)
    p = np.array([0.3, 0.5, 0.2, 0.2, 0.6])
    hold = np.array([1.0, 0.4, 12.0, 3.0, 2.0])
    truth = bench_truth(interp, THETA, p, hold, params)
    rest = interp.tip_at(THETA, [0.0])[0]
    lag = Relaxation(params.settle_tau_s, params.creep_tau_s, params.creep_fraction)
    lagged = lag.filter(interp.tip_at(THETA, p), hold, rest)
    np.testing.assert_allclose(lagged, truth, atol=1e-9)


def test_a_long_hold_reaches_the_static_target() -> None:
    lag = Relaxation(settle_tau_s=0.5, creep_tau_s=5.0, creep_fraction=0.2)
    out = lag.filter(np.full((1, 3), 2.0), np.array([500.0]), np.zeros(3))
    np.testing.assert_allclose(out, 2.0, rtol=1e-12)
    with pytest.raises(TwinError, match="creep fraction"):
        Relaxation(creep_fraction=1.0)


def test_the_mean_of_the_play_operators_is_the_benchs_hysteresis() -> None:
    """Prandtl-Ishlinskii: the bench's effective pressure is the mean of its play operators."""
    params = BenchParams()
    p = np.random.default_rng(0).uniform(0.1, 0.6, 40)
    radii = params.hysteresis_mpa * np.arange(1, params.n_play + 1) / params.n_play
    np.testing.assert_allclose(play_operators(p, radii).mean(axis=1),
                               play_hysteresis(p, params), atol=1e-12)
    np.testing.assert_array_equal(play_operators(p, [0.0])[:, 0], p)


@pytest.fixture(scope="module")
def fitted():
    """The model fitted on the shipped bench's training split (4 printed angles, small ESN)."""
    data, interp = shipped_bench()
    X, Y = [], []
    for _, g in data[data["split"] == "train"].groupby(["theta_deg", "sequence_id"]):
        X.append(np.column_stack([g["pressure_mpa"], np.radians(g["theta_deg"]), g["hold_s"]]))
        Y.append(g[["x_mm", "y_mm", "z_mm"]].to_numpy())
    learner = ESN(n_reservoir=60, spectral_radius=0.95, sparsity=0.9, ridge=0.1,
                  readout="1_u_x", seed=3)
    return SettlingHybrid(learner, prior=interp).fit(X, Y), X, Y


def test_it_predicts_the_bench_to_its_camera_noise(fitted) -> None:
    """At an angle it was not fitted on, the model is within 2/3 of the camera's noise (0.3 mm)
    of the bench's noise-free truth; an ESN on pressure and angle alone is several times
    worse."""
    model, X, Y = fitted
    run = bench_run(THETA, seed=8)
    errors = []
    for _, g in run.groupby("sequence_id", sort=True):
        x = np.column_stack([g["pressure_mpa"], np.full(len(g), math.radians(THETA)),
                             g["hold_s"]])
        errors.append(model.predict([x])[0] - g[["x_true_mm", "y_true_mm", "z_true_mm"]])
    rmse = np.sqrt(np.mean(np.concatenate(errors) ** 2, axis=0))
    assert (rmse < 0.2).all(), rmse
    plain = ESN(n_reservoir=60, spectral_radius=0.95, sparsity=0.9, ridge=0.1,
                readout="1_u_x", seed=3).fit([x[:, :2] for x in X], Y)
    truth = [g[["x_true_mm", "y_true_mm", "z_true_mm"]].to_numpy()
             for _, g in run.groupby("sequence_id", sort=True)]
    inputs = [np.column_stack([g["pressure_mpa"], np.full(len(g), math.radians(THETA))])
              for _, g in run.groupby("sequence_id", sort=True)]
    plain_rmse = np.sqrt(np.mean(np.concatenate(
        [p - t for p, t in zip(plain.predict(inputs), truth, strict=True)]) ** 2, axis=0))
    assert plain_rmse[2] > 2 * rmse[2], (plain_rmse, rmse)


@pytest.mark.parametrize("fast", [True, False])
def test_the_online_runner_equals_the_batch_prediction(fitted, fast: bool) -> None:
    model, X, _ = fitted
    x = X[3]
    runner = model.runner(x[0, 1], fast=fast)
    online = np.array([runner.step(p, h) for p, h in x[:, [0, 2]]])
    np.testing.assert_allclose(online, model.predict([x])[0], atol=1e-3)
    single = model.astype("float32").runner(x[0, 1], fast=fast)
    np.testing.assert_allclose([single.step(p, h) for p, h in x[:, [0, 2]]], online, atol=1e-2)
    runner.reset()
    np.testing.assert_allclose(runner.step(x[0, 0], x[0, 2]), online[0], atol=1e-12)
    with pytest.raises(TwinError, match="hold"):
        runner.step(0.3, -1.0)
    with pytest.raises(TwinError, match="warm start"):
        runner.warm_start(x[:2, 0], np.zeros((2, 3)))


class _Still(Simulator):
    """A simulator that never answers (the test is about the model channel)."""

    def request(self, step: int, pressure_mpa: float, theta_deg: float) -> SimulatorReading:
        return SimulatorReading(np.full(3, np.nan), -1, -1, math.nan)

    def reset(self) -> None:
        pass


def test_the_twin_runs_it_with_each_steps_hold_and_finds_a_stiffening(fitted) -> None:
    """Replayed through the twin (the run's hold_s column as each step's hold), a 10 %
    stiffening at test step 250 (the slowest position for the ESN alone) is found within 20
    steps, with no alarm before it."""
    model, X, Y = fitted
    residuals, p, k = [], [], []
    for x, y in zip(X, Y, strict=True):
        residuals.append(model.predict([x])[0] - y)
        p.append(x[:, 0])
        k.append(np.arange(len(x)))
    spread = PredictiveSpread.from_residuals(np.concatenate(residuals), np.concatenate(p),
                                             np.concatenate(k))
    run = inject(bench_run(THETA, seed=9), Fault("stiffening", 250), bench_responder(THETA))
    twin = Twin(model, _Still(), THETA, spread=spread)
    log = replay(twin, run, progress=False)
    np.testing.assert_allclose(log["model_x_mm"].iloc[:5],
                               model.predict([np.column_stack(
                                   [run["pressure_mpa"].iloc[:5], np.full(5, math.radians(THETA)),
                                    run["hold_s"].iloc[:5]])])[0][:, 0], atol=1e-3)
    assert (log["n_alarms"].iloc[:250] == 0).all()
    onsets = log.index[log["events"].str.contains("fault:measurement")]
    assert 0 <= onsets[0] - 250 <= 20, onsets[:3]
    with pytest.raises(TwinError, match="hold_s"):
        twin.step(0.3, None)
    with pytest.raises(ValueError, match="adapt=True"):
        Twin(model, _Still(), THETA, adapt=True)


def test_a_saved_model_loads_and_predicts_the_same(fitted, tmp_path) -> None:
    model, X, _ = fitted
    loaded = SettlingHybrid.load(model.save(tmp_path / "m"))
    np.testing.assert_allclose(loaded.predict([X[0]])[0], model.predict([X[0]])[0], atol=1e-9)
    (tmp_path / "m" / "settling.json").write_text("{}")
    with pytest.raises(TwinError, match="not a saved SettlingHybrid"):
        SettlingHybrid.load(tmp_path / "m")


def test_a_live_session_takes_each_hold_from_the_recorded_clock(fitted) -> None:
    """Samples on the recorded clock (the end of each hold): the live loop's holds, the time
    since the previous sample, give the model tips of the replay of the same run."""
    from studies.bench_faults import bench_samples
    from twin.session import LIVE_COLUMNS, run_live
    from twin.stream import StreamStats

    model, _, _ = fitted
    run = bench_run(THETA, seed=10).iloc[:60]

    class Receiver:
        stats = StreamStats()

        def samples(self):
            for sample in bench_samples(run, rate_hz=100.0, clock="recorded"):
                yield sample, 0.0

    rows: list[str] = []
    run_live(Twin(model, _Still(), THETA), Receiver(), log=rows)
    first = LIVE_COLUMNS.index("model_x_mm")
    live = np.array([[float(v) for v in r.split(",")[first:first + 3]] for r in rows])
    replayed = replay(Twin(model, _Still(), THETA), run, progress=False)
    np.testing.assert_allclose(live, replayed[["model_x_mm", "model_y_mm", "model_z_mm"]],
                               atol=1e-4)
    with pytest.raises(ValueError, match="clock"):
        next(bench_samples(run, rate_hz=100.0, clock="wall"))


def test_spatwin_twin_replays_a_saved_model_with_its_holds(fitted, tmp_path, capsys) -> None:
    """``spatwin twin --model FOLDER`` runs a saved SettlingHybrid on a bench run: the CV spread
    from --train gets the holds, the replay passes them, and a clean run raises no alarm."""
    from studies import cli
    from studies.shipped import read_curves_table
    from twin import ResponseTableSimulator

    model, _, _ = fitted
    folder = model.save(tmp_path / "model")
    curves = read_curves_table("studies/data/bench_curves.parquet")
    table = ResponseTableSimulator.from_curves(list(curves.values())).save(tmp_path / "t.npz")
    run = tmp_path / "run.parquet"
    bench_run(THETA, seed=11).to_parquet(run)
    code = cli.main(["twin", "--theta", f"{THETA:g}", "--model", str(folder), "--replay",
                     str(run), "--table", str(table), "--train", "studies/data/bench.parquet",
                     "--out", str(tmp_path / "out"), "--no-progress"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "fault alarms: simulator 0, measurement 0" in out
