"""The calibrated dynamic FEA response: its online form against its batch form, its dynamics
against the virtual bench's own implementation, recovery of known constants by the fit, and
(slow) what it closes on the shipped hard bench at unseen angles."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from fea import ResponseCurve
from fea.surface import AngleInterpolatedCurves
from studies.bench import bench_truth
from studies.bench_params import BenchEffects, BenchParams
from studies.calibration import CalibrationError
from studies.dynamic_prior import (
    DynamicParams,
    DynamicResponse,
    fit_dynamic,
    holds_of,
    recording_holds,
)
from twin.errors import TwinError

PRINTED = (35.0, 60.0, 120.0, 145.0)
NODES = np.linspace(0.0, 0.6, 13)
#: Dynamics like the hard bench's (its hysteresis, settling, creep, rate gain, Mullins).
HARD = DynamicParams(scale=1.15, exponent=1.2, hysteresis_mpa=0.04, settle_tau_s=0.8,
                     creep_fraction=0.05, creep_tau_s=30.0, rate_gain=1.0, mullins_ratio=1.15,
                     mullins_cycles=2.0)


def _surface(quadratic: bool = True) -> AngleInterpolatedCurves:
    """Toy FEA curves at 35..145 deg: x shortens with p^2, y mirrors about 90 deg, z bends
    (linear in p if not ``quadratic``)."""
    curves = {}
    for t in np.arange(35.0, 146.0, 5.0):
        c = np.cos(np.deg2rad(t))
        bend = 30.0 * NODES * (1.0 + (NODES if quadratic else 0.0)) * (1.2 - 0.5 * c * c)
        tip = np.column_stack([140.0 - (4.0 * NODES**2 if quadratic else 0.0 * NODES),
                               8.0 * c * NODES, -bend])
        curves[float(t)] = ResponseCurve(float(t), NODES, tip, np.zeros(len(NODES)))
    return AngleInterpolatedCurves(curves)


def _sequence(seed: int, n: int = 30) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    p = np.round(rng.uniform(0.1, 0.6, n), 2)
    holds = rng.uniform(1.0, 10.0, n)
    return p, holds


def test_online_steps_equal_the_batch_form():
    """step() from start() reproduces tip_sequence() to round-off, at a printed and an
    unseen angle, with every effect on."""
    r = DynamicResponse(_surface(), HARD)
    p, holds = _sequence(1)
    times = np.concatenate([[0.0], np.cumsum(holds[:-1])])
    for theta in (60.0, 77.5):
        batch = r.tip_sequence(theta, p, times, hold_s=holds)
        state, online = r.start(theta), []
        for pk, hk in zip(p, holds, strict=True):
            state, tip = r.step(state, pk, hk)
            online.append(tip)
        np.testing.assert_allclose(np.array(online), batch, rtol=0, atol=1e-10)
    assert state.cycles > 0 and state.peak_mpa == p.max()


def test_step_leaves_its_state_alone_and_the_position_within_a_hold_is_a_shorter_step():
    r = DynamicResponse(_surface(), HARD)
    state, _ = r.step(r.start(90.0), 0.5, 3.0)
    before = state.stages_mm.copy()
    _, mid = r.step(state, 0.2, 0.5)
    _, end = r.step(state, 0.2, 20.0)
    np.testing.assert_array_equal(state.stages_mm, before)
    rest = r.tip_sequence(90.0, [0.0], [0.0], hold_s=[1.0])[0]
    assert abs(end[2] - rest[2]) < abs(mid[2] - rest[2])  # unloading: still bent at 0.5 s


def test_dynamics_are_the_bench_s_on_a_linear_fea_curve():
    """Where the FEA is linear in pressure, reading it at p / (scale f) is dividing the
    displacement by scale f, the bench's form: the response equals the bench's truth
    (hard-profile dynamics, no print variation or camera) to round-off."""
    surface = _surface(quadratic=False)
    params = BenchParams(stiffness_ratio=1.15, nonlinearity=1.2, hysteresis_mpa=0.04,
                         settle_tau_s=0.8, creep_fraction=0.05, creep_tau_s=30.0)
    effects = BenchEffects(mullins_ratio=1.15, mullins_cycles=2.0, settle_rate_gain=1.0)
    r = DynamicResponse(surface, HARD)
    for seed in range(3):
        p, holds = _sequence(seed)
        truth = bench_truth(surface, 80.0, p, holds, params, profile=effects)
        np.testing.assert_allclose(r.tip_sequence(80.0, p, None, hold_s=holds), truth,
                                   rtol=0, atol=1e-10)


def test_mirror_angles_give_mirror_tips():
    """theta and 180 - theta: x and z equal, y opposite (the toy curves are mirrored)."""
    r = DynamicResponse(_surface(), HARD)
    p, holds = _sequence(3)
    a, b = (r.tip_sequence(t, p, None, hold_s=holds) for t in (70.0, 110.0))
    np.testing.assert_allclose(a[:, [0, 2]], b[:, [0, 2]], atol=1e-9)
    np.testing.assert_allclose(a[:, 1], -b[:, 1], atol=1e-9)


def test_tip_sequences_of_unequal_lengths_equal_one_at_a_time():
    r = DynamicResponse(_surface(), HARD)
    seqs = [_sequence(s, n) for s, n in ((0, 5), (1, 17), (2, 11))]
    times = [np.concatenate([[0.0], np.cumsum(h[:-1])]) for _, h in seqs]
    many = r.tip_sequences([40.0, 95.0, 40.0], [p for p, _ in seqs], times)
    for tips, (p, _), t, theta in zip(many, seqs, times, (40.0, 95.0, 40.0), strict=True):
        np.testing.assert_allclose(tips, r.tip_sequence(theta, p, t), rtol=0, atol=1e-12)


def test_static_surface_is_the_calibrated_fea_read_at_p_over_scale():
    surface = _surface()
    r = DynamicResponse(surface, DynamicParams(scale=1.3))
    p = np.array([0.1, 0.35, 0.6])
    np.testing.assert_allclose(r.tip_at(70.0, p), surface.tip_at(70.0, p / 1.3), atol=1e-12)


def test_a_response_keeps_its_record_and_its_fingerprint_follows_its_constants():
    surface = _surface()
    r = DynamicResponse(surface, HARD, (0.1, 0.2, 0.3))
    back = DynamicResponse.from_record(surface, r.record())
    assert back.params == r.params and back.fingerprint == r.fingerprint
    np.testing.assert_array_equal(back.recording_offset_mm, [0.1, 0.2, 0.3])
    other = DynamicResponse(surface, dataclasses.replace(HARD, settle_tau_s=0.9))
    assert other.fingerprint != r.fingerprint  # the hybrid's prior cache keys on it
    with pytest.raises(TwinError, match="not a dynamic response record"):
        DynamicResponse.from_record(surface, {"kind": "dynamic"})


def test_holds_default_to_the_time_to_the_next_command():
    np.testing.assert_allclose(holds_of([0.0, 2.0, 3.0, 7.0]), [2.0, 1.0, 4.0, 2.0])
    assert holds_of([5.0]).tolist() == [np.inf]
    rec = pd.DataFrame({"sequence_id": [1, 1, 1], "step": [2, 0, 1], "time_s": [3.0, 0.0, 2.0],
                        "theta_deg": 60.0, "pressure_mpa": 0.3, "x_mm": 0.0, "y_mm": 0.0,
                        "z_mm": 0.0})
    assert recording_holds(rec)["hold_s"].tolist()[:2] == [2.0, 1.0]
    assert np.isnan(recording_holds(rec)["hold_s"].iloc[-1])


def test_bad_input_is_refused_with_what_and_where():
    with pytest.raises(TwinError, match="creep_fraction = 1.0"):
        DynamicParams(creep_fraction=1.0)
    r = DynamicResponse(_surface(), HARD)
    with pytest.raises(TwinError, match="sequence 0: pressure_mpa and the step times"):
        r.tip_sequence(60.0, [0.1, 0.2], [0.0, 1.0, 2.0])
    with pytest.raises(CalibrationError, match="missing column"):
        recording_holds(pd.DataFrame({"theta_deg": [60.0]}))


def _recordings(response: DynamicResponse, offsets, n_seq: int = 12) -> pd.DataFrame:
    frames = []
    for i in range(n_seq):
        theta = PRINTED[i % len(PRINTED)]
        p, holds = _sequence(100 + i, 16)
        times = np.concatenate([[0.0], np.cumsum(holds[:-1])])
        tip = response.tip_sequence(theta, p, times, hold_s=holds) + offsets[i % len(PRINTED)]
        frames.append(pd.DataFrame({"sequence_id": i, "step": np.arange(len(p)),
                                    "time_s": times, "hold_s": holds, "theta_deg": theta,
                                    "pressure_mpa": p, "x_mm": tip[:, 0], "y_mm": tip[:, 1],
                                    "z_mm": tip[:, 2]}))
    return pd.concat(frames, ignore_index=True)


def test_fit_recovers_known_constants_and_offsets_from_four_angles():
    """Noise-free recordings of a known response (printed angles, per-angle offsets): the
    fit finds its constants, the offsets and so the response at an unseen angle."""
    surface = _surface()
    truth = DynamicResponse(surface, dataclasses.replace(HARD, creep_tau_s=20.0))
    offsets = np.array([[0.3, -0.1, 0.2], [0.5, 0.0, -0.1], [0.2, 0.1, 0.0], [0.4, 0.2, 0.3]])
    cal = fit_dynamic(_recordings(truth, offsets), surface)
    got, want = cal.response.params, truth.params
    for name in ("scale", "exponent", "hysteresis_mpa", "settle_tau_s", "creep_fraction",
                 "rate_gain", "mullins_ratio"):
        assert getattr(got, name) == pytest.approx(getattr(want, name), rel=2e-2), name
    np.testing.assert_allclose(cal.response.recording_offset_mm, offsets.mean(axis=0),
                               atol=1e-2)
    assert cal.residual_mm["3d"] < 1e-2 < cal.static_residual_mm["3d"]
    p, holds = _sequence(7)
    np.testing.assert_allclose(cal.response.tip_sequence(100.0, p, None, hold_s=holds),
                               truth.tip_sequence(100.0, p, None, hold_s=holds), atol=2e-2)


@pytest.mark.slow
def test_on_the_hard_bench_it_closes_70_percent_of_the_nominal_gap_in_3d():
    """Issue 17's figure (a) on the shipped hard bench (SYNTHETIC; its recordings are made
    with these forms): fitted on the train split at the printed angles, scored against the
    truth at five unseen angles."""
    from studies.bench import bench_settings
    from studies.calibration import position_rmse
    from studies.schema import read_dataset
    from studies.shipped import bench_curves, bench_dataset_path

    path = bench_dataset_path("hard")
    df, meta = read_dataset(path)
    interp = bench_curves(meta, path)
    cal = fit_dynamic(df[df["split"] == "train"], interp)
    params, effects, seed = bench_settings(meta)
    err, nominal = [], []
    for theta in (50.0, 75.0, 90.0, 105.0, 130.0):
        for _, g in df[df["split"] == "test"].sort_values("step").groupby("sequence_id"):
            truth = bench_truth(interp, theta, g["pressure_mpa"], g["hold_s"], params,
                                profile=effects, seed=seed)
            err.append(cal.response.tip_sequence(theta, g["pressure_mpa"], g["time_s"],
                                                 hold_s=g["hold_s"]) - truth)
            nominal.append(interp.tip_at(theta, g["pressure_mpa"]) - truth)
    closes = 1 - position_rmse(np.vstack(err))["3d"] / position_rmse(np.vstack(nominal))["3d"]
    assert closes >= 0.70


def test_the_walkthroughs_run():
    import doctest

    import studies.dynamic_prior
    import twin.dynamic

    for module in (twin.dynamic, studies.dynamic_prior):
        assert doctest.testmod(module).failed == 0, module.__name__
