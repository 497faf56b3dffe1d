"""Calibrated FEA against the bench truth at the 19 unseen angles, side by side, both profiles.

For each bench profile (the shipped ``studies/data/bench.parquet`` and ``bench_hard.parquet``,
both SYNTHETIC): calibrate the material on the train split's recordings at the four printed
angles (:func:`studies.calibration.calibrate`), then score the tip positions of every test
sequence at the 19 angles never printed (40..140 deg without 60 and 120) against the bench's
noise-free truth there (each unseen angle its own print on the hard profile), pooled:

- ``nominal FEA``: the nominal curves at the commanded pressure (the reference gap);
- ``calibrated, scale``: every constant and K times s (no FEA solve);
- ``calibrated, scale + nonlinear`` (``--nonlinear``): also the second-order ratio, by FEA
  solves at the printed angles and then at all 23 angles (cached in ``.cache/fea-curves``);
- ``static floor``: the best ANY static map tip(theta, p) could do: at each unseen angle and
  commanded pressure the mean of the truth itself (an oracle that knows each unseen print). What
  is left is the dynamics a quasi-static FEA cannot hold (hysteresis, settling, creep, Mullins).

"closes" is ``1 - RMSE / RMSE(nominal)`` per axis and for the 3D distance; "of closable" is
the same over the gap the static floor leaves, ``(nominal - model) / (nominal - floor)``.

    .venv/bin/python benchmarks/bench_calibration.py               # scale only, seconds
    .venv/bin/python benchmarks/bench_calibration.py --nonlinear --profiles hard \
        --thetas 50,75,90,105,130     # FEA solves: 3 ratios x 4 printed angles + 5

Prints a Markdown report (a section of benchmarks/RESULTS.md).
"""

from __future__ import annotations

import argparse
import datetime
import logging
import platform
import time

import numpy as np
import pandas as pd

from fea.presets import TPU_95A
from studies.bench import bench_settings, bench_truth
from studies.bench_params import PRINTED_THETAS_DEG
from studies.calibration import calibrate, position_rmse
from studies.schema import read_dataset
from studies.shipped import bench_curves, bench_dataset_path

AXES = ("x", "y", "z", "3d")


def unseen_angles(interp, only: list[float] | None = None) -> list[float]:
    """The curves' angles that were not printed (or the ones of ``only``)."""
    return [float(t) for t in interp.thetas
            if t not in PRINTED_THETAS_DEG and (only is None or t in only)]


def unseen_truth(df: pd.DataFrame, meta: dict, interp, thetas: list[float]
                 ) -> list[tuple[float, pd.DataFrame, np.ndarray]]:
    """``(theta, test sequence, truth (n, 3) mm)`` at every angle of ``thetas``."""
    params, effects, seed = bench_settings(meta)
    test = df[df["split"] == "test"].sort_values(["sequence_id", "step"])
    out = []
    for theta in thetas:
        for _, g in test.groupby("sequence_id", sort=True):
            out.append((float(theta), g, bench_truth(interp, theta, g["pressure_mpa"],
                                                     g["hold_s"], params, profile=effects,
                                                     seed=seed)))
    return out


def score(curves, cases) -> dict[str, float]:
    """Pooled RMSE per axis and 3D (mm) of ``curves.tip_at`` against the truth."""
    return position_rmse(np.vstack([curves.tip_at(t, g["pressure_mpa"].to_numpy()) - truth
                                    for t, g, truth in cases]))


def static_floor(cases) -> dict[str, float]:
    """RMSE (mm) of the per-angle, per-pressure mean of the truth (the best static map)."""
    frames = [pd.DataFrame(truth, columns=["x", "y", "z"]).assign(
        theta=t, p=np.round(g["pressure_mpa"].to_numpy(), 6)) for t, g, truth in cases]
    table = pd.concat(frames, ignore_index=True)
    mean = table.groupby(["theta", "p"])[["x", "y", "z"]].transform("mean")
    return position_rmse((table[["x", "y", "z"]] - mean).to_numpy())


def run_profile(profile: str, nonlinear: bool, workers: int, only: list[float] | None
                ) -> tuple[list[dict], list[str]]:
    path = bench_dataset_path(profile)
    df, meta = read_dataset(path)
    interp = bench_curves(meta, path)
    train = df[df["split"] == "train"]
    thetas = unseen_angles(interp, only)
    cases = unseen_truth(df, meta, interp, thetas)
    final = sorted(set(PRINTED_THETAS_DEG) | set(thetas))
    rows = [{"model": "nominal FEA", **score(interp, cases), "solves": 0, "time_s": 0.0}]
    notes = []
    param_sets = [("scale",)] + ([("scale", "nonlinear")] if nonlinear else [])
    for params in param_sets:
        executor = None
        if workers > 1:
            from concurrent.futures import ProcessPoolExecutor
            executor = ProcessPoolExecutor(workers)
        t0 = time.perf_counter()
        try:
            cal = calibrate(train, interp, TPU_95A, params, executor=executor,
                            final_thetas=final)
        finally:
            if executor is not None:
                executor.shutdown()
        wall = time.perf_counter() - t0
        rows.append({"model": f"calibrated, {' + '.join(params)}", **score(cal.curves, cases),
                     "solves": cal.n_solves, "time_s": wall})
        c = cal.material.to_dict()
        notes.append(f"{profile}, {' + '.join(params)}: scale {cal.scale:.4f}, ratio "
                     f"{cal.ratio:.4f}; c10 {c['c10_pa'] / 1e6:.5g}, c01 {c['c01_pa'] / 1e6:.5g}, "
                     f"c20 {c['c20_pa'] / 1e6:.4g}, c11 {c['c11_pa'] / 1e6:.4g}, c02 "
                     f"{c['c02_pa'] / 1e6:.4g}, K {c['bulk_modulus_pa'] / 1e6:.5g} MPa; "
                     f"residual at the printed angles x/y/z/3d "
                     + " / ".join(f"{cal.residual_mm[a]:.3f}" for a in AXES)
                     + f" mm on {cal.n_rows} settled samples (nominal "
                     + " / ".join(f"{cal.nominal_residual_mm[a]:.3f}" for a in AXES) + ")")
    rows.append({"model": "static floor (oracle)", **static_floor(cases), "solves": None,
                 "time_s": None})
    for r in rows:
        r["profile"] = profile
        r["n_angles"] = len(thetas)
    return rows, notes


def report(rows: list[dict], notes: list[str], args: argparse.Namespace) -> str:
    lines = [f"date {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, "
             f"{platform.node()}, python {platform.python_version()}", ""]
    for profile in dict.fromkeys(r["profile"] for r in rows):
        part = [r for r in rows if r["profile"] == profile]
        nominal = part[0]
        floor = part[-1]
        lines += [f"**{profile} profile** (RMSE mm at {part[0]['n_angles']} unseen angles, 16 "
                  "test sequences each, against bench truth)", "",
                  "| model | x | y | z | 3D | closes x / y / z / 3D | of closable 3D | "
                  "FEA solves | time s |", "|---|---|---|---|---|---|---|---|---|"]
        for r in part:
            closes = " / ".join(f"{100 * (1 - r[a] / nominal[a]):.0f} %" for a in AXES)
            closable = (nominal["3d"] - r["3d"]) / (nominal["3d"] - floor["3d"])
            lines.append(f"| {r['model']} | " + " | ".join(f"{r[a]:.3f}" for a in AXES)
                         + f" | {closes} | {100 * closable:.0f} % | "
                         + ("-" if r["solves"] is None else str(r["solves"])) + " | "
                         + ("-" if r["time_s"] is None else f"{r['time_s']:.1f}") + " |")
        lines.append("")
    lines += [f"- {n}" for n in notes]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profiles", default="default,hard")
    parser.add_argument("--nonlinear", action="store_true",
                        help="also the 2-parameter calibration (FEA solves, cached)")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--thetas", default=None,
                        help="score at these unseen angles only, deg (comma list; default all "
                             "19): the 2-parameter curves are solved at them")
    args = parser.parse_args()
    only = None if args.thetas is None else [float(t) for t in args.thetas.split(",")]
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    rows, notes = [], []
    for profile in args.profiles.split(","):
        r, n = run_profile(profile, args.nonlinear, args.workers, only)
        rows += r
        notes += n
    print(report(rows, notes, args))


if __name__ == "__main__":
    main()
