"""Processes of ``spatwin fea-dataset``: what a ``kill -9`` leaves, and sweeps sharing a cache.

1. **kill -9**: a 2-worker sweep is killed once its first curve is cached. Measured: its child
   processes (the two pool workers and multiprocessing's resource tracker) and their memory
   just before, how long after the kill the last of them is gone, whether any is alive 5 s
   later, and what the rerun reuses.
2. **Concurrent sweeps**: one sweep on an empty cache, then two started together on another
   empty cache. Measured: curves solved in all (``N computed`` summed over the runs) and wall
   times, side by side.

Real FEA (``fea.response_curve``) at a coarse P1 mesh by default, through the real CLI::

    .venv/bin/python benchmarks/bench_processes.py --thetas 35:145:22 --mesh-size 10 --order 1

Prints Markdown tables.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_DONE = re.compile(r"(\d+)/(\d+) angles done \((\d+) computed, (\d+) from the cache\)")


def _cmd(args, cache: Path, out: Path, workers: int) -> list[str]:
    return [sys.executable, "-m", "studies.cli", "fea-dataset", "--thetas", args.thetas,
            "--mesh-size", str(args.mesh_size), "--order", str(args.order), "--workers",
            str(workers), "--cache-dir", str(cache), "--out", str(out), "--no-progress"]


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, IndexError):
        return False
    return state not in ("Z", "X")


def _children(pid: int) -> list[int]:
    kids = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        kids += [int(c) for c in (task / "children").read_text().split()]
    return kids


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def _counts(stdout: str) -> tuple[int, int]:
    m = _DONE.search(stdout)
    if m is None:
        raise RuntimeError(f"no summary line in {stdout!r}")
    return int(m.group(3)), int(m.group(4))


def kill_9(args, tmp: Path) -> None:
    cache, out = tmp / "kill-cache", tmp / "kill.parquet"
    proc = subprocess.Popen(_cmd(args, cache, out, 2), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    while not list(cache.glob("curve-*.parquet")):
        if proc.poll() is not None:
            raise RuntimeError("the sweep ended before its first curve")
        time.sleep(0.05)
    kids = _children(proc.pid)
    rss = [_rss_mb(k) for k in kids]
    proc.kill()
    killed = time.perf_counter()
    while any(_alive(k) for k in kids):
        time.sleep(0.01)
    gone_s = time.perf_counter() - killed
    time.sleep(max(0.0, 5.0 - gone_s))
    alive_5s = sum(_alive(k) for k in kids)
    finished = len(list(cache.glob("curve-*.parquet")))
    rerun = subprocess.run(_cmd(args, cache, out, 2), capture_output=True, text=True)
    computed, cached = _counts(rerun.stdout)
    print("| children at the kill | their RSS (MB) | all gone after | alive 5 s later | "
          "curves finished | rerun: from the cache / computed |")
    print("|---|---|---|---|---|---|")
    print(f"| {len(kids)} | {', '.join(f'{r:.0f}' for r in rss)} | {gone_s:.2f} s | "
          f"{alive_5s} | {finished} | {cached} / {computed} |")


def concurrent(args, tmp: Path) -> None:
    rows = []
    for n_runs in (1, 2):
        cache = tmp / f"cache-{n_runs}"
        start = time.perf_counter()
        procs = [subprocess.Popen(_cmd(args, cache, tmp / f"c{n_runs}-{i}.parquet", 1),
                                  stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
                 for i in range(n_runs)]
        outs = [p.communicate()[0] for p in procs]
        wall = time.perf_counter() - start
        counts = [_counts(o) for o in outs]
        rows.append((n_runs, sum(c for c, _ in counts), counts, wall))
    n_curves = len(list((tmp / "cache-1").glob("curve-*.parquet")))
    print("\n| curves | runs on one empty cache | curves solved in all | "
          "per run (computed, from the cache) | wall s (all runs) |")
    print("|---|---|---|---|---|")
    for n_runs, solved, counts, wall in rows:
        print(f"| {n_curves} | {n_runs} | {solved} | {counts} | {wall:.1f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--thetas", default="35:145:22")
    parser.add_argument("--mesh-size", type=float, default=10.0)
    parser.add_argument("--order", type=int, default=1)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        kill_9(args, Path(tmp))
        concurrent(args, Path(tmp))


if __name__ == "__main__":
    main()
