"""Mesh time of the default SPA design at two mesh sizes, order 1 vs 2, and with a wall field.

Run: ``.venv/bin/python benchmarks/bench_mesh.py [--repeat 2]``. Prints a Markdown table; every
case is meshed in the same run, interleaved, so load from other processes hits all alike.
No cache is used. Times are wall-clock and process CPU time (gmsh runs in-process on one
thread, so CPU time is the less load-sensitive number), best of ``--repeat``.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

from geometry import MeshSettings, SPADesign, mesh_design  # noqa: E402

CASES = [
    MeshSettings(size_mm=4.0, order=1),
    MeshSettings(size_mm=4.0, order=2),
    MeshSettings(size_mm=3.0, order=1),
    MeshSettings(size_mm=3.0, order=2),
    MeshSettings(size_mm=4.0, order=2, wall_size_mm=2.0),  # with the wall field
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--theta", type=float, default=90.0)
    args = parser.parse_args()
    design = SPADesign(theta_deg=args.theta)
    best: dict[int, float] = {}
    cpu: dict[int, float] = {}
    meta: dict[int, dict] = {}
    for _ in range(args.repeat):
        for i, s in enumerate(CASES):
            t0, c0 = time.perf_counter(), time.process_time()
            m = mesh_design(design, s)
            best[i] = min(best.get(i, float("inf")), time.perf_counter() - t0)
            cpu[i] = min(cpu.get(i, float("inf")), time.process_time() - c0)
            meta[i] = m.meta
    ref = cpu[0]
    print(
        f"theta {args.theta:g} deg, python {platform.python_version()}, "
        f"gmsh {meta[0]['gmsh_version']}, best of {args.repeat}"
    )
    print(
        "| size_mm | wall_size_mm | order | nodes | DOFs (3/node) | tets | min SICN | wall s "
        "| CPU s | CPU / (4 mm, P1) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for i, s in enumerate(CASES):
        mt = meta[i]
        print(
            f"| {s.size_mm:g} | {mt['wall_size_mm']:g} | {s.order} | {mt['n_nodes']} | "
            f"{3 * mt['n_nodes']} | {mt['n_tets']} | {mt['min_sicn']:.3f} | {best[i]:.2f} | "
            f"{cpu[i]:.2f} | {cpu[i] / ref:.2f} |"
        )


if __name__ == "__main__":
    main()
