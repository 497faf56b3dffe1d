"""ESN benchmark: esn.ESN against reservoirpy 0.4.2 on a paper-sized dataset.

Same data and hyperparameters. Accuracy is compared with the *same weight matrices* (ours
handed to reservoirpy's Reservoir), so differences can only come from the implementations,
and also with reservoirpy drawing its own weights from the same distributions. Times cover
fit + predict from the hyperparameters (each library draws and rescales its own weights),
measured side by side in one process, alternating, best of ``--repeats``, with BLAS limited
to one thread (threadpoolctl) for both.

    .venv/bin/python benchmarks/bench_esn.py            # full run (several minutes)
    .venv/bin/python benchmarks/bench_esn.py --quick    # N = 100 only, no N = 10 000

Prints a Markdown report (the ``## ESN`` section of benchmarks/RESULTS.md).
"""

from __future__ import annotations

import argparse
import datetime
import platform
import time

import numpy as np
import reservoirpy
from reservoirpy import mat_gen
from reservoirpy.nodes import Reservoir, Ridge
from threadpoolctl import threadpool_limits

from esn import ESN, nrmse

N_SEQ, N_STEPS, N_TRAIN = 52, 1128, 36  # the SPA study: 52 sequences, 1128 steps, 36 train
THETAS_DEG = (35.0, 60.0, 120.0, 145.0)


def paper_sized_dataset(seed: int = 0) -> tuple[list, list]:
    """52 sequences (1128 steps in all) of irregular pressure steps -> tip position (m).

    Inputs u = [pressure_mpa, theta_rad]; outputs [x, y, z] in metres from a bending model
    with memory: a creep-like lag of p^1.3 plus a slower relaxation, theta setting the
    bending direction.
    """
    rng = np.random.default_rng(seed)
    cuts = np.sort(rng.choice(np.arange(1, N_STEPS), N_SEQ - 1, replace=False))
    lengths = np.diff(np.r_[0, cuts, N_STEPS])
    X, Y = [], []
    for k, n in enumerate(lengths):
        theta = np.deg2rad(THETAS_DEG[k % 4])
        p = rng.uniform(0.1, 0.6, n)
        fast = slow = 0.0
        rows = []
        for pn in p:
            fast += 0.35 * (pn**1.3 - fast)
            slow += 0.08 * (pn - slow)
            bend = 2.0 * fast + 0.6 * slow
            rows.append((0.1 * np.sin(bend) / bend if bend else 0.1,
                         0.03 * np.cos(theta) * bend,
                         0.1 * (1.0 - np.cos(bend)) / bend * np.sin(theta) if bend else 0.0))
        X.append(np.column_stack([p, np.full(n, theta)]))
        Y.append(np.array(rows))
    return X, Y


def rpy_twin(model: ESN) -> reservoirpy.ESN:
    """A reservoirpy ESN with exactly the weights of a fitted ``esn.ESN``."""
    feedback = model.W_fb_ is not None
    w_in = np.hstack([model.W_in_, model.W_fb_]) if feedback else model.W_in_
    res = Reservoir(W=model.W_, Win=w_in, bias=0.0, lr=model.leak_rate)
    return reservoirpy.ESN(reservoir=res, readout=Ridge(ridge=model.ridge, fit_bias=False),
                           feedback=feedback, input_to_readout=True)


def rpy_own(n: int, params: dict, n_in: int, n_out: int) -> reservoirpy.ESN:
    """A reservoirpy ESN drawing its own weights from the same hyperparameters and the same
    distributions (uniform(-1, 1) W with connectivity 1 - sparsity rescaled to the spectral
    radius; dense uniform input and feedback weights scaled per column)."""
    fb = params.get("feedback_scaling", 0.0)
    scaling = np.r_[np.full(n_in, params.get("input_scaling", 1.0)), np.full(n_out * bool(fb), fb)]
    res = Reservoir(units=n, sr=params["spectral_radius"], rc_connectivity=1 - params["sparsity"],
                    input_connectivity=1.0, input_scaling=scaling, W=mat_gen.uniform,
                    Win=mat_gen.uniform, bias=0.0, lr=params.get("leak_rate", 1.0),
                    seed=params["seed"])
    return reservoirpy.ESN(reservoir=res, readout=Ridge(ridge=params["ridge"], fit_bias=False),
                           feedback=bool(fb), input_to_readout=True)


def timed(fn, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def compare(n: int, params: dict, data, repeats: int) -> dict:
    """Accuracy with shared weights; time from hyperparameters (each library draws its own)."""
    X, Y = data
    Xtr, Ytr, Xte, Yte = X[:N_TRAIN], Y[:N_TRAIN], X[N_TRAIN:], Y[N_TRAIN:]

    def run_ours():
        m = ESN(n_reservoir=n, **params).fit(Xtr, Ytr)
        return m, m.predict(Xte)

    def run_rpy(model):
        model.fit(Xtr, Ytr)
        model.reset()  # every test sequence from the zero state, like ours
        return model.run(Xte)

    t_ours, t_rpy = [], []
    for _ in range(repeats):  # alternate so background load hits both alike
        t0 = time.perf_counter()
        ours, p_ours = run_ours()
        t_ours.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        p_own = run_rpy(rpy_own(n, params, Xtr[0].shape[1], Ytr[0].shape[1]))
        t_rpy.append(time.perf_counter() - t0)
    p_shared = run_rpy(rpy_twin(ours))
    return dict(n=n, e_ours=nrmse(Yte, p_ours), e_rpy=nrmse(Yte, p_shared),
                e_own=nrmse(Yte, p_own), t_ours=min(t_ours), t_rpy=min(t_rpy),
                max_pred_diff=max(np.abs(a - b).max()
                                  for a, b in zip(p_ours, p_shared, strict=True)))


def step_latency(n: int, n_steps: int, data) -> dict:
    X, Y = data
    m = ESN(n_reservoir=n, sparsity=0.999, spectral_radius=0.5, feedback_scaling=1.0,
            ridge=1e-6, seed=123).fit(X[:N_TRAIN], Y[:N_TRAIN])
    U = np.concatenate(X)
    U = np.tile(U, (n_steps // len(U) + 1, 1))[:n_steps]
    state = m.initial_state()
    lat = np.empty(n_steps)
    t_start = time.perf_counter()
    for i in range(n_steps):
        t0 = time.perf_counter_ns()
        state, _ = m.step(state, U[i])
        lat[i] = time.perf_counter_ns() - t0
    total = time.perf_counter() - t_start
    # reservoirpy's step on the same model (for the ratio)
    r = rpy_twin(m)
    r.fit(X[:N_TRAIN], Y[:N_TRAIN])
    r.reset()
    k = min(n_steps, 3000)
    t0 = time.perf_counter()
    for i in range(k):
        r.step(U[i])
    t_rpy = (time.perf_counter() - t0) / k
    return dict(n=n, steps_per_s=n_steps / total, p50_us=np.percentile(lat, 50) / 1e3,
                p99_us=np.percentile(lat, 99) / 1e3, rpy_step_us=t_rpy * 1e6,
                ours_step_us=total / n_steps * 1e6)


def fit_10k(data, with_rpy: bool) -> dict:
    X, Y = data
    params = dict(spectral_radius=0.95, sparsity=0.97, ridge=0.1, seed=42)
    t0 = time.perf_counter()
    m = ESN(n_reservoir=10_000, **params).fit(X[:N_TRAIN], Y[:N_TRAIN])
    t_ours = time.perf_counter() - t0
    out = dict(t_ours=t_ours, t_rpy=None,
               train=nrmse(Y[:N_TRAIN], m.predict(X[:N_TRAIN])),
               test=nrmse(Y[N_TRAIN:], m.predict(X[N_TRAIN:])))
    if with_rpy:  # from the hyperparameters too: reservoirpy draws and rescales its own W
        t0 = time.perf_counter()
        rpy_own(10_000, params, X[0].shape[1], Y[0].shape[1]).fit(X[:N_TRAIN], Y[:N_TRAIN])
        out["t_rpy"] = time.perf_counter() - t0
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N = 100 only, no N = 10 000")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--step-steps", type=int, default=20_000)
    ap.add_argument("--rpy-10k", action="store_true", help="also time reservoirpy at N=10 000")
    args = ap.parse_args()
    data = paper_sized_dataset()
    sizes = (100,) if args.quick else (100, 1000, 2065)
    configs = {
        "input only": dict(spectral_radius=0.95, sparsity=0.97, ridge=1e-6, seed=42),
        "feedback 0.3": dict(spectral_radius=0.95, sparsity=0.97, ridge=1e-3, seed=42,
                             feedback_scaling=0.3),
        "Table-1 x (sparsity 0.999, fb 1)": dict(spectral_radius=0.5, sparsity=0.999,
                                                  ridge=10.0, feedback_scaling=1.0, seed=123),
    }
    lengths = [len(x) for x in data[0]]
    print(f"## ESN (esn.ESN vs reservoirpy {reservoirpy.__version__})\n")
    print(f"Date {datetime.date.today()}, {platform.processor() or platform.machine()}, "
          "BLAS 1 thread (threadpoolctl), 2 cores shared with other jobs.  ")
    print(f"Data: synthetic paper-sized set, {len(lengths)} sequences, {sum(lengths)} steps "
          f"({min(lengths)}..{max(lengths)} per sequence), 2 inputs, 3 outputs; "
          f"{N_TRAIN} train / {len(lengths) - N_TRAIN} test sequences. Same weights in both "
          "libraries for the accuracy columns; the timed runs start from the hyperparameters "
          "(each library draws its own weights, incl. the spectral-radius rescaling). "
          f"Time = fit + predict, best of {args.repeats}, alternating.\n")
    print("| config | N | NRMSE x/y/z ours | reservoirpy, same weights | max pred diff | "
          "reservoirpy, own weights | t ours (s) | t reservoirpy (s) | speed-up |")
    print("|---|---|---|---|---|---|---|---|---|", flush=True)
    with threadpool_limits(1):
        for name, p in configs.items():
            for n in sizes:
                r = compare(n, p, data, args.repeats)
                e = ["/".join(f"{v:.4f}" for v in r[k]) for k in ("e_ours", "e_rpy", "e_own")]
                print(f"| {name} | {n} | {e[0]} | {e[1]} | {r['max_pred_diff']:.1e} | {e[2]} | "
                      f"{r['t_ours']:.3f} | {r['t_rpy']:.3f} | {r['t_rpy'] / r['t_ours']:.1f}x |",
                      flush=True)
        print("\nstep() (free-running, feedback, sparsity 0.999), one call per time step:\n")
        print("| N | steps/s | p50 (us) | p99 (us) | reservoirpy step (us) | speed-up |")
        print("|---|---|---|---|---|---|", flush=True)
        for n in (100, 2065):
            st = step_latency(n, args.step_steps, data)
            print(f"| {n} | {st['steps_per_s']:.0f} | {st['p50_us']:.1f} | {st['p99_us']:.1f} | "
                  f"{st['rpy_step_us']:.1f} | {st['rpy_step_us'] / st['ours_step_us']:.1f}x |",
                  flush=True)
        if not args.quick:
            big = fit_10k(data, args.rpy_10k)
            extra = f", reservoirpy {big['t_rpy']:.1f} s" if big["t_rpy"] is not None else ""
            tr = "/".join(f"{v:.2e}" for v in big["train"])
            te = "/".join(f"{v:.3f}" for v in big["test"])
            print(f"\nN = 10 000 (sr 0.95, sparsity 0.97, ridge 0.1): fit {big['t_ours']:.1f} s"
                  f"{extra}; train NRMSE {tr}, test NRMSE {te}.")


if __name__ == "__main__":
    main()
