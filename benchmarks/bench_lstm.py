"""Training time of the study's LSTM protocol A against a batched configuration.

Paper configuration: one LSTM(512) + dense per axis, look-back 5, Adam lr 0.01, batch size 1,
500 epochs. 500 epochs at batch 1 do not fit on the shared machine, so it runs a few epochs,
records the time per epoch and the held-out RMSE after each one, and the 500-epoch time is
EXTRAPOLATED (mean epoch time x 500). The batched configuration (batch 64, lr 3e-3, early
stopping on 20 % of the training sequences) is trained to convergence. Both see the same
seeded synthetic paper-sized dataset: 52 sequences, 1128 steps, 36 / 16 split (794 / 334
steps), u = [pressure_mpa, theta_rad], y = [x_mm, y_mm, z_mm], irregular hold times, and a
response with memory (a fast lag and a slow creep state). The RMSEs are on the 16 held-out
sequences, in mm, at the original step times, one-step-ahead (protocol A, true past outputs)
and closed loop (A-free).

Run:  .venv/bin/python benchmarks/bench_lstm.py [--paper-epochs 5] [--threads 1]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from esn.lstm import LSTMRegressor
from esn.lstm_data import uniform_grid
from esn.metrics import rmse

ANGLES_DEG = (35.0, 60.0, 120.0, 145.0)
TRAIN_LENGTHS = [22] * 34 + [23] * 2  # 794 steps
TEST_LENGTHS = [21] * 14 + [20] * 2  # 334 steps


def synthetic_dataset(
    seed: int = 0,
) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]]:
    """Paper-sized sequences: inputs (T, 2) [MPa, rad], outputs (T, 3) mm, times (T,) s.

    Pressure p(n) ~ U(0.1, 0.6) MPa is held for h(n) ~ U(1, 6) s and the tip is recorded at
    the end of the hold. Bending follows a fast lag (tau 1.5 s) and a slow creep (tau 20 s)
    of the pressure; the tip of a 100 mm constant-curvature beam bends in a plane tilted by
    theta (theta and 180 deg - theta: x, z equal, y opposite), plus 0.2 mm noise.
    """
    rng = np.random.default_rng(seed)
    xs, ys, ts = [], [], []
    for i, n_steps in enumerate(TRAIN_LENGTHS + TEST_LENGTHS):
        theta = np.deg2rad(ANGLES_DEG[i % len(ANGLES_DEG)])
        p = rng.uniform(0.1, 0.6, n_steps)
        hold = rng.uniform(1.0, 6.0, n_steps)
        fast = slow = 0.0
        out = np.empty((n_steps, 3))
        for n in range(n_steps):
            fast = p[n] + (fast - p[n]) * np.exp(-hold[n] / 1.5)
            slow = p[n] + (slow - p[n]) * np.exp(-hold[n] / 20.0)
            phi = 2.2 * fast + 0.8 * slow + 1e-9  # bend angle, rad
            r = 100.0 * (1.0 - np.cos(phi)) / phi
            out[n] = [100.0 * np.sin(phi) / phi, r * np.cos(theta), r * np.sin(theta)]
        out += rng.normal(0.0, 0.2, out.shape)
        xs.append(np.column_stack([p, np.full(n_steps, theta)]))
        ys.append(out)
        ts.append(np.cumsum(hold))
    return xs, ys, ts


def held_out_rmse(model: LSTMRegressor, xs, ys, ts) -> dict[str, list[float]]:
    """Per-axis RMSE (mm) one-step-ahead (A) and closed loop (A-free)."""
    protocol = model.protocol
    a = rmse(ys, model.set_params(protocol="A").predict(xs, ts, y_true_past=ys))
    free = rmse(ys, model.set_params(protocol="A-free").predict(xs, ts))
    model.set_params(protocol=protocol)
    return {"A": a.round(3).tolist(), "A-free": free.round(3).tolist()}


def train_timed(model: LSTMRegressor, train, test, *, every: int) -> dict:
    """Fit, timing the epochs without the held-out evaluation done by the callback."""
    marks = {"train_s": 0.0, "cpu_s": 0.0, "trajectory": []}
    clock = {"wall": time.perf_counter(), "cpu": time.process_time()}

    def callback(epoch: int, logs: dict) -> None:
        marks["train_s"] += time.perf_counter() - clock["wall"]
        marks["cpu_s"] += time.process_time() - clock["cpu"]
        if (epoch + 1) % every == 0:
            marks["trajectory"].append(
                {
                    "epoch": epoch + 1,
                    "train_s": round(marks["train_s"], 1),
                    **logs,
                    **held_out_rmse(model, *test),
                }
            )
        clock["wall"], clock["cpu"] = time.perf_counter(), time.process_time()

    model.fit(*train, callback=callback)
    marks["epochs_run"] = len(model.history_["train_loss"])
    marks["best_epoch"] = model.best_epoch_
    marks["final"] = held_out_rmse(model, *test)
    return marks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--paper-epochs", type=int, default=5, help="epochs actually run")
    parser.add_argument("--batched-epochs", type=int, default=400, help="max epochs, batched")
    parser.add_argument("--batch-size", type=int, default=64)
    parser.add_argument("--lr", type=float, default=3e-3, help="batched learning rate")
    parser.add_argument("--dt", type=float, default=1.0, help="grid spacing, s")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (1 or 2)")
    parser.add_argument("--json", help="also write the results here")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    xs, ys, ts = synthetic_dataset()
    n = len(TRAIN_LENGTHS)
    train, test = (xs[:n], ys[:n], ts[:n]), (xs[n:], ys[n:], ts[n:])
    common = {"dt_s": args.dt, "n_threads": args.threads, "seed": 0}

    batched = LSTMRegressor(
        "A",
        batch_size=args.batch_size,
        learning_rate=args.lr,
        epochs=args.batched_epochs,
        validation_fraction=0.2,
        patience=30,
        **common,
    )
    res_b = train_timed(batched, train, test, every=25)
    paper = LSTMRegressor("A", epochs=args.paper_epochs, **common)  # lr 0.01, batch 1, 512
    res_p = train_timed(paper, train, test, every=1)

    n_grid = sum(len(uniform_grid(t, args.dt)) for t in train[2])
    per_epoch = res_p["train_s"] / res_p["epochs_run"]
    extrapolated = 500 * per_epoch
    summary = {
        "threads": args.threads,
        "dt_s": args.dt,
        "train_grid_samples": n_grid,
        "paper": {
            **res_p,
            "s_per_epoch": round(per_epoch, 2),
            "extrapolated_500_epoch_s": round(extrapolated, 0),
        },
        "batched": res_b,
        "time_ratio_paper500_over_batched": round(extrapolated / res_b["train_s"], 1),
    }
    print(json.dumps(summary, indent=1, default=float))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(summary, f, indent=1, default=float)


if __name__ == "__main__":
    main()
