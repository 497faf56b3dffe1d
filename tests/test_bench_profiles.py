"""Bench profiles: the default regenerates the shipped dataset bit for bit; the hard profile's
effects (per-print variation, Mullins softening, rate-dependent settling, camera bias) each do
what they claim, reproducibly, and its shipped dataset is what the command makes."""

from __future__ import annotations

import dataclasses
import shlex

import numpy as np
import pandas as pd
import pytest

from studies.bench import (
    bench_dataset,
    bench_settings,
    bench_truth,
    camera_frame,
    mullins_factor,
    print_variation,
    settle_taus,
)
from studies.bench_params import BENCH_PROFILES, BenchEffects, BenchParams, bench_profile
from studies.schema import read_dataset
from studies.shipped import bench_curves, bench_dataset_path, read_curves_table

HARD = BENCH_PROFILES["hard"]
TRUTH = ["x_true_mm", "y_true_mm", "z_true_mm"]
POS = ["x_mm", "y_mm", "z_mm"]


@pytest.fixture(scope="module")
def interp():
    path = bench_dataset_path()
    return bench_curves(read_dataset(path)[1], path)


def _options(command: str) -> dict:
    """The parsed options of a ``spatwin bench`` command line, without ``--out``."""
    from studies.cli import build_parser

    args = vars(build_parser().parse_args(shlex.split(command)[1:]))
    return {k: v for k, v in args.items() if k not in ("out", "_run", "curves_out")}


def _regenerate(tmp_path, name: str, *extra: str) -> tuple[pd.DataFrame, dict]:
    from studies.cli import main

    out = tmp_path / name
    assert main(["bench", "--out", str(out), "--cache-dir", str(tmp_path / "cache"),
                 "--no-progress", *extra]) == 0
    return read_dataset(out)


def _assert_same_dataset(made, shipped) -> None:
    (df, meta), (ref, ref_meta) = made, shipped
    pd.testing.assert_frame_equal(df, ref, check_exact=True)
    assert set(meta) == set(ref_meta)
    assert {k: v for k, v in meta.items() if k != "regenerate"} == \
        {k: v for k, v in ref_meta.items() if k != "regenerate"}
    assert _options(meta["regenerate"]) == _options(ref_meta["regenerate"])


def test_default_profile_regenerates_the_shipped_bench_bit_for_bit(tmp_path):
    # a fresh cache: the nominal curves come from the shipped table (no FEA solve)
    made = _regenerate(tmp_path, "bench.parquet")
    _assert_same_dataset(made, read_dataset(bench_dataset_path()))
    assert "bench_profile" not in made[1]  # the default's metadata is as it always was


def test_shipped_hard_dataset_is_what_the_command_makes_and_says_so(tmp_path):
    made = _regenerate(tmp_path, "bench_hard.parquet", "--bench-profile", "hard",
                       "--curves-out", str(tmp_path / "bench_curves.parquet"))
    shipped = read_dataset(bench_dataset_path("hard"))
    _assert_same_dataset(made, shipped)
    df, meta = shipped
    assert (df["source"] == "bench").all() and meta["synthetic"] is True
    assert meta["bench_profile"] == "hard" and "synthetic" in meta["description"]
    assert bench_settings(meta) == (BenchParams(), HARD, 0)
    assert meta["curves_file"] == "bench_curves.parquet"
    assert "--bench-profile hard" in meta["regenerate"]


def test_hard_profile_keeps_the_programme_and_its_truth_columns_are_the_truth(interp):
    df, meta = read_dataset(bench_dataset_path("hard"))
    ref, _ = read_dataset(bench_dataset_path())
    cols = ["theta_deg", "sequence_id", "step", "time_s", "hold_s", "pressure_mpa", "split"]
    pd.testing.assert_frame_equal(df[cols], ref[cols])
    params, effects, seed = bench_settings(meta)
    for sid in (0, 5):
        seq = df[df["sequence_id"] == sid]
        truth = bench_truth(interp, seq["theta_deg"].iloc[0], seq["pressure_mpa"], seq["hold_s"],
                            params, profile="hard", seed=seed)
        np.testing.assert_array_equal(truth, seq[TRUTH].to_numpy())
    # the recordings are the truth seen through the biased camera, plus noise and outliers
    clean = df[~df["outlier"]]
    error = clean[POS].to_numpy() - camera_frame(clean[TRUTH].to_numpy(), effects)
    assert np.abs(error.mean(axis=0)).max() < 0.05
    assert error.std(axis=0) == pytest.approx([params.noise_mm] * 3, rel=0.1)


def test_print_variation_is_reproducible_per_angle_and_differs_between_angles():
    a = print_variation(60.0, 0, HARD)
    assert a[0] == print_variation(60.0, 0, HARD)[0]
    np.testing.assert_array_equal(a[1], print_variation(60.0, 0, HARD)[1])
    draws = [print_variation(t, 0, HARD) for t in np.arange(35.0, 146.0, 5.0)]
    factors = np.array([d[0] for d in draws])
    offsets = np.array([d[1] for d in draws])
    assert len(set(factors)) == len(factors)
    assert np.log(factors).std() == pytest.approx(HARD.print_stiffness_sd, rel=0.5)
    assert offsets.std() == pytest.approx(HARD.print_offset_mm, rel=0.5)
    assert print_variation(60.0, 1, HARD)[0] != a[0]  # another seed, another print
    assert print_variation(60.0, 0, BenchEffects()) == (1.0, pytest.approx(np.zeros(3)))


def _only(**kwargs) -> BenchEffects:
    return BenchEffects(**kwargs)


def test_per_print_stiffness_divides_the_displacement_and_the_offset_shifts_the_tip(interp):
    effects = _only(print_stiffness_sd=0.1, print_offset_mm=0.5)
    params = dataclasses.replace(BenchParams(), hysteresis_mpa=0.0, creep_fraction=0.0)
    p, hold = np.array([0.3, 0.6]), np.array([60.0, 60.0])
    rest = interp.tip_at(75.0, [0.0])[0]
    base = bench_truth(interp, 75.0, p, hold, params) - rest
    hard = bench_truth(interp, 75.0, p, hold, params, profile=effects, seed=3) - rest
    stiffness, offset = print_variation(75.0, 3, effects)
    np.testing.assert_allclose(hard, base / stiffness + offset, atol=1e-12)


def test_mullins_first_loading_is_virgin_and_softens_with_cycles_to_the_stabilised():
    effects = _only(mullins_ratio=1.2, mullins_cycles=2.0)
    cycling = np.tile([0.6, 0.2], 15)
    factor = mullins_factor(cycling, effects, p_ref_mpa=0.6)
    assert factor[0] == pytest.approx(1.2)  # first loading: virgin
    assert np.all(np.diff(factor[::2]) <= 0)  # softer at every peak
    assert factor[-1] == pytest.approx(1.0, abs=1e-3)  # stabilised
    # a sequence that never went above 0.3 MPa keeps half the virgin stiffening
    low = mullins_factor(np.tile([0.3, 0.1], 15), effects, p_ref_mpa=0.6)
    assert low[-1] == pytest.approx(1.1, abs=1e-3)
    assert np.all(mullins_factor(cycling, BenchEffects(), 0.6) == 1.0)


def test_mullins_makes_the_first_settled_steps_travel_less(interp):
    params = dataclasses.replace(BenchParams(), hysteresis_mpa=0.0, creep_fraction=0.0)
    p, hold = np.tile([0.6, 0.2], 10), np.full(20, 30.0)
    rest = interp.tip_at(90.0, [0.0])[0]
    base = np.linalg.norm(bench_truth(interp, 90.0, p, hold, params) - rest, axis=1)
    soft = np.linalg.norm(bench_truth(interp, 90.0, p, hold, params,
                                      profile=_only(mullins_ratio=1.2)) - rest, axis=1)
    assert soft[0] == pytest.approx(base[0] / 1.2, rel=1e-6)
    assert soft[-2] == pytest.approx(base[-2], rel=1e-3)


def test_fast_pressure_changes_settle_slower():
    params, effects = BenchParams(), _only(settle_rate_gain=1.0)
    taus = settle_taus([0.2, 0.6, 0.5], [4.0, 1.0, 2.0], params, effects)
    rates = np.array([0.2 / 4.0, 0.4 / 4.0, 0.1 / 1.0])
    np.testing.assert_allclose(taus, params.settle_tau_s * (1 + rates / 0.1))
    np.testing.assert_allclose(settle_taus([0.2, 0.6], [1.0, 1.0], params, BenchEffects()),
                               params.settle_tau_s)


def test_rate_dependent_settling_leaves_a_fast_step_further_from_its_target(interp):
    params = dataclasses.replace(BenchParams(), hysteresis_mpa=0.0, creep_fraction=0.0)
    p, hold = np.array([0.6]), np.array([1.0])
    settled = bench_truth(interp, 90.0, p, np.array([1e6]), params)
    rest = interp.tip_at(90.0, [0.0])[0]
    slow = bench_truth(interp, 90.0, p, hold, params, profile=_only(settle_rate_gain=2.0))
    plain = bench_truth(interp, 90.0, p, hold, params)
    tau = settle_taus(p, hold, params, _only(settle_rate_gain=2.0))[0]
    np.testing.assert_allclose(slow - rest, (settled - rest) * (1 - np.exp(-1.0 / tau)),
                               rtol=1e-9)
    assert np.linalg.norm(slow - settled) > np.linalg.norm(plain - settled)


def test_camera_bias_is_a_similarity_transform():
    effects = _only(camera_scale=1.01, camera_rotvec_deg=(0.0, 0.0, 90.0),
                    camera_offset_mm=(1.0, 2.0, 3.0))
    out = camera_frame([[1.0, 0.0, 0.0], [0.0, 0.0, 2.0]], effects)
    np.testing.assert_allclose(out, [[1.0, 3.01, 3.0], [1.0, 2.0, 5.02]], atol=1e-12)
    np.testing.assert_allclose(camera_frame([[5.0, 6.0, 7.0]], BenchEffects()), [[5, 6, 7]])


def test_default_profile_truth_is_the_old_truth_everywhere(interp):
    rng = np.random.default_rng(0)
    p, hold = rng.uniform(0.1, 0.6, 12), rng.uniform(1, 8, 12)
    for theta in (35.0, 72.5, 145.0):
        np.testing.assert_array_equal(
            bench_truth(interp, theta, p, hold, BenchParams(), profile="default", seed=7),
            bench_truth(interp, theta, p, hold, BenchParams()))


def test_hard_truth_at_an_unseen_angle_is_its_own_print(interp):
    seq = pd.DataFrame({"pressure_mpa": [0.3, 0.6, 0.2], "hold_s": [3.0, 4.0, 2.0]})
    a = bench_truth(interp, 95.0, seq["pressure_mpa"], seq["hold_s"], BenchParams(),
                    profile="hard", seed=0)
    b = bench_truth(interp, 95.0, seq["pressure_mpa"], seq["hold_s"], BenchParams(),
                    profile="hard", seed=0)
    np.testing.assert_array_equal(a, b)
    default = bench_truth(interp, 95.0, seq["pressure_mpa"], seq["hold_s"], BenchParams())
    assert np.abs(a - default).max() > 0.05


def test_profiles_refuse_unknown_names_and_bad_values():
    with pytest.raises(ValueError, match="bench profile must be one of default, hard"):
        bench_profile("harder")
    with pytest.raises(ValueError, match="mullins_ratio must be >= 1"):
        BenchEffects(mullins_ratio=0.9)
    with pytest.raises(ValueError, match="camera_offset_mm must hold 3 numbers"):
        BenchEffects(camera_offset_mm=(1.0, 2.0))
    assert BenchEffects.from_dict(HARD.to_dict()) == HARD
    assert bench_profile(None) == BenchEffects()


def test_bench_dataset_labels_the_hard_profile(interp):
    from studies.sequences import generate_sequences

    seqs = generate_sequences(4, 40, seed=1)
    df, meta = bench_dataset(interp, seqs, seed=2, profile="hard")
    assert meta["synthetic"] is True and meta["bench_profile"] == "hard"
    assert meta["bench_effects"] == HARD.to_dict()
    ref, _ = bench_dataset(interp, seqs, seed=2)
    assert not set(df["design_id"]) & set(ref["design_id"])  # another actuator


def test_cli_refuses_a_plot_of_the_hard_profile(tmp_path, capsys):
    from studies.cli import main

    code = main(["bench", "--out", str(tmp_path / "h.parquet"), "--bench-profile", "hard",
                 "--plot", "--no-progress", "--cache-dir", str(tmp_path / "c")])
    assert code == 2
    assert "--plot draws the default profile's truth" in capsys.readouterr().err


def test_shipped_curves_table_reads(interp):
    from studies.shipped import shipped_curves_path

    curves = read_curves_table(shipped_curves_path())
    assert sorted(curves) == interp.thetas.tolist()
