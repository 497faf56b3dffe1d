"""esn.Ensemble: seeds and resamples of its members, the conformal interval's coverage on a
known system, the known-noise correction, the new-group interval's gap term, and saving."""

from __future__ import annotations

import numpy as np
import pytest

from esn import ARX, ESN, Ensemble, PerAxisESN, load_ensemble, save_ensemble
from esn.ensemble import reseeded
from esn.estimator import ParamsMixin

NOISE = 0.2


def _system(n_seq: int, seed: int, T: int = 60):
    """y(n) = 0.7 y(n-1) + 0.5 u(n) + noise: sequences, their noise-free and noisy outputs."""
    rng = np.random.default_rng(seed)
    X, Y, truth = [], [], []
    for _ in range(n_seq):
        u = rng.uniform(0.0, 1.0, (T, 1))
        y = np.zeros((T, 1))
        for n in range(T):
            y[n] = 0.7 * (y[n - 1] if n else 0.0) + 0.5 * u[n]
        X.append(u)
        truth.append(y)
        Y.append(y + rng.normal(0.0, NOISE, y.shape))
    return X, Y, truth


def _inside(lo, hi, Y) -> float:
    inside = [(a <= y) & (y <= b) for a, b, y in zip(lo, hi, Y, strict=True)]
    return float(np.mean(np.concatenate(inside)))


def test_the_interval_holds_about_90_percent_of_new_measurements():
    X, Y, _ = _system(20, seed=0)
    Xn, Yn, _ = _system(40, seed=1)
    ens = Ensemble(ARX(na=1, nb=1), members=5, seed=3).fit(X, Y)
    _, lo, hi = ens.predict_interval(Xn)
    assert 0.85 < _inside(lo, hi, Yn) < 0.95
    assert ens.calibration_["folds"] == "k-fold" and ens.calibration_["n_steps"] == 20 * 60
    assert ens.calibration_["schemes"]["k-fold"]["n_folds"] == 5


def test_with_the_known_noise_the_interval_is_for_the_noise_free_output():
    """Noise 0.2 against a model error of about 0.11: an interval for a new measurement is
    too wide for the truth; one with the noise taken out holds about 90 % of it. One ensemble
    seed is one draw of folds and resamples (0.83-0.91 at seeds 3-8; a factor on the quantile
    gave 0.91-0.995), so the mean over four is what is checked."""
    X, Y, _ = _system(20, seed=0)
    Xn, _, truth = _system(40, seed=1)
    plain = Ensemble(ARX(na=1, nb=1), members=5, seed=3).fit(X, Y)
    _, lo, hi = plain.predict_interval(Xn)
    assert _inside(lo, hi, truth) > 0.97  # a measurement's interval is too wide for truth
    covered = []
    for seed in (3, 4, 5, 6):
        clean = Ensemble(ARX(na=1, nb=1), members=5, noise_sd=NOISE, seed=seed).fit(X, Y)
        if seed == 3:
            assert np.all(clean.scale_ < plain.scale_)
        _, lo, hi = clean.predict_interval(Xn)
        covered.append(_inside(lo, hi, truth))
    assert 0.85 < np.mean(covered) < 0.95


def test_the_mean_is_the_members_mean_and_members_differ_by_seed():
    rng = np.random.default_rng(0)
    X = [rng.uniform(0, 1, (40, 2)) for _ in range(6)]
    Y = [np.cumsum(x, axis=0)[:, :1] * 0.1 for x in X]
    ens = Ensemble(ESN(n_reservoir=30, seed=5), members=3, bootstrap=False, seed=0).fit(X, Y)
    seeds = [m.seed for m in ens.members_]
    assert seeds[0] == 5 and len(set(seeds)) == 3
    preds = np.stack([np.concatenate(m.predict(X)) for m in ens.members_])
    np.testing.assert_allclose(np.concatenate(ens.predict(X)), preds.mean(axis=0))
    single = ESN(n_reservoir=30, seed=5).fit(X, Y)  # member 0 without bootstrap: the model
    np.testing.assert_array_equal(ens.members_[0].predict(X)[0], single.predict(X)[0])


def test_reseeded_reaches_the_axes_of_a_per_axis_model():
    model = PerAxisESN([ESN(n_reservoir=10, seed=1), ESN(n_reservoir=10, seed=2)])
    same = reseeded(model, 0)
    assert [e.seed for e in same.estimators] == [1, 2]
    other = reseeded(model, 4)
    assert all(a.seed != b.seed for a, b in zip(other.estimators, model.estimators, strict=True))
    assert reseeded(model, 4).estimators[0].seed == other.estimators[0].seed  # reproducible


def test_same_seed_same_interval_and_bootstrap_draws_within_groups():
    X, Y, _ = _system(12, seed=0)
    groups = [i % 3 for i in range(12)]
    a = Ensemble(ARX(na=1, nb=1), members=4, seed=7).fit(X, Y, groups=groups)
    b = Ensemble(ARX(na=1, nb=1), members=4, seed=7).fit(X, Y, groups=groups)
    for u, v in zip(a.predict_interval(X[:2]), b.predict_interval(X[:2]), strict=True):
        np.testing.assert_array_equal(u[0], v[0])
    by_group = Ensemble(ARX(na=1, nb=1), members=4, calibration="groups", seed=7)
    assert by_group.fit(X, Y, groups=groups).calibration_["n_folds"] == 3


class _NearestGroup(ParamsMixin):
    """Toy model: the mean output of the trained group whose label (input column 0) is
    nearest. Exact on a trained group, off by a new group's own offset on a new one."""

    def __init__(self, *, seed: int = 0) -> None:
        self.seed = seed

    def fit(self, X_list, Y_list):
        labels = np.array([x[0, 0] for x in X_list])
        self.labels_ = np.unique(labels)
        self.means_ = np.array([np.concatenate([y for y, lab in zip(Y_list, labels, strict=True)
                                                if lab == u]).mean(axis=0)
                                for u in self.labels_])
        return self

    def predict(self, X_list, warmup=None):
        return [np.repeat(self.means_[[np.argmin(np.abs(self.labels_ - x[0, 0]))]], len(x),
                          axis=0) for x in X_list]


def _groups(labels, rng, n_seq: int = 4, T: int = 20):
    """Per group label an offset ~ N(0, 1) (a print's own offset): inputs (the label), noisy
    outputs (noise 0.2), the noise-free ones and one group label per sequence."""
    X, Y, truth, groups = [], [], [], []
    for label in labels:
        offset = rng.normal(0.0, 1.0)
        for _ in range(n_seq):
            X.append(np.full((T, 1), label))
            truth.append(np.full((T, 1), offset))
            Y.append(truth[-1] + rng.normal(0.0, 0.2, (T, 1)))
            groups.append(label)
    return X, Y, truth, groups


def test_interior_groups_calibrate_the_interval_for_new_groups_that_kfold_never_sees():
    rng = np.random.default_rng(0)
    X, Y, _, groups = _groups(np.arange(15.0), rng)
    Xn, _, truth, _ = _groups(np.arange(14.0) + 0.5, rng)  # 14 new groups between them
    coverage = {}
    for calibration in ("k-fold", "k-fold+interior"):
        ens = Ensemble(_NearestGroup(), members=4, calibration=calibration, noise_sd=0.2,
                       seed=0).fit(X, Y, groups=groups)
        _, lo, hi = ens.predict_interval(Xn)
        coverage[calibration] = _inside(lo, hi, truth)
    assert coverage["k-fold"] < 0.2  # new sequences of trained groups: the noise alone
    assert coverage["k-fold+interior"] > 0.85
    schemes = ens.calibration_["schemes"]
    assert schemes["interior"]["held_out_groups"] == list(np.arange(1.0, 14.0))
    assert ens.calibration_["n_folds"] == 5 + 13
    np.testing.assert_array_equal(ens.scale_, np.maximum(schemes["k-fold"]["scale"],
                                                         schemes["interior"]["scale"]))


@pytest.mark.parametrize("kwargs, match", [
    ({"members": 0}, "members must be an integer >= 1"),
    ({"level": 1.0}, r"level must be in \(0, 1\)"),
    ({"calibration": "angles"}, "calibration must be one of k-fold, groups, interior"),
    ({"calibration": "k-fold+k-fold"}, "or several joined by"),
    ({"noise_sd": -0.1}, "noise_sd must be >= 0"),
])
def test_bad_settings_are_refused_with_their_name(kwargs, match):
    X, Y, _ = _system(6, seed=0)
    with pytest.raises(ValueError, match=match):
        Ensemble(ARX(na=1, nb=1), **kwargs).fit(X, Y)


def test_group_calibration_needs_two_groups_and_one_label_per_sequence():
    X, Y, _ = _system(6, seed=0)
    with pytest.raises(ValueError, match="at least 2 labels"):
        Ensemble(ARX(na=1, nb=1), calibration="groups").fit(X, Y)
    with pytest.raises(ValueError, match="at least 3 labels"):
        Ensemble(ARX(na=1, nb=1), calibration="interior").fit(X, Y, groups=[0, 0, 0, 1, 1, 1])
    with pytest.raises(ValueError, match="numeric group labels"):
        Ensemble(ARX(na=1, nb=1), calibration="interior").fit(X, Y, groups=list("aabbcc"))
    with pytest.raises(ValueError, match="one label per sequence"):
        Ensemble(ARX(na=1, nb=1)).fit(X, Y, groups=[0, 1])


def _new_group_ensemble():
    """A new-group ensemble of an ARX on groups 0, 2, ..., 14 (input: the label; offsets drawn
    per group, so a held-out interior group errs by more than its neighbours' noise; a
    group_sd of 0.2 against their 1 leaves the interpolation term the rest)."""
    rng = np.random.default_rng(3)
    X, Y, _, groups = _groups(np.arange(0.0, 15.0, 2.0), rng)
    ens = Ensemble(ARX(na=1, nb=1), members=3, calibration="new-group", noise_sd=0.2,
                   group_sd=0.2, seed=0).fit(X, Y, groups=groups)
    return ens, X


def test_a_new_group_interval_grows_with_the_gap_and_needs_the_groups():
    ens, X = _new_group_ensemble()
    assert ens.group_labels_ == list(np.arange(0.0, 15.0, 2.0))
    assert ens.interpolation_scale_[0] > 0
    assert ens.calibration_["new_group"]["group_labels"] == ens.group_labels_
    labels = [4.0, 4.5, 5.0]  # trained, a quarter into the gap, its middle (G = 0, 0.75, 1)
    new = [np.full((5, 1), g) for g in labels]
    with pytest.raises(ValueError, match="pass groups, one label per sequence"):
        ens.predict_interval(new)
    mean, lo, hi = ens.predict_interval(new, groups=labels)
    spread = [np.std([m.predict([x])[0] for m in ens.members_], axis=0) + ens.spread_floor_
              for x in new]
    for w, g, a, b in zip(spread, (0.0, 0.75, 1.0), lo, hi, strict=True):
        factor = np.sqrt(ens.scale_**2 + ens.interpolation_scale_**2 * g)
        np.testing.assert_allclose((b - a) / 2, np.hypot(factor * w, ens.group_half_width_))
    for a, b in zip(ens.predict(new), mean, strict=True):  # the mean needs no groups
        np.testing.assert_array_equal(a, b)


def test_a_saved_new_group_ensemble_keeps_its_gap_term(tmp_path):
    ens, _ = _new_group_ensemble()
    back = load_ensemble(save_ensemble(ens, tmp_path / "ens"))
    new, groups = [np.full((5, 1), 5.0)], [5.0]
    np.testing.assert_array_equal(back.predict_interval(new, groups=groups)[2][0],
                                  ens.predict_interval(new, groups=groups)[2][0])
    meta_path = tmp_path / "ens" / "ensemble.json"
    import json

    meta = json.loads(meta_path.read_text())
    for key in ("interpolation_scale", "group_labels"):  # a file from before the gap term
        del meta[key]
    meta_path.write_text(json.dumps(meta))
    old = load_ensemble(tmp_path / "ens")
    assert old.group_labels_ is None and not np.any(old.interpolation_scale_)
    old.predict_interval(new)  # no groups needed: its interval as calibrated then


def test_saved_and_loaded_ensemble_predicts_the_same(tmp_path):
    rng = np.random.default_rng(0)
    X = [rng.uniform(0, 1, (30, 2)) for _ in range(6)]
    Y = [np.cumsum(x, axis=0) * 0.1 for x in X]
    ens = Ensemble(ESN(n_reservoir=20, seed=1), members=2, n_folds=3, seed=0).fit(X, Y)
    back = load_ensemble(save_ensemble(ens, tmp_path / "ens"))
    for u, v in zip(ens.predict_interval(X), back.predict_interval(X), strict=True):
        np.testing.assert_array_equal(u[1], v[1])
    assert back.calibration_ == ens.calibration_


@pytest.mark.slow  # imports torch and trains 2 x 4 small networks
def test_an_lstm_ensemble_takes_the_step_times():
    from esn.lstm import LSTMRegressor

    X, Y, _ = _system(8, seed=0, T=20)
    T = [np.arange(20.0) for _ in X]
    net = LSTMRegressor(protocol="A-free", hidden_sizes=(4,), lookback=2, epochs=2,
                        batch_size=16, seed=0)
    ens = Ensemble(net, members=2, n_folds=3, seed=0).fit(X, Y, times=T)
    mean, lo, hi = ens.predict_interval(X[:2], times=T[:2])
    assert all(np.all(a <= m) and np.all(m <= b) for a, m, b in zip(lo, mean, hi, strict=True))
    assert len({m.seed for m in ens.members_}) == 2
