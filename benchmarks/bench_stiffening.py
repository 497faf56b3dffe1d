"""Why a 10 % stiffening is slow to find: the signal in the 20 steps after it, against what.

    .venv/bin/python benchmarks/bench_stiffening.py [--thetas 35:145:5] [--positions 150,200,250]

(SYNTHETIC: virtual-bench recordings.) The same model, spread, runs and injections as
``bench_alarms.py`` (its section 2). For every stiffening run, over the 20 steps after the
injection (steps the detector scores: a command in the spread's range, not a hold, not one of
a sequence's first 3 steps):

- the context: the command at the injection, the step of its sequence, the steps to the next
  sequence start;
- ``snr_camera``: the stiffening's own change of the tip (faulty - clean recording, the same
  camera noise) against the camera's noise, ``sqrt(sum |dtip|^2) / noise_mm``: what an exact
  model would see;
- ``z20``: the 20-step matched-filter estimate of the change of travel,
  ``g = -sum(d . e) / sum(d . d)`` (``d``: the bench's true displacement from rest, ``e``:
  model - measurement about the clean run's own line in pressure per axis), in units of the
  spread of the same estimate over every 20-step window of the clean runs at that angle
  (``--seeds`` camera seeds): what this model's own error leaves of the fault. A run is
  "detectable within 20 steps with this model" when ``z20`` exceeds the clean windows' 99.9 %
  quantile (pooled over the angles in those units): a fixed-window test at that level alarms
  in 0.1 % of the clean steps, the false-alarm target.

Then the control: the same detector (``twin.detect.ResidualDetector``, default settings) with
an exact model, the bench's noise-free truth, so the residual is the camera's noise (spread
from the camera residuals of the training split at 60 deg).
"""

from __future__ import annotations

import argparse
import logging

import numpy as np
import pandas as pd
from bench_alarms import MAX_DELAY, setup
from threadpoolctl import threadpool_limits

from studies.bench import BenchParams
from studies.bench_faults import bench_responder, bench_run, shipped_bench
from studies.sweep import parse_thetas
from twin import PredictiveSpread, Twin
from twin.detect import ResidualDetector
from twin.faults import Fault, inject
from twin.replay import replay

WINDOW = 20
_MEAS = ["x_mm", "y_mm", "z_mm"]
_TRUE = ["x_true_mm", "y_true_mm", "z_true_mm"]
_MODEL = ["model_x_mm", "model_y_mm", "model_z_mm"]


def _context(run: pd.DataFrame, spread: PredictiveSpread, max_repeats: int = 2) -> dict:
    """Per row: the sequence step, whether the detector's rules score it, the next start."""
    p = run["pressure_mpa"].to_numpy(dtype=float)
    seq_step = run.groupby("sequence_id", sort=False).cumcount().to_numpy()
    same = np.r_[False, p[1:] == p[:-1]]
    repeats = np.zeros(len(p), dtype=int)
    for i in np.flatnonzero(same):
        repeats[i] = repeats[i - 1] + 1
    lo, hi = spread.pressure_range_mpa
    scored = ((p >= lo) & (p <= hi) & (repeats <= max_repeats)
              & (seq_step >= len(spread.start_factor)))
    return {"p": p, "seq_step": seq_step, "scored": scored}


def _gain(e: np.ndarray, d: np.ndarray, rows: np.ndarray) -> float:
    """Matched-filter change of travel over ``rows`` (minus: less travel than the model)."""
    ok = rows & np.isfinite(e).all(axis=1)
    dd, ee = d[ok].ravel(), e[ok].ravel()
    return float(-(dd @ ee) / (dd @ dd))


def _residual(model, spread, table, theta, run) -> tuple[np.ndarray, pd.DataFrame]:
    """Model - measurement (n, 3) mm of a replay of ``run``, and the replay's log."""
    log = replay(Twin(model, table, theta, spread=spread), run, progress=False)
    return log[_MODEL].to_numpy() - run[_MEAS].to_numpy(dtype=float), log


def _line(e: np.ndarray, p: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Coefficients (2, 3) of the least-squares line a + b p per axis over ``rows``."""
    ok = rows & np.isfinite(e).all(axis=1)
    X = np.c_[np.ones(ok.sum()), p[ok]]
    return np.linalg.lstsq(X, e[ok], rcond=None)[0]


def clean_windows(model, spread, table, theta, index, seeds) -> np.ndarray:
    """The 20-step gain estimate of every window (after a 60-step warm-up) of clean runs."""
    _, interp = shipped_bench()
    rest = interp.tip_at(theta, [0.0])[0]
    out = []
    for s in range(seeds):
        run = bench_run(theta, seed=1000 + 100 * s + index)
        ctx = _context(run, spread)
        r, _ = _residual(model, spread, table, theta, run)
        e = r - np.c_[np.ones(len(r)), ctx["p"]] @ _line(r, ctx["p"], ctx["scored"])
        d = run[_TRUE].to_numpy(dtype=float) - rest
        for start in range(60, len(run) - WINDOW):
            rows = np.zeros(len(run), dtype=bool)
            rows[start:start + WINDOW] = True
            out.append(_gain(e, d, rows & ctx["scored"]))
    return np.array(out)


def stiffening_runs(model, spread, table, thetas, positions, seeds
                    ) -> tuple[pd.DataFrame, np.ndarray]:
    """One row per stiffening run (context, delay, snr_camera, the 20-step gains), and the
    clean windows' gain estimates of all angles, each in its angle's sd about its median."""
    _, interp = shipped_bench()
    noise = BenchParams().noise_mm
    rows, clean_z = [], []
    for i, theta in enumerate(thetas):
        g_clean = clean_windows(model, spread, table, theta, i, seeds)
        centre, sd = float(np.median(g_clean)), float(np.std(g_clean))
        run = bench_run(theta, seed=2000 + i)  # bench_alarms' fault runs
        ctx = _context(run, spread)
        r_clean, _ = _residual(model, spread, table, theta, run)
        ones_p = np.c_[np.ones(len(run)), ctx["p"]]
        line = _line(r_clean, ctx["p"], ctx["scored"])  # the normal before any fault
        d = run[_TRUE].to_numpy(dtype=float) - interp.tip_at(theta, [0.0])[0]
        starts = np.flatnonzero(ctx["seq_step"] == 0)
        for pos in positions:
            faulty = inject(run, Fault("stiffening", pos), bench_responder(theta))
            r, log = _residual(model, spread, table, theta, faulty)
            onset = np.flatnonzero(log["events"].str.contains("fault:measurement").to_numpy()
                                   & (np.arange(len(log)) >= pos))
            window = np.zeros(len(run), dtype=bool)
            window[pos:pos + WINDOW] = True
            window &= ctx["scored"]
            dtip = (faulty[_MEAS].to_numpy(dtype=float) - run[_MEAS].to_numpy(dtype=float))
            e = r - ones_p @ line
            later = starts[starts > pos]
            rows.append({
                "theta_deg": theta, "position": pos,
                "delay": int(onset[0] - pos) if onset.size else np.nan,
                "p_mpa": ctx["p"][pos], "seq_step": int(ctx["seq_step"][pos]),
                "to_next_start": int(later[0] - pos) if later.size else np.nan,
                "scored": int(window.sum()),
                "snr_camera": float(np.sqrt(np.nansum(dtip[window] ** 2)) / noise),
                "g_fault": _gain(e, d, window) - centre,
                "g_clean": _gain(r_clean - ones_p @ line, d, window) - centre,
                "clean_sd": sd,
            })
        clean_z.append((g_clean - centre) / sd)
    return pd.DataFrame(rows), np.concatenate(clean_z)


def exact_model(thetas, positions) -> tuple[list[float], int]:
    """Stiffening delays (NaN: not found) and clean-run fault onsets with an exact model."""
    train = bench_run(60.0, seed=3, split="train")
    spread = PredictiveSpread.from_residuals(
        train[_TRUE].to_numpy() - train[_MEAS].to_numpy(), train["pressure_mpa"].to_numpy(),
        train.groupby("sequence_id").cumcount().to_numpy())

    def onsets(run, truth):
        det = ResidualDetector("measurement", spread, nan_is_dropout=True)
        p, k = run["pressure_mpa"].to_numpy(), run.groupby("sequence_id").cumcount().to_numpy()
        meas = run[_MEAS].to_numpy(dtype=float)
        return [e.step for j in range(len(run))
                for e in det.check(j, truth[j] - meas[j], p[j], int(k[j]), truth[j])
                if e.kind == "fault"]

    delays, false = [], 0
    for i, theta in enumerate(thetas):
        run = bench_run(theta, seed=2000 + i)
        truth = run[_TRUE].to_numpy(dtype=float)  # the actuator as built: the exact model
        false += len(onsets(run, truth))
        for pos in positions:
            found = [s for s in onsets(inject(run, Fault("stiffening", pos),
                                              bench_responder(theta)), truth) if s >= pos]
            delays.append(found[0] - pos if found else np.nan)
    return delays, false


def _fmt(values, digits: int = 1) -> str:
    v = np.asarray(values, dtype=float)
    return " / ".join(f"{x:.{digits}f}" for x in (np.nanmin(v), np.nanmedian(v), np.nanmax(v)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--thetas", default="35:145:5")
    parser.add_argument("--positions", default="150,200,250")
    parser.add_argument("--seeds", type=int, default=3, help="clean camera seeds per angle")
    args = parser.parse_args()
    logging.disable(logging.WARNING)
    thetas = parse_thetas(args.thetas)
    positions = [int(p) for p in args.positions.split(",")]
    with threadpool_limits(1):
        model, spread, table, _ = setup()
        df, clean_z = stiffening_runs(model, spread, table, thetas, positions, args.seeds)
        exact, exact_false = exact_model(thetas, positions)
    q999 = float(np.quantile(np.abs(clean_z), 0.999))
    df["z20"] = -df["g_fault"] / df["clean_sd"]
    df["detectable"] = df["z20"] > q999
    fast = df["delay"] <= MAX_DELAY
    print(f"clean 20-step windows: gain estimate sd {_fmt(df['clean_sd'], 3)} (min / median / max "
          f"over angles); |z| 99.9 % quantile pooled: {q999:.2f}\n")
    print("| injection | command at it (MPa) | step of its sequence | steps to the next start | "
          "scored of 20 | snr_camera min / median / max | fault gain seen (of 0.091) median | "
          "model's own gain there median | z20 min / median / max | detectable | within 20 "
          "steps now | delay median / max |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for pos, g in df.groupby("position"):
        print(f"| step {pos} | {g['p_mpa'].iloc[0]:.2f} | {g['seq_step'].iloc[0]} | "
              f"{g['to_next_start'].iloc[0]} | {g['scored'].median():.0f} | "
              f"{_fmt(g['snr_camera'])} | {-g['g_fault'].median():.3f} | "
              f"{-g['g_clean'].median():+.3f} | {_fmt(g['z20'])} | "
              f"{int(g['detectable'].sum())} / {len(g)} | {int((g['delay'] <= MAX_DELAY).sum())}"
              f" / {len(g)} | {g['delay'].median():.0f} / {g['delay'].max():.0f} |")
    det = df["detectable"]
    print(f"\nwithin {MAX_DELAY} steps: all runs {int(fast.sum())} / {len(df)}; runs detectable "
          f"with this model {int((fast & det).sum())} / {int(det.sum())}; the others "
          f"{int((fast & ~det).sum())} / {int((~det).sum())}")
    ex = np.array(exact, dtype=float)
    print(f"exact model (camera noise only), same detector: within {MAX_DELAY} steps "
          f"{int((ex <= MAX_DELAY).sum())} / {len(ex)}, delay median {np.nanmedian(ex):.0f}, "
          f"max {np.nanmax(ex):.0f}; fault onsets on the clean runs {exact_false}")
    slow = df[~fast].sort_values(["position", "theta_deg"])
    print("\nruns slower than 20 steps: " + ", ".join(
        f"{t:g} deg @ {p} ({d:.0f}, z20 {z:.1f})" for t, p, d, z in
        slow[["theta_deg", "position", "delay", "z20"]].itertuples(index=False)))


if __name__ == "__main__":
    main()
