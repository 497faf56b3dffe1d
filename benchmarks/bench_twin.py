"""Digital-twin speed, memory and adaptation (results recorded in benchmarks/RESULTS.md).

    .venv/bin/python benchmarks/bench_twin.py [--steps N] [--memory-steps N] [--fea | --only-fea]

1. Steps per second and per-step latency (p50 / p99) of ``Twin.step`` with the response-table
   simulator, for ESNs of N = 100 and N = 2065 (sparsity 0.999) and the SPA study's per-axis
   model (2065 / 100 / 100), fast path and the model's own ``step`` side by side, one BLAS
   thread.
2. Surrogate vs FEA time per trajectory (a 22-step sequence, the mean length of the study's
   sequences): model + table per step, and (``--fea``) one direct sfepy solve at the default
   mesh and solver (P2/P1 u-p), which is what the live-FEA simulator pays per command.
3. Memory over a 1-hour-equivalent replay (``--memory-steps`` commands; 72 000 = two hours
   of a 10 Hz camera by default): RSS sampled along the run, and tracemalloc's traced Python memory.
4. Online adaptation on an actuator whose material softens with cycles: RMSE of model vs
   measurement, frozen vs RLS-adapted readout.

The response table of sections 1-3 is the real one: the default-mesh FEA curves shipped with
the bench dataset (23 angles x 13 pressures, mirrored). Section 4 needs a table up to
0.75 MPa, beyond the shipped curves, and uses a smooth synthetic bending-like field (the
adaptation result does not depend on the field's details).
"""

from __future__ import annotations

import argparse
import gc
import logging
import math
import os
import time
import tracemalloc
from pathlib import Path

import numpy as np
import psutil
from threadpoolctl import threadpool_limits

from esn import ESN, PerAxisESN
from twin import DriftingActuator, ResponseTableSimulator, Twin

THETA_DEG = 60.0
SEQ_LEN = 22  # 1128 steps / 52 sequences


def shipped_table() -> ResponseTableSimulator:
    from studies.shipped import read_curves_table

    path = Path(__file__).parents[1] / "studies" / "data" / "bench_curves.parquet"
    return ResponseTableSimulator.from_curves(list(read_curves_table(path).values()))


def synthetic_table(p_max: float = 0.6) -> ResponseTableSimulator:
    theta = np.arange(35.0, 146.0, 5.0)
    p = np.linspace(0.0, p_max, 13)
    pp, tt = np.meshgrid(p, theta)
    r = np.radians(tt)
    tip = np.stack([100.0 - 12.0 * pp**2 * np.sin(r) ** 2, 25.0 * pp * np.cos(r),
                    -40.0 * pp * np.sin(r) - 15.0 * pp**2], axis=-1)
    return ResponseTableSimulator(theta, p, tip)


def commands(rng: np.random.Generator, n: int, hold: int = 5) -> np.ndarray:
    return np.repeat(rng.uniform(0.1, 0.6, n // hold + 1), hold)[:n]


def training_data(table: ResponseTableSimulator, n_seq: int = 52, length: int = SEQ_LEN):
    rng = np.random.default_rng(0)
    X, Y = [], []
    for _ in range(n_seq):
        p = commands(rng, length, hold=1)
        X.append(np.c_[p, np.full(length, math.radians(THETA_DEG))])
        Y.append(table.tip_mm(p, THETA_DEG))
    return X, Y


def models(table: ResponseTableSimulator) -> dict[str, object]:
    X, Y = training_data(table)
    return {
        "ESN N=100": ESN(n_reservoir=100, sparsity=0.999, spectral_radius=0.9, ridge=0.1,
                         seed=123).fit(X, Y),
        "ESN N=2065": ESN(n_reservoir=2065, sparsity=0.999, spectral_radius=0.5, ridge=10.0,
                          feedback_scaling=1.0, seed=123).fit(X, Y),
        "ESN N=2065 float32": ESN(n_reservoir=2065, sparsity=0.999, spectral_radius=0.5,
                                  ridge=10.0, feedback_scaling=1.0, seed=123,
                                  dtype="float32").fit(X, Y),
        "PerAxisESN 2065/100/100": PerAxisESN.paper_table1().fit(X, Y),
    }


def time_steps(twin: Twin, p: np.ndarray, meas: np.ndarray | None = None) -> dict[str, float]:
    lat = np.empty(p.size)
    clock = time.perf_counter_ns
    for i in range(min(1000, p.size)):  # warm-up
        twin.step(p[i])
    twin.reset()
    t_start, cpu_start = clock(), time.thread_time_ns()
    for i in range(p.size):
        t0 = clock()
        twin.step(p[i], None if meas is None else meas[i])
        lat[i] = clock() - t0
    total_s = (clock() - t_start) * 1e-9
    cpu_s = (time.thread_time_ns() - cpu_start) * 1e-9
    return {"steps_per_s": p.size / total_s, "steps_per_cpu_s": p.size / cpu_s,
            "p50_us": np.percentile(lat, 50) / 1e3, "p99_us": np.percentile(lat, 99) / 1e3}


def bench_speed(models_: dict, table: ResponseTableSimulator, n: int) -> None:
    p = commands(np.random.default_rng(1), n)
    print(f"\n## Twin.step with the table simulator, {n} steps, one BLAS thread")
    print("| model | path | steps/s (wall) | steps per CPU-s | p50 us | p99 us |")
    print("|---|---|---|---|---|---|")
    for name, model in models_.items():
        for fast in (True, False):
            r = time_steps(Twin(model, table, THETA_DEG, fast=fast), p)
            print(f"| {name} | {'fast' if fast else 'model.step'} | {r['steps_per_s']:,.0f} | "
                  f"{r['steps_per_cpu_s']:,.0f} | {r['p50_us']:.1f} | {r['p99_us']:.1f} |")
    model = models_["ESN N=2065"]
    meas = table.tip_mm(p, THETA_DEG)
    r = time_steps(Twin(model, table, THETA_DEG), p, meas)
    print(f"| ESN N=2065 + measurement (2 alarm channels) | fast | {r['steps_per_s']:,.0f} | "
          f"{r['steps_per_cpu_s']:,.0f} | {r['p50_us']:.1f} | {r['p99_us']:.1f} |")
    tips = {}
    for name in ("ESN N=2065", "ESN N=2065 float32"):
        twin = Twin(models_[name], table, THETA_DEG)
        tips[name] = np.array([twin.step(q).model_mm for q in p])
    gap = np.abs(tips["ESN N=2065 float32"] - tips["ESN N=2065"]).max()
    print(f"(float32 vs float64 model, N=2065: max |tip difference| {gap:.2g} mm over {n} steps)")
    rng = np.random.default_rng(2)
    lat = []
    for _ in range(20000):
        a, b = rng.uniform(0.0, 0.6), THETA_DEG
        t0 = time.perf_counter_ns()
        table.tip_scalar(a, b)
        lat.append(time.perf_counter_ns() - t0)
    print(f"| table.tip_scalar alone | - | {1e9 / np.mean(lat):,.0f} | - | "
          f"{np.percentile(lat, 50) / 1e3:.1f} | {np.percentile(lat, 99) / 1e3:.1f} |")


def bench_trajectory(models_: dict, table: ResponseTableSimulator, fea: bool) -> None:
    p = commands(np.random.default_rng(3), SEQ_LEN, hold=1)
    print(f"\n## Time per trajectory ({SEQ_LEN} commands)")
    for name, model in models_.items():
        twin = Twin(model, table, THETA_DEG)
        t0 = time.perf_counter()
        for _ in range(50):
            twin.reset()
            for q in p:
                twin.step(q)
        per = (time.perf_counter() - t0) / 50
        print(f"- twin ({name} + table): {per * 1e3:.2f} ms per trajectory")
    if fea:
        from fea.presets import TPU_95A
        from fea.settings import SolverSettings
        from geometry import MeshSettings, SPADesign
        from twin.live import fea_tip_mm

        kw = {"design": SPADesign(theta_deg=THETA_DEG), "material": TPU_95A,
              "mesh_settings": MeshSettings(), "solver_settings": SolverSettings()}
        with threadpool_limits(os.cpu_count()):  # the FEA uses every core, as a worker does
            fea_tip_mm(0.05, **kw)  # mesh once (a worker meshes once too)
            t0 = time.perf_counter()
            try:
                fea_tip_mm(0.3, **kw)
            except RuntimeError as exc:
                print(f"- live FEA (default mesh): failed after "
                      f"{time.perf_counter() - t0:.0f} s: {exc}")
                return
        solve_s = time.perf_counter() - t0
        print(f"- live FEA (default mesh, P2/P1 u-p): {solve_s:.1f} s per command at 0.3 MPa, "
              f"{solve_s * SEQ_LEN:.0f} s per trajectory")


def bench_memory(models_: dict, table: ResponseTableSimulator, n: int) -> None:
    model = models_["ESN N=2065"]
    twin = Twin(model, table, THETA_DEG)
    p = commands(np.random.default_rng(4), 36_000)
    meas = table.tip_mm(p, THETA_DEG)
    proc = psutil.Process()
    gc.collect()
    samples = []
    t0 = time.perf_counter()
    for k in range(n):
        i = k % p.size
        if i == 0:
            samples.append(proc.memory_info().rss / 2**20)
            twin.start_sequence()
        twin.step(p[i], meas[i])
    samples.append(proc.memory_info().rss / 2**20)
    wall = time.perf_counter() - t0
    tracemalloc.start()
    twin.reset()
    for i in range(2000):
        twin.step(p[i], meas[i])
    base = tracemalloc.get_traced_memory()[0]
    for i in range(2000, 36_000):
        twin.step(p[i], meas[i])
    grown = tracemalloc.get_traced_memory()[0] - base
    tracemalloc.stop()
    print(f"\n## Memory over {n:,} steps ({n / 36_000:.1f} h at 10 Hz; took {wall:.0f} s)")
    print("- RSS MiB every 36 000 steps: " + ", ".join(f"{s:.1f}" for s in samples))
    print(f"- RSS change first -> last sample: {samples[-1] - samples[0]:+.2f} MiB")
    print(f"- tracemalloc: traced Python memory grew {grown / 1024:+.1f} KiB over 34 000 steps")


def bench_adaptation(steps: int) -> None:
    table = synthetic_table(p_max=0.75)  # softening by 15 % needs the table to 0.6 / 0.85
    X, Y = training_data(table)
    model = ESN(n_reservoir=100, sparsity=0.99, spectral_radius=0.9, ridge=1e-4,
                seed=123).fit(X, Y)
    p = commands(np.random.default_rng(5), steps)
    print(f"\n## Adaptation on a softening actuator ({steps} steps, softening to 15 %, noise "
          "0.05 mm), RMSE model - measurement over the last third, mm (x / y / z)")
    print("| readout | forgetting | RMSE x | RMSE y | RMSE z | us per adapting step |")
    print("|---|---|---|---|---|---|")
    for adapt, lam in ((False, 1.0), (True, 0.999), (True, 0.99)):
        act = DriftingActuator(table, THETA_DEG, max_softening=0.15, cycles_scale=150.0,
                               noise_mm=0.05, seed=6)
        twin = Twin(model, table, THETA_DEG, adapt=adapt, forgetting=lam)
        t0 = time.perf_counter()
        res = np.array([twin.step(q, act.measure(q)).residual_meas_mm for q in p])
        per_us = (time.perf_counter() - t0) / steps * 1e6
        rmse = np.sqrt(np.mean(res[-steps // 3:] ** 2, axis=0))
        label = "adapted (RLS)" if adapt else "frozen"
        print(f"| {label} | {lam if adapt else '-'} | {rmse[0]:.3f} | {rmse[1]:.3f} | "
              f"{rmse[2]:.3f} | {per_us:.0f} |")
    print(f"(final softening {act.softening:.3f}, {act.cycles:.0f} cycles)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--memory-steps", type=int, default=72_000)
    parser.add_argument("--adapt-steps", type=int, default=6_000)
    parser.add_argument("--fea", action="store_true", help="also time a direct FEA solve")
    parser.add_argument("--only-fea", action="store_true", help="time the FEA solve only")
    args = parser.parse_args()
    logging.disable(logging.WARNING)  # alarm messages would flood the output
    with threadpool_limits(1):
        table = shipped_table()
        models_ = models(table)
        if args.only_fea:
            bench_trajectory(models_, table, fea=True)
            return
        bench_speed(models_, table, args.steps)
        bench_trajectory(models_, table, args.fea)
        bench_memory(models_, table, args.memory_steps)
        bench_adaptation(args.adapt_steps)


if __name__ == "__main__":
    main()
