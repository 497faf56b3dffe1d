"""Model selection by the free-run RMSE after a warm-up (esn.select, esn.gram_cv)."""

import numpy as np
import pytest
from scipy.signal import lfilter

from esn import ARX, ESN, cross_validate, kfold_sequences
from esn.gram_cv import gram_cv_rmse
from esn.select import SelectionSpace, select_model

K = 5
SMALL = SelectionSpace(n_reservoir=(20, 60), feedback=False)


def _nonlinear(n_seq: int = 6, T: int = 150, seed: int = 0):
    rng = np.random.default_rng(seed)
    X = [rng.uniform(0.0, 1.0, (T, 2)) for _ in range(n_seq)]
    Y = [np.column_stack([np.sin(3 * lfilter([0.2], [1, -0.8], x[:, 0])) * x[:, 1],
                          np.tanh(2 * lfilter([0.1], [1, -0.9], x[:, 1]))]) for x in X]
    return X, Y


def test_normal_equations_give_the_fitted_readout_and_its_cv():
    X, Y = _nonlinear()
    folds = kfold_sequences(len(X), 3, seed=1)
    groups = np.empty(len(X), int)
    for f, (_, val) in enumerate(folds):
        groups[val] = f
    model = ESN(n_reservoir=30, leak_rate=0.5, readout="1_u_x", bias=True, washout=K, seed=2)
    *_, (steps, eqs) = model.normal_equations(X, Y, groups, checkpoints=(50,))
    assert steps == 150
    zz, yz = sum(e[0] for e in eqs), sum(e[1] for e in eqs)
    fitted = ESN(**{**model.get_params(), "ridge": 1e-3}).fit(X, Y)
    np.testing.assert_allclose(np.linalg.solve(zz + 1e-3 * np.eye(len(zz)), yz.T).T,
                               fitted.readout_, rtol=1e-7, atol=1e-9)
    # the CV from the equations is the CV from predictions (warm-up K = washout, no feedback)
    for ridge in (1e-6, 1e-1):
        cv = cross_validate(ESN(**{**model.get_params(), "ridge": ridge}), X, Y, n_folds=3,
                            seed=1, warmup=K)
        assert gram_cv_rmse(eqs, [ridge])[0] == pytest.approx(cv.mean(), rel=1e-6)


def test_partial_equations_are_the_equations_of_the_first_steps():
    X, Y = _nonlinear(n_seq=3)
    model = ESN(n_reservoir=20, washout=K, seed=0)
    steps, eqs = next(iter(model.normal_equations(X, Y, [0, 1, 1], checkpoints=(60,))))
    assert 60 <= steps < 150
    partial = [np.copy(a) for a in eqs[1][:3]]
    *_, (_, short) = model.normal_equations([x[:steps] for x in X], [y[:steps] for y in Y],
                                            [0, 1, 1])
    for got, expected in zip(partial, short[1][:3], strict=True):
        np.testing.assert_allclose(got, expected)


def test_arx_wins_on_a_linear_system_and_is_refitted():
    rng = np.random.default_rng(3)
    X = [rng.uniform(size=(120, 1)) for _ in range(6)]
    Y = [lfilter([0.3, 0.1], [1.0, -0.7], x, axis=0) + 2.0 for x in X]
    res = select_model(X, Y, warmup=K, n_folds=3, n_trials=3, budget_s=None, storage=None,
                       space=SMALL)
    assert res.winner == "arx"
    assert res.families["arx"].cv_rmse < 1e-9
    assert isinstance(res.model, ARX) and res.model.na >= 1
    assert set(res.families) == {"arx", "esn"} and res.families["esn"].n_trials == 3


def test_esn_wins_on_a_nonlinear_system_with_its_cv_score(tmp_path):
    X, Y = _nonlinear()
    res = select_model(X, Y, warmup=K, n_folds=3, n_trials=6, budget_s=None, storage=None,
                       space=SMALL)
    assert res.winner == "esn"
    assert res.families["esn"].cv_rmse < 0.85 * res.families["arx"].cv_rmse
    pred = res.model.predict(X[:1], warmup=[Y[0][:K]])[0]
    assert pred.shape == Y[0].shape
    # the winner's parameters reproduce its CV score through cross_validate, up to the
    # standardisation (the selector's from all sequences, Standardized's per fold)
    from esn.scaled import Standardized

    cv = cross_validate(Standardized(ESN(**res.families["esn"].params)), X, Y, n_folds=3,
                        seed=0, warmup=K)
    assert cv.mean() == pytest.approx(res.families["esn"].cv_rmse, rel=0.05)
    # the winner (an ESN inside Standardized) is saved and loaded like any model
    from esn import load_model, save_model

    save_model(res.model, tmp_path / "winner.npz")
    back = load_model(tmp_path / "winner.npz")
    np.testing.assert_array_equal(back.predict(X[:1], warmup=[Y[0][:K]])[0], pred)


@pytest.mark.slow
def test_two_workers_share_one_sqlite_study(tmp_path):
    X, Y = _nonlinear()
    storage = f"sqlite:///{tmp_path / 'select.db'}"
    res = select_model(X, Y, warmup=K, n_folds=3, n_trials=8, budget_s=120, n_workers=2,
                       storage=storage, study_name="two", space=SMALL, families=("esn",))
    import optuna

    study = optuna.load_study(study_name="two", storage=storage)
    assert len(study.trials) >= 8 and res.families["esn"].n_trials >= 8
    assert res.winner == "esn"


def test_bad_arguments_are_refused():
    X, Y = _nonlinear(n_seq=4)
    with pytest.raises(ValueError, match="families must be among"):
        select_model(X, Y, families=("gru",), storage=None)
    with pytest.raises(ValueError, match="n_workers > 1 needs a storage"):
        select_model(X, Y, n_workers=2, storage=None)
    with pytest.raises(ValueError, match="give budget_s or n_trials"):
        select_model(X, Y, budget_s=None, storage=None)


@pytest.mark.slow
def test_two_workers_share_one_postgresql_study():
    """The multi-machine storage: 2 worker processes against a local PostgreSQL server."""
    import optuna
    from _postgres import ensure_installed, local_server

    bin_dir = ensure_installed()
    if bin_dir is None:
        pytest.skip("no PostgreSQL server (Debian's postgresql) and not root to install it")
    X, Y = _nonlinear()
    with local_server(bin_dir) as url:
        res = select_model(X, Y, warmup=K, n_folds=3, n_trials=8, budget_s=120, n_workers=2,
                           storage=url, study_name="pg", space=SMALL)
        study = optuna.load_study(study_name="pg", storage=url)
        assert len(study.trials) >= 8
        assert res.families["esn"].cv_rmse == pytest.approx(study.best_value)


def test_a_budget_too_small_for_one_trial_is_one_clear_error():
    """It was optuna's bare ``ValueError: Record does not exist.`` (seen under load)."""
    from esn.errors import ESNError

    X, Y = _nonlinear(n_seq=4, T=60)
    with pytest.raises(ESNError, match=r"no ESN trial finished within the budget of 1e-09 s"):
        select_model(X, Y, warmup=K, n_folds=2, budget_s=1e-9, storage=None, space=SMALL)
