"""Processes of a sweep: pool workers die with their parent; concurrent sweeps solve once.

The solver is the closed-form ``arc_curve`` (tests/_data_curves.py), which logs every solve to
$SPATWIN_TEST_CALLS and sleeps $SPATWIN_TEST_SLEEP seconds, so that "solved once" is counted
and a run can be caught in the middle.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pandas as pd
import pytest
from _faults import process_gone

from studies.claims import claim
from studies.schema import read_dataset

TESTS = Path(__file__).parent
GONE_WITHIN_S = 60.0  # a generous bound for the poll, not a performance threshold


def _wait_gone(pids: list[int]) -> list[int]:
    """Poll until the processes have exited; returns those still alive at the deadline."""
    deadline = time.monotonic() + GONE_WITHIN_S
    while time.monotonic() < deadline:
        alive = [p for p in pids if not process_gone(p)]
        if not alive:
            return []
        time.sleep(0.05)
    return alive


def _children(pid: int) -> list[int]:
    found = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        found += [int(c) for c in (task / "children").read_text().split()]
    return found


_POOL_PARENT = textwrap.dedent("""
    import time
    from multiprocessing import resource_tracker
    from studies.pool import local_pool

    if __name__ == "__main__":
        pool = local_pool(2)
        futures = [pool.submit(time.sleep, 600) for _ in range(2)]
        while len(pool._processes) < 2:
            time.sleep(0.01)
        print(*pool._processes, resource_tracker._resource_tracker._pid, flush=True)
        time.sleep(600)
""")


def test_pool_workers_and_resource_tracker_die_with_a_killed_parent(tmp_path):
    script = tmp_path / "parent.py"
    script.write_text(_POOL_PARENT)
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        pids = [int(p) for p in parent.stdout.readline().split()]
        assert len(pids) == 3 and not any(process_gone(p) for p in pids)
    finally:
        parent.kill()
        parent.wait()
    assert _wait_gone(pids) == []


_SWEEP = textwrap.dedent("""
    import sys
    sys.path.insert(0, {tests!r})
    if __name__ == "__main__":
        import fea
        from _data_curves import ArcCurve, arc_curve
        fea.response_curve = arc_curve
        fea.ResponseCurve.load = ArcCurve.load
        from studies.cli import main
        sys.exit(main(sys.argv[1:]))
""")


def _sweep_cmd(tmp_path: Path, thetas: str, cache: Path, out: Path, *extra: str) -> list[str]:
    script = tmp_path / "sweep.py"
    script.write_text(_SWEEP.format(tests=str(TESTS)))
    return [sys.executable, str(script), "fea-dataset", "--thetas", thetas, "--cache-dir",
            str(cache), "--out", str(out), "--no-progress", *extra]


def _solves(log: Path) -> list[float]:
    return sorted(float(v) for v in log.read_text().split()) if log.exists() else []


@pytest.mark.slow
def test_kill_9_of_a_two_worker_sweep_leaves_no_process_and_the_rerun_reuses(tmp_path):
    cache, out, log = tmp_path / "cache", tmp_path / "fea.parquet", tmp_path / "solves.txt"
    env = dict(os.environ, SPATWIN_TEST_CALLS=str(log), SPATWIN_TEST_SLEEP="1.5")
    cmd = _sweep_cmd(tmp_path, "35:145:10", cache, out, "--workers", "2")
    proc = subprocess.Popen(cmd, env=env)
    try:
        deadline = time.monotonic() + 300
        while len(list(cache.glob("curve-*.parquet"))) < 2:
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        family = _children(proc.pid)
        assert len(family) == 3  # two workers and the resource tracker
    finally:
        proc.kill()
        proc.wait()
    assert _wait_gone(family) == []
    finished = sorted(float(p.name.split("-")[1][:-3]) for p in cache.glob("curve-*.parquet"))
    before = _solves(log)
    done = subprocess.run(cmd, env=dict(env, SPATWIN_TEST_SLEEP="0"), capture_output=True,
                          text=True)
    assert done.returncode == 0, done.stderr
    assert f"{len(finished)} from the cache" in done.stdout
    everything = [35.0 + 10 * i for i in range(12)]
    rerun = Counter(_solves(log)) - Counter(before)
    assert sorted(rerun) == sorted(set(everything) - set(finished))  # the missing ones, once
    assert max(rerun.values()) == 1
    assert sorted(read_dataset(out)[0]["theta_deg"].unique()) == everything
    assert all(p.suffix == ".parquet" for p in cache.iterdir())  # no lock, no temporary


def test_two_concurrent_sweeps_in_threads_solve_each_curve_once(tmp_path, monkeypatch):
    """The claims are flocks on separate open files, which exclude each other within one
    process too: two threads stand in for two runs here (the slow test below uses two
    processes)."""
    from _data_curves import ArcCurve, arc_curve

    from fea.presets import TPU_95A
    from fea.settings import SolverSettings
    from geometry import MeshSettings, SPADesign
    from studies.sequences import generate_sequences
    from studies.sweep import fea_dataset

    log = tmp_path / "solves.txt"
    monkeypatch.setenv("SPATWIN_TEST_CALLS", str(log))
    monkeypatch.setenv("SPATWIN_TEST_SLEEP", "0.1")
    seqs = generate_sequences(n_sequences=3, n_steps=30, seed=1)
    kwargs = dict(design=SPADesign(), material=TPU_95A, mesh=MeshSettings(order=1),
                  solver=SolverSettings(order=1, mixed=False), compute_curve=arc_curve,
                  load_curve=ArcCurve.load, cache_dir=tmp_path / "cache", progress=False)
    thetas = [35.0, 57.0, 79.0, 101.0, 123.0, 145.0]
    with ThreadPoolExecutor(2) as pool:
        runs = [pool.submit(fea_dataset, thetas, seqs, **kwargs) for _ in range(2)]
        first, second = (r.result() for r in runs)
    assert _solves(log) == thetas  # each once
    assert sorted(first.computed + second.computed) == thetas
    assert sorted(first.cached + second.cached) == thetas
    pd.testing.assert_frame_equal(first.data, second.data)
    assert all(p.suffix == ".parquet" for p in (tmp_path / "cache").iterdir())


@pytest.mark.slow
def test_two_concurrent_sweeps_on_one_cache_solve_each_curve_once(tmp_path):
    cache, log = tmp_path / "cache", tmp_path / "solves.txt"
    env = dict(os.environ, SPATWIN_TEST_CALLS=str(log), SPATWIN_TEST_SLEEP="0.2")
    thetas = "35:145:22"  # 6 angles
    runs = [subprocess.Popen(_sweep_cmd(tmp_path, thetas, cache, tmp_path / f"run{i}.parquet"),
                             env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for i in range(2)]
    results = [r.communicate(timeout=300) for r in runs]
    assert [r.returncode for r in runs] == [0, 0], results
    assert _solves(log) == [35.0, 57.0, 79.0, 101.0, 123.0, 145.0]  # each once
    first, second = (read_dataset(tmp_path / f"run{i}.parquet")[0] for i in range(2))
    pd.testing.assert_frame_equal(first, second)
    assert all(p.suffix == ".parquet" for p in cache.iterdir())  # no lock left behind


def test_a_claim_is_exclusive_and_a_dead_holders_claim_does_not_block(tmp_path):
    lock = tmp_path / "entry.lock"
    held = claim(lock)
    assert claim(lock) is None
    held.release()
    assert not lock.exists()
    holder = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        import time
        from studies.claims import claim
        c = claim({str(lock)!r})
        print("held", flush=True)
        time.sleep(600)
    """)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        assert claim(lock) is None
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    taken = claim(lock, wait=True)  # the kernel dropped the dead holder's lock
    assert taken is not None
    taken.release()
