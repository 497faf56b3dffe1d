"""FEA dataset sweep benchmark: wall time with 1 and 2 local workers, and a cache-hit rerun.

For each worker count the sweep starts from an empty cache (curves computed), then runs again
on the same cache (every angle a cache hit: what a resumed or repeated sweep costs). Both
worker counts run in this one invocation, one after the other, so the machine's other load
affects both alike; the ratio is the number to read. ``--workers 1`` runs the angles in this
process (the linear solver using every core); ``--workers N > 1`` in a spawned pool whose
workers get ``cores // N`` threads each (`studies.pool.local_pool`), exactly as
``spatwin fea-dataset``.

Example (the default mesh and solver over the study's angles)::

    .venv/bin/python benchmarks/bench_sweep.py --thetas 35:145:5 --workers 1 2

A smaller, coarse sweep (P1, pure displacement)::

    .venv/bin/python benchmarks/bench_sweep.py --thetas 35,60,120,145 --mesh-size 10 \\
        --wall-size 10 --order 1 --p-max 0.2

Prints a Markdown table and writes the numbers as JSON to ``--out``.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import tempfile
import time
from pathlib import Path


def sweep_once(thetas, seqs, mesh, solver, p_max, cache, workers) -> tuple[float, object]:
    from studies.sweep import fea_dataset

    start = time.perf_counter()
    from studies.commands.fea_dataset import executor_for

    with executor_for(workers, None) as pool:
        res = fea_dataset(thetas, seqs, mesh=mesh, solver=solver, p_max_mpa=p_max,
                          cache_dir=cache, executor=pool, progress=False)
    return time.perf_counter() - start, res


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--thetas", default="35:145:5")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--mesh-size", type=float, default=None)
    parser.add_argument("--wall-size", type=float, default=None)
    parser.add_argument("--order", type=int, choices=(1, 2), default=None)
    parser.add_argument("--p-max", type=float, default=0.6, help="MPa, in [0.2, 0.6]")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/sweep_results.json"))
    parser.add_argument("--keep-cache", type=Path, default=None, metavar="DIR",
                        help="keep each run's curve cache in DIR/workers-N (must not exist "
                             "yet: the first sweep has to compute); default: temporary")
    args = parser.parse_args()

    from studies.commands.fea_dataset import fea_settings
    from studies.sequences import generate_sequences
    from studies.sweep import parse_thetas

    thetas = parse_thetas(args.thetas)
    mesh, solver = fea_settings(args)
    seqs = generate_sequences(p_max_mpa=args.p_max)  # 52 sequences, 1128 steps, 0.1..p_max
    rows = []
    for workers in args.workers:
        with contextlib.ExitStack() as stack:
            if args.keep_cache is None:
                cache = stack.enter_context(tempfile.TemporaryDirectory(prefix="bench-sweep-"))
            else:
                cache = args.keep_cache / f"workers-{workers}"
                cache.mkdir(parents=True)  # refuses an existing cache: it would not be cold
            cold, res = sweep_once(thetas, seqs, mesh, solver, args.p_max, cache, workers)
            warm, again = sweep_once(thetas, seqs, mesh, solver, args.p_max, cache, workers)
        rows.append({"workers": workers, "cold_s": cold, "cache_hit_s": warm,
                     "computed": len(res.computed), "failures": res.failures,
                     "cached_on_rerun": len(again.cached), "rows": len(res.data),
                     "curve_wall_s": [a.get("wall_time_s") for a in res.meta["angles"].values()]})
        print(f"workers={workers}: {cold:.1f} s cold, {warm:.2f} s cache hit, "
              f"{len(res.failures)} failed", flush=True)
    base = rows[0]["cold_s"]
    print(f"\n{len(thetas)} angles, mesh {mesh}, solver order {solver.order} "
          f"mixed={solver.mixed}, {len(seqs)} steps per angle\n")
    print("| workers | sweep (s) | speed-up vs first | cache-hit rerun (s) | failed |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['workers']} | {r['cold_s']:.1f} | {base / r['cold_s']:.2f} | "
              f"{r['cache_hit_s']:.2f} | {len(r['failures'])} |")
    args.out.write_text(json.dumps({"thetas": thetas, "mesh": dataclasses.asdict(mesh),
                                    "solver": dataclasses.asdict(solver),
                                    "p_max_mpa": args.p_max, "runs": rows}, indent=1))


if __name__ == "__main__":
    main()
