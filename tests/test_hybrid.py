"""twin.hybrid: an FEA prior plus a learned model, against closed-form stand-in curves; the
study's hybrid, Table 1 and ensemble entries; saving them as the model cache does."""

from __future__ import annotations

import numpy as np
import pytest
from _data_curves import ArcCurve

from esn import ARX, ESN, Ensemble
from fea import ResponseCurve
from fea.surface import AngleInterpolatedCurves
from studies.surrogate_files import load_model_file, save_model_file
from studies.surrogates import KINDS, EnsembleSpec, ModelEntry, resolve_entry, train_entry
from twin.errors import TwinError
from twin.hybrid import HybridModel

THETAS = (35.0, 60.0, 90.0, 120.0, 145.0)
PRINTED = (35.0, 60.0, 120.0, 145.0)


def _prior(thetas=THETAS) -> AngleInterpolatedCurves:
    curves = {}
    for t in thetas:
        arc = ArcCurve(t)
        p = arc.pressures_mpa
        curves[t] = ResponseCurve(t, p, arc.tip_at(p), np.zeros(len(p)))
    return AngleInterpolatedCurves(curves)


def _runs(thetas, n_per: int = 4, seed: int = 0, softer: float = 0.85, lag: float = 0.5):
    """Sequences at ``thetas``: the 'real' tip is the arc's displacement scaled by ``softer``
    and approached with a first-order lag (what a static prior lacks)."""
    prior, rng = _prior(), np.random.default_rng(seed)
    X, Y = [], []
    for t in thetas:
        for _ in range(n_per):
            p = rng.choice(np.arange(0.1, 0.61, 0.05), 30)
            rest = prior.tip_at(t, [0.0])[0]
            target = rest + softer * (prior.tip_at(t, p) - rest)
            y = np.empty_like(target)
            y[0] = rest + (1 - lag) * (target[0] - rest)
            for n in range(1, len(p)):
                y[n] = lag * y[n - 1] + (1 - lag) * target[n]
            X.append(np.column_stack([p, np.full(len(p), np.deg2rad(t))]))
            Y.append(y)
    return X, Y


def _rmse(P, Y) -> np.ndarray:
    return np.sqrt(np.mean((np.concatenate(P) - np.concatenate(Y)) ** 2, axis=0))


def test_studies_and_twin_share_one_surface():
    from studies.curves import AngleInterpolatedCurves as StudiesCurves

    assert StudiesCurves is AngleInterpolatedCurves
    assert list(_prior().curves) == list(THETAS)


def test_a_perfect_prior_leaves_nothing_to_learn():
    X, Y = _runs(PRINTED, softer=1.0, lag=0.0)
    model = HybridModel(ARX(na=1, nb=1, ridge=1e-9), prior=_prior()).fit(X, Y)
    Xu, Yu = _runs((90.0,), softer=1.0, lag=0.0)
    np.testing.assert_allclose(np.concatenate(model.predict(Xu)), np.concatenate(Yu),
                               atol=1e-6)


def test_the_prior_carries_the_angle_trend_to_an_unseen_angle():
    X, Y = _runs(PRINTED)
    Xu, Yu = _runs((90.0,), seed=1)  # 30 deg from the nearest trained angle
    learner = ESN(n_reservoir=60, spectral_radius=0.9, ridge=1e-6, readout="1_u_x", seed=0)
    pure = learner.fit(X, Y)
    hybrid = HybridModel(learner, prior=_prior(), mode="residual").fit(X, Y)
    pooled = np.linalg.norm(_rmse(hybrid.predict(Xu), Yu)) / np.linalg.norm(
        _rmse(pure.predict(Xu), Yu))
    assert pooled < 0.7  # measured 0.64


def test_a_warm_start_keeps_the_measured_rows_in_both_modes():
    X, Y = _runs(PRINTED)
    for mode in ("residual", "input"):
        m = HybridModel(ARX(na=1, nb=1), prior=_prior(), mode=mode).fit(X, Y)
        pred = m.predict(X[:2], warmup=[y[:3] for y in Y[:2]])
        np.testing.assert_allclose(pred[0][:3], Y[0][:3])


def test_saved_and_loaded_hybrid_predicts_the_same(tmp_path):
    X, Y = _runs(PRINTED)
    for mode in ("residual", "input"):
        m = HybridModel(ESN(n_reservoir=20, seed=1), prior=_prior(), mode=mode).fit(X, Y)
        back = HybridModel.load(m.save(tmp_path / mode))
        np.testing.assert_array_equal(back.predict(X[:3])[2], m.predict(X[:3])[2])


def test_bad_input_is_refused_with_what_is_wrong(tmp_path):
    X, Y = _runs(PRINTED)
    with pytest.raises(TwinError, match="mode must be one of residual, input"):
        HybridModel(ARX(), prior=_prior(), mode="both").fit(X, Y)
    with pytest.raises(TwinError, match="inputs \\[pressure_mpa, theta_rad\\]"):
        HybridModel(ARX(), prior=_prior()).fit([x[:, :1] for x in X], Y)

    class Bare:
        def tip_at(self, theta_deg, p):
            return _prior().tip_at(theta_deg, p)

    m = HybridModel(ARX(), prior=Bare()).fit(X, Y)
    with pytest.raises(TwinError, match="only a prior of fea.surface"):
        m.save(tmp_path / "bare")
    with pytest.raises(TwinError, match="not a saved hybrid model"):
        HybridModel.load(tmp_path / "nothing")


def test_an_ensemble_of_hybrids_saves_and_loads_as_the_model_cache_does(tmp_path):
    X, Y = _runs(PRINTED)
    ens = Ensemble(HybridModel(ESN(n_reservoir=20, seed=1), prior=_prior()), members=2,
                   n_folds=3, seed=0).fit(X, Y)
    name = save_model_file(ens, tmp_path, "model0")
    back = load_model_file(tmp_path / name)
    for u, v in zip(ens.predict_interval(X[:2]), back.predict_interval(X[:2]), strict=True):
        np.testing.assert_array_equal(u[0], v[0])


def test_model_entries_take_an_ensemble_and_keep_their_cache_keys_without_one():
    plain = ModelEntry("E", "esn")
    assert "ensemble" not in plain.as_dict()  # cache keys of today's entries unchanged
    e = ModelEntry("E", "esn", ensemble={"members": 3, "bootstrap": False})
    assert e.ensemble == EnsembleSpec(3, False) and e.as_dict()["ensemble"]["members"] == 3
    resolved = resolve_entry(e, {"bench_params": {"noise_mm": 0.3}})
    assert resolved.ensemble.noise_mm == 0.3
    assert resolve_entry(e, {}).ensemble.noise_mm == 0.0
    with pytest.raises(ValueError, match="ensemble members must be an integer >= 1"):
        ModelEntry("E", "esn", ensemble={"members": 0})
    with pytest.raises(ValueError, match="ensemble takes bootstrap, members, noise_mm"):
        ModelEntry("E", "esn", ensemble={"size": 3})
    with pytest.raises(ValueError, match="not available for lstm entries"):
        ModelEntry("L", "lstm", ensemble={"members": 2})
    with pytest.raises(ValueError, match="one of 'residual', 'input', 'auto'"):
        KINDS["hybrid"]["mode"].check("both")


def test_the_study_trains_a_hybrid_on_the_nominal_prior_with_an_interval():
    from studies.schema import read_dataset
    from studies.scoring import sequences_of
    from studies.shipped import bench_dataset_path

    df, meta = read_dataset(bench_dataset_path())
    train = df[(df["split"] == "train") & df["sequence_id"].isin(range(16))]
    X, Y, T, _ = sequences_of(train)
    entry = resolve_entry(ModelEntry("Hybrid", "hybrid", (("sizes", (20,)), ("n_folds", 2)),
                                     ensemble={"members": 2}), meta)
    (s,) = train_entry(entry, X, Y, T, seed=0)
    assert s.has_interval and isinstance(s.model.members_[0], HybridModel)
    assert s.info["mode"] in ("residual", "input") and s.info["interval"]["noise_mm"] == 0.3
    P, lo, hi = s.predict_interval(X, T, Y)
    assert all(np.all(a <= p) and np.all(p <= b) for a, p, b in zip(lo, P, hi, strict=True))


@pytest.mark.slow  # the x model has 2065 units: a few seconds
def test_the_study_trains_the_source_studys_table1_esn():
    from studies.schema import read_dataset
    from studies.scoring import sequences_of
    from studies.shipped import bench_dataset_path

    df, _ = read_dataset(bench_dataset_path())
    X, Y, T, _ = sequences_of(df[df["split"] == "train"])
    (s,) = train_entry(ModelEntry("ESN-table1", "esn-table1"), X, Y, T, seed=0)
    sizes = [e.n_reservoir for e in s.model.estimators_]
    assert sizes == [2065, 100, 100] and all(e.seed == 123 for e in s.model.estimators_)
    assert np.all(np.isfinite(np.concatenate(s.predict(X, T, Y))))


def test_the_calibrated_prior_is_the_scaled_nominal_curve_in_a_savable_form():
    from studies.calibration import ScaledCurve
    from studies.hybrid_prior import calibrated_prior, nominal_prior
    from studies.schema import read_dataset
    from studies.scoring import sequences_of
    from studies.shipped import bench_dataset_path

    df, _ = read_dataset(bench_dataset_path())
    X, Y, T, _ = sequences_of(df[df["split"] == "train"])
    prior, cal = calibrated_prior(X, Y, T)
    assert 1.0 < cal.scale < 1.3  # the bench's print is 1.15 x stiffer (and more progressive)
    p = np.linspace(0.0, 0.6, 13)
    for theta, curve in nominal_prior().curves.items():
        np.testing.assert_allclose(prior.tip_at(theta, p), ScaledCurve(curve, cal.scale).tip_at(p),
                                   rtol=0, atol=1e-12)


def _dynamic(offset=(0.4, -0.1, 0.2)):
    """A dynamic prior over the arc curves: stiffer, with hysteresis, settling and creep, and
    the frame offset of the recordings it was fitted to."""
    from twin.dynamic import DynamicParams, DynamicResponse

    params = DynamicParams(scale=1.1, hysteresis_mpa=0.03, settle_tau_s=1.0,
                           creep_fraction=0.05, creep_tau_s=20.0)
    return DynamicResponse(_prior(), params, offset)


def _timed_runs(prior, thetas, n_per: int = 3, seed: int = 0):
    """Inputs [p, theta_rad, hold_s] and the prior's own tips."""
    rng = np.random.default_rng(seed)
    X, Y = [], []
    for t in thetas:
        for _ in range(n_per):
            p, hold = rng.choice(np.arange(0.1, 0.61, 0.05), 25), rng.uniform(1.0, 8.0, 25)
            X.append(np.column_stack([p, np.full(len(p), np.deg2rad(t)), hold]))
            Y.append(prior.tip_sequence(t, p, None, hold_s=hold))
    return X, Y


def test_a_perfect_dynamic_prior_leaves_nothing_to_learn():
    prior = _dynamic()
    X, Y = _timed_runs(prior, PRINTED)
    model = HybridModel(ARX(na=1, nb=1, ridge=1e-9), prior=prior).fit(X, Y)
    assert model.n_inputs_ == 3
    Xu, Yu = _timed_runs(prior, (90.0,), seed=1)
    np.testing.assert_allclose(np.concatenate(model.predict(Xu)), np.concatenate(Yu),
                               atol=1e-6)
    warm = model.predict(Xu[:1], warmup=[Yu[0][:3]])[0]
    np.testing.assert_allclose(warm[:3], Yu[0][:3], atol=1e-9)


def test_a_dynamic_prior_needs_the_holds():
    prior = _dynamic()
    X, Y = _timed_runs(prior, PRINTED)
    with pytest.raises(TwinError, match="inputs \\[pressure_mpa, theta_rad, hold_s\\]"):
        HybridModel(ARX(), prior=prior).fit([x[:, :2] for x in X], Y)
    mixed = [np.vstack([X[0][:3], X[-1][:3]])]
    with pytest.raises(TwinError, match="one angle per sequence"):
        HybridModel(ARX(), prior=prior).fit(mixed, [Y[0][:6]])


def test_a_saved_dynamic_hybrid_is_format_2_and_predicts_the_same(tmp_path):
    import json

    prior = _dynamic()
    X, Y = _timed_runs(prior, PRINTED)
    m = HybridModel(ESN(n_reservoir=20, seed=1), prior=prior).fit(X, Y)
    back = HybridModel.load(m.save(tmp_path / "dyn"))
    assert json.loads((tmp_path / "dyn" / "hybrid.json").read_text())["version"] == 2
    np.testing.assert_array_equal(back.predict(X[:3])[2], m.predict(X[:3])[2])
    np.testing.assert_array_equal(back.prior.recording_offset_mm, prior.recording_offset_mm)
    static = HybridModel(ARX(), prior=_prior()).fit(*_runs(PRINTED))
    assert json.loads((static.save(tmp_path / "s") / "hybrid.json").read_text())["version"] == 1


@pytest.mark.slow  # the dynamic calibration and a CV of the residual ESN: ~10 s
def test_the_study_trains_a_hybrid_on_the_dynamic_prior():
    from studies.schema import read_dataset
    from studies.scoring import sequences_of
    from studies.shipped import bench_dataset_path

    df, _ = read_dataset(bench_dataset_path("hard"))
    X, Y, T, _ = sequences_of(df[df["split"] == "train"])
    entry = ModelEntry("Hybrid", "hybrid", (("prior", "dynamic"), ("mode", "residual"),
                                            ("sizes", (20,)), ("n_folds", 2)))
    (s,) = train_entry(entry, X, Y, T, seed=0)
    assert s.needs_holds and s.info["dynamic"]["params"]["hysteresis_mpa"] > 0.02
    offset = np.array(s.info["recording_offset_mm"])  # what the hybrid learned without
    assert offset[0] == pytest.approx(0.83, abs=0.1)  # the hard bench's camera, x
    P = s.predict(X, T, Y)
    assert np.sqrt(np.mean((np.concatenate(P) + offset - np.concatenate(Y)) ** 2)) < 0.5
