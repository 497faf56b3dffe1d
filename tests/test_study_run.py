"""Configured studies end to end on the shipped (synthetic) bench at tiny scale: the fold
protocols' outputs, a study killed during training and rerun, and run comparison.

No FEA is solved: the shipped bench carries its nominal curves at every angle used here.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from studies.generalisation import CALIBRATED_FEA, REFERENCE_GAP

pytestmark = pytest.mark.slow  # each run trains a dozen small models: 10-30 s

TINY = """
[study]
description = "tiny test study"
[angles]
score = "35:145:55"
trajectories = [90]
[protocol]
kind = "{kind}"
{n}
[[models]]
name = "ESN"
kind = "esn"
params = {{ sizes = [50, 100], n_folds = 2 }}
[[models]]
name = "Lin"
kind = "windowed-linear"
[[models]]
name = "ARX"
kind = "arx"
params = {{ lags = [1, 2], warmup = 4, n_folds = 2 }}
[fea]
cache_dir = "{tmp}/fea-cache"
[run]
workers = 2
model_cache = "{tmp}/models"
progress = false
"""


def _config(tmp: Path, kind: str = "leave-one-angle-out", n: str = "") -> Path:
    path = tmp / f"{kind}.toml"
    path.write_text(TINY.format(kind=kind, n=n, tmp=tmp))
    return path


def _spatwin(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "studies.cli", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _entries(cache: Path) -> dict[str, int]:
    return {p.parent.name: p.stat().st_mtime_ns for p in cache.glob("*/entry.json")
            if not p.parent.name.startswith(".")}  # not a staged entry of a killed worker


def test_killed_during_training_a_rerun_trains_only_the_missing_models(tmp_path):
    cfg = _config(tmp_path)
    cache = tmp_path / "models"
    proc = _spatwin("study", "run", str(cfg), "--out", str(tmp_path / "out"),
                    start_new_session=True)
    while len(_entries(cache)) < 2 and proc.poll() is None:
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)  # the study and its training workers
    proc.wait()
    done_before = _entries(cache)
    assert 2 <= len(done_before) < 12, "the kill came after every model was trained"
    assert not (tmp_path / "out").exists()

    rerun = _spatwin("study", "run", str(cfg), "--out", str(tmp_path / "out"))
    out, err = rerun.communicate(timeout=600)
    assert rerun.returncode == 0, err
    k = len(done_before)
    assert f"models: 12 job(s), {k} cached, training {12 - k}" in err
    assert len(re.findall(r"INFO studies.model_cache: trained ", err)) == 12 - k
    after = _entries(cache)
    assert len(after) == 12
    assert {key: after[key] for key in done_before} == done_before  # not trained again
    assert not [p for p in cache.iterdir() if p.name.startswith(".")]  # no staged leftovers
    assert f"models: {12 - k} trained, {k} from the cache" in out


@pytest.fixture(scope="module")
def loao(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("loao")
    proc = _spatwin("study", "run", str(_config(tmp)), "--out", str(tmp / "a"))
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    return tmp


def test_leave_one_angle_out_tables_and_figure(loao):
    out = loao / "a"
    scores = pd.read_csv(out / "scores.csv")
    assert set(scores["protocol"]) == {"leave-one-angle-out"}
    exp = scores[scores["source"] == "bench"]  # the synthetic recordings: never "experiment"
    assert sorted(exp["heldout_theta_deg"].unique()) == [35.0, 60.0, 120.0, 145.0]
    assert len(exp) == 4 * 3 * 3  # held-out angles x models x axes
    for _, row in exp.drop_duplicates("fold").iterrows():
        trained = [float(t) for t in row["trained_thetas_deg"].split(",")]
        assert row["heldout_theta_deg"] not in trained and len(trained) == 3
    held = pd.read_csv(out / "heldout_table.csv")
    assert len(held) == 4 * (3 + 2)  # the models and the two reference rows per fold
    refs = held.set_index("model").loc[[REFERENCE_GAP, CALIBRATED_FEA]]
    assert refs.loc[REFERENCE_GAP, "fea_rmse_x_mm"].notna().all()
    assert refs.loc[CALIBRATED_FEA, "bench-truth_rmse_x_mm"].notna().all()
    assert {"bench_rmse_x_mm", "fea_rmse_z_mm", "bench-truth_rmse_y_mm"} <= set(held)
    assert not [c for c in held.columns if "experiment" in c]
    by = pd.read_csv(out / "scores_by_theta.csv")
    at = by[(by["theta_deg"] == by["heldout_theta_deg"]) & (by["source"] == "fea")]
    assert set(at["distance_deg"]) == {25.0} and len(at) == 4 * (3 + 1) * 3
    assert (by.loc[by["distance_deg"] == 0, "theta_deg"].isin([35, 60, 120, 145])).all()
    assert (out / "rmse_vs_distance.png").stat().st_size > 10_000
    report = (out / "report.md").read_text()
    assert "SYNTHETIC" in report and "leave-one-angle-out" in report
    # bench truth is the truth: the ESN's recordings error at a held-out angle includes the
    # sensor noise, its bench-truth error there does not
    e = held[held["model"] == "ESN"]
    assert (e["bench-truth_rmse_x_mm"] <= e["bench_rmse_x_mm"] + 1e-9).mean() >= 0.75


def test_a_rerun_reuses_every_model_and_compares_equal(loao):
    proc = _spatwin("study", "run", str(_config(loao)), "--out", str(loao / "b"))
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    assert "training 0" in err and "0 trained, 12 from the cache" in out
    cmp = _spatwin("study", "compare", str(loao / "a"), str(loao / "b"))
    text, err = cmp.communicate(timeout=120)
    assert cmp.returncode == 0, err
    assert re.search(r"scores: 0 of \d+ rows differ", text)
    assert "model_cache.cached: 0 -> 12" in text
    assert "timings_s.train_s" in text and "config_hash" not in text


def test_n_printed_scores_every_subset_where_it_did_not_train(tmp_path):
    proc = _spatwin("study", "run", str(_config(tmp_path, "n-printed", "n = [2, 3]")),
                    "--out", str(tmp_path / "n"))
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    scores = pd.read_csv(tmp_path / "n" / "scores.csv")
    assert scores["fold"].nunique() == 6 + 4
    curve = pd.read_csv(tmp_path / "n" / "rmse_vs_n.csv")
    assert sorted(curve["n"].unique()) == [2, 3]
    assert set(curve.loc[curve["n"] == 2, "n_subsets"]) == {6}
    for _, row in scores.drop_duplicates("fold").iterrows():  # only untrained angles pooled
        trained = row["trained_thetas_deg"].split(",")
        assert row["fold"] == f"n{len(trained)}-" + "+".join(trained)
    n_fea = scores[(scores["source"] == "fea") & (scores["axis"] == "x")]
    steps = n_fea.set_index("fold")["n_steps"] / n_fea["n_steps"].max()
    # 35, 60, 90, 120, 145 scored: 3 unseen angles for n = 2, 2 for n = 3
    assert set(steps.round(6)) == {1.0, round(2 / 3, 6)}
    assert (tmp_path / "n" / "rmse_vs_n.png").is_file()


def test_quick_toml_gives_the_quick_scores_of_before_the_configuration_files(tmp_path):
    """``tests/data/quick_scores_before_configs.csv`` is the scores.csv of `make run` (then
    ``spatwin study generalisation --quick``) made before studies had configuration files,
    protocols and the model cache. On the machine that made it, quick.toml matched it cell for
    cell (``==``); other BLAS builds sum in other orders, hence the tolerance here.

    Since issue 17 the bench's recordings are source ``bench`` (they were ``experiment``), and
    the study adds rows (the ARX anchor, the reference gap, ...): today's rows must not move."""
    ref = pd.read_csv(Path(__file__).with_name("data") / "quick_scores_before_configs.csv")
    ref["source"] = ref["source"].replace({"experiment": "bench"})
    proc = _spatwin("study", "run", "studies/configs/quick.toml", "--out", str(tmp_path / "q"),
                    "--model-cache", str(tmp_path / "models"), "--no-progress",
                    cwd=Path(__file__).parents[1])
    _, err = proc.communicate(timeout=1800)
    assert proc.returncode == 0, err
    got = pd.read_csv(tmp_path / "q" / "scores.csv")
    assert list(got.columns[:len(ref.columns)]) == list(ref.columns)
    assert "experiment" not in set(got["source"])
    kept = got.merge(ref[["model", "source", "axis"]], on=["model", "source", "axis"])
    pd.testing.assert_frame_equal(kept[ref.columns], ref, rtol=1e-5)
    assert {"ARX", "bench truth (reference gap)"} <= set(got["model"])
