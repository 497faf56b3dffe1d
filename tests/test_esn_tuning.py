"""Hyperparameter tuning: improves on the starting hyperparameters, resumes from storage."""

from __future__ import annotations

import numpy as np
import optuna
import pytest

from esn import ESN, PerAxisESN, SearchSpace, rmse, tune

SMALL = SearchSpace(n_reservoir=(10, 60), sparsity=(0.5, 0.9))


def data(n_seq: int, seed: int):
    """Sequences of pressure-like steps; two outputs: a slow and a fast nonlinear lag."""
    rng = np.random.default_rng(seed)
    X, Y = [], []
    for _ in range(n_seq):
        u = np.repeat(rng.uniform(0.1, 0.6, (6, 1)), rng.integers(3, 6), axis=0)
        slow, fast, ys = 0.0, 0.0, []
        for p in u[:, 0]:
            slow = 0.9 * slow + 0.1 * p**2 * 10
            fast = 0.5 * fast + 0.5 * np.sqrt(p)
            ys.append((slow, fast))
        X.append(u)
        Y.append(np.array(ys))
    return X, Y


def test_tuning_improves_on_start_hyperparameters():
    X, Y = data(15, seed=0)
    start = ESN(n_reservoir=10, ridge=10.0)  # deliberately poor
    res = tune(X, Y, start=start, space=SMALL, n_trials_per_round=6, max_rounds=2, n_folds=3,
               storage=None, progress=False, seed=1)
    assert isinstance(res.model, PerAxisESN) and len(res.best_params) == 2
    for best, first in zip(res.best_value, res.start_value, strict=True):
        assert best < 0.8 * first
    assert all(1 <= len(h) <= 2 for h in res.history)
    # the tuned model also generalises better than the start on unseen sequences
    Xt, Yt = data(8, seed=1)
    tuned_err = rmse(Yt, res.model.predict(Xt))
    start_err = rmse(Yt, PerAxisESN([start, start]).fit(X, Y).predict(Xt))
    assert np.all(tuned_err < start_err)


def test_tuning_resumes_from_sqlite(tmp_path):
    X, Y = data(6, seed=0)
    storage = f"sqlite:///{tmp_path / 'study.sqlite3'}"
    kw = dict(start=ESN(n_reservoir=10), space=SMALL, n_trials_per_round=2, max_rounds=1,
              n_folds=2, storage=storage, study_name="t", progress=False)
    first = tune(X, [y[:, :1] for y in Y], **kw)
    again = tune(X, [y[:, :1] for y in Y], **kw)  # same storage and name: resumes
    assert first.history[0][-1]["n_trials"] == 3  # the start trial + 2
    assert again.history[0][-1]["n_trials"] == 5  # the start trial is found, not re-run
    assert again.start_value == first.start_value
    assert again.best_value[0] <= first.best_value[0]
    assert optuna.get_all_study_names(storage) == ["t-axis0"]


def test_joint_study_in_memory():
    X, Y = data(8, seed=2)
    res = tune(X, Y, start=ESN(n_reservoir=10), space=SMALL, per_axis=False,
               n_trials_per_round=3, max_rounds=1, n_folds=2, storage=None, progress=False,
               metric="nrmse")
    assert isinstance(res.model, ESN) and res.model.n_outputs_ == 2
    assert res.best_value[0] <= res.start_value[0]
    assert set(res.best_params[0]) == set(SMALL.ranges())


def test_search_space_fixed_parameter_and_errors():
    space = SearchSpace(feedback_scaling=None)
    assert "feedback_scaling" not in space.ranges() and len(space.ranges()) == 6
    with pytest.raises(ValueError, match="sampler must be 'tpe' or 'gp'"):
        tune(*data(4, 0), sampler="random", storage=None, max_rounds=1, n_folds=2)
    with pytest.raises(ValueError, match=r"SearchSpace.ridge must be \(low, high\)"):
        SearchSpace(ridge=(1.0, 0.1)).ranges()


def test_gaussian_process_sampler():
    X, Y = data(8, seed=3)
    res = tune(X, Y, start=ESN(n_reservoir=10), space=SMALL, per_axis=False, sampler="gp",
               n_trials_per_round=4, max_rounds=1, n_folds=2, storage=None, progress=False)
    assert res.best_value[0] <= res.start_value[0]


def test_cli_tune_saves_a_model(tmp_path, capsys):
    import pandas as pd

    from esn import load_model
    from studies.cli import main
    from studies.schema import write_dataset

    X, Y = data(8, seed=4)
    rows = []
    for sid, (x, y) in enumerate(zip(X, Y, strict=True)):
        for step, (p, pos) in enumerate(zip(x[:, 0], y, strict=True)):
            rows.append(dict(source="bench", design_id="d", theta_deg=60.0, sequence_id=sid,
                             step=step, time_s=float(step), pressure_mpa=p, x_mm=pos[0],
                             y_mm=pos[1], z_mm=pos[0] - pos[1],
                             split="train" if sid < 6 else "test"))
    path = write_dataset(pd.DataFrame(rows), tmp_path / "d.parquet")
    out = tmp_path / "tuned.npz"
    code = main(["tune", "--data", str(path), "--storage", "memory", "--trials", "2",
                 "--rounds", "1", "--folds", "2", "--size-range", "10", "40", "--out", str(out),
                 "--no-progress"])
    assert code == 0
    text = capsys.readouterr().out
    assert "6 sequences" in text and "esn-axis2: CV rmse" in text
    u = np.column_stack([X[6], np.full(len(X[6]), np.deg2rad(60.0))])  # [pressure, theta]
    assert load_model(out).predict(u)[0].shape == (len(X[6]), 3)
