"""FEA sweeps: per-angle cache, resume after kill -9, failures reported, executors agree.

Fast cases use the closed-form ``arc_curve`` (tests/_data_curves.py) in place of
``fea.response_curve``; the Dask-vs-local and resume cases at the end run the REAL FEA
(``fea.response_curve``) on a coarse P1 mesh up to 0.1 MPa.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import signal
import subprocess
import sys
import textwrap
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pandas as pd
import pytest
from _data_curves import ArcCurve, arc_curve, coarse_fea_curve

from fea.presets import PROTOTYPE_TPU, TPU_95A
from fea.settings import SolverSettings
from geometry import MeshSettings, SPADesign
from studies.schema import read_dataset
from studies.sequences import generate_sequences
from studies.sweep import curve_cache_key, fea_dataset, parse_thetas

TESTS = Path(__file__).parent
FAKE = dict(design=SPADesign(), material=TPU_95A, mesh=MeshSettings(size_mm=6.0, order=1),
            solver=SolverSettings(order=1, mixed=False), compute_curve=arc_curve,
            load_curve=ArcCurve.load, progress=False)
# The real FEA, as coarse as fea's own fast tests (P1, pure displacement: it locks; fine here).
# SuperLU, not PARDISO: PARDISO's threaded factorisation differs by ~1e-14 mm from run to run
# even in one process, so "agree exactly" across executors needs a deterministic solver.
REAL = dict(design=SPADesign(), material=PROTOTYPE_TPU,
            mesh=MeshSettings(size_mm=10.0, wall_size_mm=10.0, order=1),
            solver=SolverSettings(order=1, mixed=False, linear_solver="superlu"), p_max_mpa=0.1,
            compute_curve=coarse_fea_curve, progress=False)
REAL_THETAS = [35.0, 145.0]


def real_sequences():
    return generate_sequences(n_sequences=4, n_steps=40, p_min_mpa=0.05, p_max_mpa=0.1,
                              p_step_mpa=0.025, min_length=5, seed=5)


@pytest.fixture(scope="module")
def seqs():
    return generate_sequences(n_sequences=6, n_steps=60, seed=2)


@pytest.fixture
def calls(tmp_path, monkeypatch):
    """Path of a log with one line per computed angle (written by ``arc_curve``)."""
    log = tmp_path / "calls.txt"
    monkeypatch.setenv("SPATWIN_TEST_CALLS", str(log))
    return lambda: sorted(float(v) for v in log.read_text().split()) if log.exists() else []


def test_parse_thetas():
    assert parse_thetas("35:145:5") == [35.0 + 5 * i for i in range(23)]
    assert parse_thetas("60") == [60.0]
    assert parse_thetas("35,60 ,120") == [35.0, 60.0, 120.0]
    for bad in ("", "a:b:c", "145:35:5", "35:145:0"):
        with pytest.raises(ValueError, match="thetas must be 'start:stop:step'"):
            parse_thetas(bad)


def test_rows_are_the_curve_at_every_step(tmp_path, seqs, calls):
    res = fea_dataset([35, 90, 145], seqs, cache_dir=tmp_path / "c", out=tmp_path / "f.parquet",
                      **FAKE)
    df, meta = read_dataset(tmp_path / "f.parquet")
    assert len(df) == 3 * len(seqs) and (df["source"] == "fea").all()
    for theta, part in df.groupby("theta_deg"):
        expected = ArcCurve(theta).tip_at(seqs["pressure_mpa"])
        pd.testing.assert_frame_equal(part[["x_mm", "y_mm", "z_mm"]].reset_index(drop=True),
                                      pd.DataFrame(expected, columns=["x_mm", "y_mm", "z_mm"]))
        assert part["sequence_id"].tolist() == seqs["sequence_id"].tolist()
        assert part["design_id"].nunique() == 1
    assert df.groupby("theta_deg")["design_id"].first().nunique() == 3
    assert meta["thetas_done_deg"] == [35.0, 90.0, 145.0] and meta["failures"] == []
    assert meta["angles"]["90"]["curve_meta"] == {"fake": True}
    assert meta["sequences"]["n_steps"] == 60 and meta["material_hash"]
    assert res.computed == [35.0, 90.0, 145.0] and res.cached == [] and calls() == res.computed


def test_rerun_reuses_the_cache(tmp_path, seqs, calls):
    first = fea_dataset([35, 90], seqs, cache_dir=tmp_path, **FAKE)
    again = fea_dataset([35, 90, 145], seqs, cache_dir=tmp_path, **FAKE)
    assert again.cached == [35.0, 90.0] and again.computed == [145.0]
    assert calls() == [35.0, 90.0, 145.0]
    pd.testing.assert_frame_equal(again.data[again.data.theta_deg < 100].reset_index(drop=True),
                                  first.data)


def test_cache_key_follows_every_input():
    base = (SPADesign(theta_deg=60.0), TPU_95A, MeshSettings(), SolverSettings(), 0.6,
            arc_curve)
    key = curve_cache_key(*base)
    assert key == curve_cache_key(SPADesign(theta_deg=60), TPU_95A, MeshSettings(),
                                  SolverSettings(), 0.6, arc_curve)
    variants = [
        (SPADesign(theta_deg=65.0), *base[1:]),
        (base[0], dataclasses.replace(TPU_95A, c10_pa=TPU_95A.c10_pa * 1.01), *base[2:]),
        (*base[:2], MeshSettings(size_mm=MeshSettings().size_mm + 1.0), *base[3:]),
        (*base[:3], SolverSettings(rtol=1e-7), *base[4:]),
        (*base[:4], 0.5, arc_curve),
        (*base[:5], ArcCurve.load),
    ]
    assert len({curve_cache_key(*v) for v in variants} | {key}) == len(variants) + 1


def test_failed_angle_is_listed_with_its_reason(tmp_path, seqs, monkeypatch):
    monkeypatch.setenv("SPATWIN_TEST_FAIL", "90")
    res = fea_dataset([35, 90, 145], seqs, cache_dir=tmp_path / "c",
                      out=tmp_path / "f.parquet", **FAKE)
    reason = "RuntimeError: Newton stalled at theta 90"
    assert res.failures == [{"theta_deg": 90.0, "reason": reason}]
    df, meta = read_dataset(tmp_path / "f.parquet")
    assert sorted(df["theta_deg"].unique()) == [35.0, 145.0]
    assert meta["failures"] == [{"theta_deg": 90.0, "reason": reason}]
    assert meta["thetas_requested_deg"] == [35.0, 90.0, 145.0]
    monkeypatch.delenv("SPATWIN_TEST_FAIL")
    fixed = fea_dataset([35, 90, 145], seqs, cache_dir=tmp_path / "c", **FAKE)
    assert fixed.computed == [90.0] and fixed.failures == []  # failures are not cached


def test_corrupt_cache_entry_is_recomputed(tmp_path, seqs, calls):
    fea_dataset([60], seqs, cache_dir=tmp_path, **FAKE)
    (entry,) = tmp_path.glob("curve-60deg-*.parquet")
    entry.write_text("{not json")
    res = fea_dataset([60], seqs, cache_dir=tmp_path, **FAKE)
    assert res.computed == [60.0] and calls() == [60.0, 60.0]


def test_process_pool_equals_serial(tmp_path, seqs):
    serial = fea_dataset([35, 60, 120], seqs, cache_dir=tmp_path / "a", **FAKE)
    ctx = multiprocessing.get_context("fork")  # the CLI uses spawn; fork keeps the test fast
    with ProcessPoolExecutor(2, mp_context=ctx) as pool:
        pooled = fea_dataset([35, 60, 120], seqs, cache_dir=tmp_path / "b", executor=pool,
                             **FAKE)
    assert pooled.computed == [35.0, 60.0, 120.0]
    pd.testing.assert_frame_equal(pooled.data, serial.data, check_exact=True)


_KILLED_RUN = textwrap.dedent("""
    import sys
    sys.path.insert(0, {tests!r})
    from test_sweep import REAL, real_sequences
    from studies.sweep import fea_dataset
    fea_dataset({thetas!r}, real_sequences(), cache_dir={cache!r}, out={out!r}, **REAL)
""")


@pytest.fixture(scope="module")
def real_local(tmp_path_factory):
    """The real-FEA sweep run serially in this process."""
    cache = tmp_path_factory.mktemp("real-local")
    return fea_dataset(REAL_THETAS, real_sequences(), cache_dir=cache, **REAL)


def test_real_fea_rows(real_local):
    data = real_local.data
    assert real_local.computed == REAL_THETAS and real_local.failures == []
    assert len(data) == 2 * 40
    sideways = data.groupby(["theta_deg", "pressure_mpa"])["y_mm"].agg(["min", "max"])
    assert (sideways["min"] == sideways["max"]).all()  # one position per pressure (quasi-static)
    for _, per_p in sideways["min"].abs().groupby(level=0):
        assert per_p.is_monotonic_increasing  # the slanted actuator twists more with pressure
    meta = real_local.meta["angles"]["35"]["curve_meta"]
    assert meta["stats"]["n_dofs"] > 0 and meta["solver"]["order"] == 1


def test_dask_equals_local_with_real_fea(tmp_path, real_local):
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        res = fea_dataset(REAL_THETAS, real_sequences(), cache_dir=tmp_path,
                          executor=client.get_executor(pure=False), **REAL)
    assert res.computed == REAL_THETAS and res.failures == []
    pd.testing.assert_frame_equal(res.data, real_local.data, check_exact=True)


def _run_and_kill(thetas, cache, out, after, env, timeout_s=900.0):
    """Start a real-FEA sweep in a subprocess; SIGKILL it once ``after`` curves are cached."""
    script = _KILLED_RUN.format(tests=str(TESTS), thetas=thetas, cache=str(cache), out=str(out))
    proc = subprocess.Popen([sys.executable, "-c", script], env=env)
    deadline = time.monotonic() + timeout_s
    try:
        while len(list(cache.glob("curve-*.parquet"))) < after:
            assert proc.poll() is None, "the sweep ended before it could be killed"
            assert time.monotonic() < deadline, "the sweep made no progress"
            time.sleep(0.05)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    return proc.returncode


def test_resume_after_kill_9_recomputes_only_missing(tmp_path, calls, real_local, caplog):
    cache, out = tmp_path / "cache", tmp_path / "fea.parquet"
    returncode = _run_and_kill(REAL_THETAS, cache, out, after=1, env=dict(os.environ))
    assert returncode == -signal.SIGKILL
    finished = sorted(float(p.name.split("-")[1][:-3]) for p in cache.glob("curve-*.parquet"))
    assert len(finished) == 1 and not out.exists()
    before = calls()
    res = fea_dataset(REAL_THETAS, real_sequences(), cache_dir=cache, out=out, **REAL)
    assert res.cached == finished, (sorted(p.name for p in cache.iterdir()), caplog.text)
    assert res.computed == sorted(set(REAL_THETAS) - set(finished))
    assert sorted(calls()) == sorted(before + res.computed)  # each missing angle once more
    assert [p.name for p in cache.iterdir() if p.name.startswith(".")] == []  # no temp left
    df, meta = read_dataset(out)
    pd.testing.assert_frame_equal(df, real_local.data, check_exact=True)
    assert meta["angles"][f"{finished[0]:g}"]["computed"] is False


def test_cli_summary_lists_failures_and_cache_hits(tmp_path, seqs, monkeypatch, capsys):
    import fea
    from studies.cli import main
    from studies.sequences import write_sequences

    monkeypatch.setattr(fea, "response_curve", arc_curve)
    monkeypatch.setattr(fea.ResponseCurve, "load", ArcCurve.load)
    monkeypatch.setenv("SPATWIN_TEST_FAIL", "90")
    seq_file = write_sequences(seqs, tmp_path / "seqs.parquet")
    argv = ["fea-dataset", "--thetas", "35:145:55", "--sequences", str(seq_file),
            "--out", str(tmp_path / "fea.parquet"), "--cache-dir", str(tmp_path / "cache"),
            "--mesh-size", "6", "--order", "1", "--no-progress"]
    assert main(argv) == 1
    out = capsys.readouterr().out
    assert "2/3 angles done (2 computed, 0 from the cache)" in out
    assert "FAILED theta 90 deg: RuntimeError: Newton stalled at theta 90" in out
    df, meta = read_dataset(tmp_path / "fea.parquet")
    assert meta["failures"][0]["theta_deg"] == 90.0 and len(df) == 2 * len(seqs)
    assert meta["mesh"]["size_mm"] == 6.0 and meta["solver"]["mixed"] is False
    monkeypatch.delenv("SPATWIN_TEST_FAIL")
    assert main(argv) == 0
    assert "3/3 angles done (1 computed, 2 from the cache)" in capsys.readouterr().out


def test_cli_dask_address(tmp_path, seqs, monkeypatch, capsys):
    from distributed import LocalCluster

    import fea
    from studies.cli import main
    from studies.sequences import write_sequences

    monkeypatch.setattr(fea, "response_curve", arc_curve)
    monkeypatch.setattr(fea.ResponseCurve, "load", ArcCurve.load)
    seq_file = write_sequences(seqs, tmp_path / "seqs.csv")
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster:
        code = main(["fea-dataset", "--thetas", "35,145", "--sequences", str(seq_file),
                     "--out", str(tmp_path / "fea.csv"), "--cache-dir", str(tmp_path / "c"),
                     "--dask", cluster.scheduler_address, "--no-progress"])
    assert code == 0
    assert "2/2 angles done (2 computed, 0 from the cache)" in capsys.readouterr().out
    df, _ = read_dataset(tmp_path / "fea.csv")
    expected = fea_dataset([35, 145], seqs, cache_dir=tmp_path / "c", **FAKE).data
    pd.testing.assert_frame_equal(df, expected)


def test_seed_cache_takes_only_curves_solved_with_the_same_settings(tmp_path):
    from fea import ResponseCurve
    from fea.curve import curve_key, curve_pressures_mpa, response_curve
    from studies.sweep import seed_cache, sweep_curves

    design, mesh, solver = SPADesign(), FAKE["mesh"], FAKE["solver"]
    levels = curve_pressures_mpa(0.6, 0.05)

    def curve(theta, key):
        tip = [[100.0, 0.0, -p * 10.0] for p in levels]
        return ResponseCurve(theta, levels, tip, [1.0] * len(levels), {"key": key})

    good = curve_key(dataclasses.replace(design, theta_deg=40.0), TPU_95A, mesh, solver, levels)
    known = {40.0: curve(40.0, good), 50.0: curve(50.0, "solved-with-other-settings")}
    seeded = seed_cache(known, design=design, material=TPU_95A, mesh=mesh, solver=solver,
                        cache_dir=tmp_path)
    assert seeded == [40.0]
    assert seed_cache(known, design=design, material=TPU_95A, mesh=mesh, solver=solver,
                      cache_dir=tmp_path) == []  # already cached: left alone
    sweep = sweep_curves([40.0], design=design, material=TPU_95A, mesh=mesh, solver=solver,
                         compute_curve=response_curve, cache_dir=tmp_path, progress=False)
    assert sweep.cached == [40.0] and sweep.computed == []
    assert sweep.curves[40.0].tip_at([0.3])[0, 2] == pytest.approx(-3.0)


def test_local_pool_splits_the_cores_between_its_workers():
    from studies.pool import local_pool

    with local_pool(2) as pool:
        seen = list(pool.map(os.getenv, ["MKL_NUM_THREADS", "OMP_NUM_THREADS"]))
    assert seen == [str(max(1, (os.cpu_count() or 1) // 2))] * 2
    with pytest.raises(ValueError, match="workers"):
        local_pool(0)
