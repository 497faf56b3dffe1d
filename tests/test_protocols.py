"""Protocols (which angles train, which are scored) and the trained-model cache."""

from __future__ import annotations

import math

import numpy as np
import pytest

from studies.model_cache import TrainJob, load_entry, train_jobs
from studies.protocols import folds, nearest_distance_deg
from studies.surrogates import ModelEntry, train_entry

PRINTED = (35.0, 60.0, 120.0, 145.0)
SCORE = tuple(float(t) for t in range(35, 150, 5))


def test_leave_one_angle_out_trains_on_the_others_and_holds_one_out():
    fs = folds("leave-one-angle-out", PRINTED, SCORE)
    assert [f.heldout_theta_deg for f in fs] == list(PRINTED)
    for f in fs:
        assert f.heldout_thetas_deg == (f.heldout_theta_deg,)
        assert set(f.train_thetas_deg) == set(PRINTED) - {f.heldout_theta_deg}
    assert {nearest_distance_deg(f.heldout_theta_deg, f.train_thetas_deg) for f in fs} == {25.0}


def test_n_printed_is_every_subset_scored_where_it_was_not_trained():
    fs = folds("n-printed", PRINTED, SCORE, n=(2, 3, 4))
    assert [len(f.train_thetas_deg) for f in fs] == [2] * 6 + [3] * 4 + [4]
    assert len({f.train_thetas_deg for f in fs}) == 11
    for f in fs:
        assert not set(f.heldout_thetas_deg) & set(f.train_thetas_deg)
        assert set(f.heldout_thetas_deg) | set(f.train_thetas_deg) == set(SCORE)
        assert math.isnan(f.heldout_theta_deg)
    assert fs[-1].train_thetas_deg == PRINTED and len(fs[-1].heldout_thetas_deg) == 19


def test_the_printed_split_is_one_fold_scored_everywhere():
    (f,) = folds("printed-split", PRINTED, SCORE)
    assert f.train_thetas_deg == PRINTED and f.heldout_thetas_deg is None
    assert f.trained_label == "35,60,120,145"


@pytest.mark.parametrize(("args", "kw", "match"), [
    (("leave-one-angle-out", (35.0,), SCORE), {}, "needs recordings at >= 2 angles"),
    (("n-printed", PRINTED, SCORE), {"n": (5,)}, r"needs n in 1..4"),
    (("n-printed", PRINTED, SCORE), {}, r"needs n in 1..4"),
    (("kfold", PRINTED, SCORE), {}, "protocol must be one of"),
])
def test_impossible_protocols_are_refused(args, kw, match):
    with pytest.raises(ValueError, match=match):
        folds(*args, **kw)


def _data(seed: int = 0, n: int = 6):
    rng = np.random.default_rng(seed)
    X = [np.column_stack([rng.uniform(0.1, 0.6, 60), np.full(60, 1.0)]) for _ in range(n)]
    Y = [np.cumsum(x[:, :1] * [[1.0, 0.5, -0.3]], axis=0) * 0.1 for x in X]
    T = [np.arange(60, dtype=float) for _ in range(n)]
    return tuple(X), tuple(Y), tuple(T)


LIN = ModelEntry("Lin", "windowed-linear", (("window", 5),))
ESN_SMALL = ModelEntry("ESN", "esn", (("sizes", (30,)), ("n_folds", 2)))


def test_the_cache_key_is_the_content_of_data_entry_and_seed():
    X, Y, T = _data()
    base = TrainJob("f", LIN, 1, X, Y, T)
    assert base.key == TrainJob("other fold label", LIN, 1, *_data()).key
    Y2 = (Y[0] + 1e-12,) + Y[1:]
    changed = [TrainJob("f", LIN, 2, X, Y, T), TrainJob("f", LIN, 1, X, Y2, T),
               TrainJob("f", ModelEntry("Lin", "windowed-linear", (("window", 6),)), 1,
                        X, Y, T),
               TrainJob("f", ModelEntry("Lin2", "windowed-linear", (("window", 5),)), 1,
                        X, Y, T)]
    assert len({base.key} | {j.key for j in changed}) == 5


def test_a_changed_calibration_rule_moves_only_the_ensembles_keys(monkeypatch):
    X, Y, T = _data()
    ens = ModelEntry("Lin", "windowed-linear", (("window", 5),), {"members": 2})
    before = TrainJob("f", LIN, 1, X, Y, T).key, TrainJob("f", ens, 1, X, Y, T).key
    monkeypatch.setattr("esn.conformal.CALIBRATION_REVISION", 99)
    after = TrainJob("f", LIN, 1, X, Y, T).key, TrainJob("f", ens, 1, X, Y, T).key
    assert after[0] == before[0] and after[1] != before[1]


def test_a_rerun_trains_only_what_is_missing(tmp_path, caplog):
    X, Y, T = _data()
    jobs = [TrainJob("f", LIN, s, X, Y, T) for s in (1, 2)]
    train_jobs(jobs[:1], tmp_path)
    before = (tmp_path / jobs[0].key / "entry.json").stat().st_mtime_ns
    with caplog.at_level("INFO", logger="studies.model_cache"):
        models, counts = train_jobs(jobs, tmp_path)
    assert counts == {"jobs": 2, "cached": 1, "trained": 1}
    assert "2 job(s), 1 cached, training 1" in caplog.text
    assert (tmp_path / jobs[0].key / "entry.json").stat().st_mtime_ns == before
    assert [m[0].name for m in models] == ["Lin", "Lin"]


@pytest.mark.slow  # spawns two workers and trains on the bench data: ~15 s
def test_models_from_worker_processes_predict_exactly_as_trained_here(tmp_path):
    """BLAS sums in an order that depends on the thread count and the array layout: the pool's
    one thread per worker made the ESN differ from the one trained here in the 12th digit, and
    pickled (row-major) targets the windowed linear model in the 14th, on the bench data (not
    on tiny data), until workers trained with the parent's threads and one layout."""
    from studies.schema import read_dataset
    from studies.scoring import sequences_of
    from studies.shipped import bench_dataset_path

    df, _ = read_dataset(bench_dataset_path())
    X, Y, T, _ = sequences_of(df[df["split"] == "train"])
    X, Y, T = tuple(X), tuple(np.asfortranarray(y) for y in Y), tuple(T)  # as the study does
    esn = ModelEntry("ESN", "esn", (("sizes", (100, 300)), ("n_folds", 3)))
    lin = ModelEntry("Lin", "windowed-linear", (("window", 20),))
    jobs = [TrainJob("f", e, 42, X, Y, T) for e in (esn, lin)]
    models, counts = train_jobs(jobs, tmp_path, workers=2)
    assert counts["trained"] == 2
    for job, (cached,) in zip(jobs, models, strict=True):
        (here,) = train_entry(job.entry, X, Y, T, seed=42)
        for a, b in zip(here.predict(list(X), list(T), list(Y)),
                        cached.predict(list(X), list(T), list(Y)), strict=True):
            np.testing.assert_array_equal(a, b)
        assert load_entry(tmp_path / job.key)[0].info == cached.info


def test_a_live_writers_temporary_with_a_digits_only_token_is_kept(tmp_path):
    """Two training workers stage entries in one cache folder, and each clears the folder's
    stale temporaries first: a token of decimal digits only was read as the pid of a dead
    writer, and the other worker's entry was deleted while it was being written."""
    import os

    from studies.atomic import remove_stale_temps

    live = tmp_path / f".8076ba665eccabe7b7733316.{os.getpid()}.12143963.tmp"
    live.mkdir()
    assert remove_stale_temps(tmp_path) == [] and live.is_dir()


def test_protocol_tables_keep_folds_seeds_and_subsets_apart():
    import pandas as pd

    from studies.report_protocols import heldout_table, rmse_vs_n

    rows = [dict(protocol="n-printed", fold=f.name, seed=seed, model=m, source="fea", axis=a,
                 rmse_mm=len(f.train_thetas_deg) + seed / 10, heldout_theta_deg=np.nan,
                 trained_thetas_deg=f.trained_label)
            for f in folds("n-printed", PRINTED, SCORE, n=(2, 3)) for seed in (1, 2)
            for m in ("ESN", "LSTM") for a in ("x", "y", "z")]
    scores = pd.DataFrame(rows)
    held = heldout_table(scores)
    assert len(held) == 10 * 2 * 2  # folds x seeds x models
    assert list(held["fold"].iloc[:4]) == ["n2-35+60"] * 4 and list(held["model"][:2]) == [
        "ESN", "LSTM"]
    curve = rmse_vs_n(scores)
    two = curve[(curve["n"] == 2) & (curve["model"] == "ESN") & (curve["axis"] == "x")].iloc[0]
    assert two["n_subsets"] == 6
    assert (two["rmse_mm_min"], two["rmse_mm_mean"], two["rmse_mm_max"]) == pytest.approx(
        (2.1, 2.15, 2.2))
