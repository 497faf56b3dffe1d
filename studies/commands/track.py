"""``spatwin track``: the pressure sequence that makes the tip follow a target path.

The target is a CSV with ``time_s, x_mm, y_mm, z_mm`` (and optionally ``hold_s``): one command
step per row, the position wanted at the end of that step's hold (holds default to the time to
the next row; the last row holds the median). ``--method mpc`` optimises the pressures through
the forward model ``--model`` over a receding horizon; ``--method inverse-esn`` runs an ESN
trained tip -> pressure on a bench dataset (default the shipped one, SYNTHETIC). Both stay in
the valve's limits (``--pressure-range``, ``--slew``). The commands are then run through the
virtual bench (the synthetic "real" actuator) and the tracking RMSE against the target is
reported; ``--out`` gets the commands, the target and the bench's tip.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from studies.commands._args import positive_float, theta_deg

NAME = "track"
HELP = "pressure sequence for a target tip path (model-based or inverse ESN), bench-scored"

_PATH_COLUMNS = ("time_s", "x_mm", "y_mm", "z_mm")
_XYZ = ("x_mm", "y_mm", "z_mm")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--theta", type=theta_deg, required=True, help="actuator angle, deg")
    parser.add_argument("--target", type=Path, required=True,
                        help="target path CSV: time_s, x_mm, y_mm, z_mm [, hold_s]")
    parser.add_argument("--method", choices=("mpc", "inverse-esn"), default="mpc",
                        help="model-based receding horizon (default) or inverse ESN")
    parser.add_argument("--model", type=Path, default=None,
                        help="forward model (.npz, inputs [pressure_mpa, theta_rad]); "
                             "required for --method mpc")
    parser.add_argument("--horizon", type=int, default=2, help="mpc look-ahead, steps")
    parser.add_argument("--pressure-range", default="0.1:0.6", help="valve limits LO:HI, MPa")
    parser.add_argument("--slew", type=positive_float, default=None,
                        help="largest pressure change per step, MPa (default none)")
    parser.add_argument("--data", type=Path, default=None,
                        help="bench dataset to train the inverse ESN on (default the shipped "
                             "synthetic one, its train split)")
    parser.add_argument("--out", type=Path, default=Path("out/track.csv"),
                        help="commands CSV (default out/track.csv)")


def read_path(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(times_s (T,), holds_s (T,), target_mm (T, 3))`` of a target path CSV."""
    import pandas as pd

    from twin.inverse import InverseInputError

    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such target path CSV")
    frame = pd.read_csv(path)
    missing = [c for c in _PATH_COLUMNS if c not in frame.columns]
    if missing:
        raise InverseInputError(f"{path}: missing column(s) {missing}; need {list(_PATH_COLUMNS)}"
                                " (+ optional hold_s)")
    cols = list(_PATH_COLUMNS) + (["hold_s"] if "hold_s" in frame.columns else [])
    values = frame[cols].apply(pd.to_numeric, errors="coerce").to_numpy(dtype=float)
    bad = np.argwhere(~np.isfinite(values))
    if bad.size:
        row, col = bad[0]
        raise InverseInputError(f"{path}: row {row}, column {cols[col]}: not a finite number")
    times = values[:, 0]
    if len(times) < 2 or np.any(np.diff(times) <= 0):
        raise InverseInputError(f"{path}: time_s must increase strictly over >= 2 rows")
    if "hold_s" in cols:
        holds = values[:, 4]
        if np.any(holds <= 0):
            raise InverseInputError(f"{path}: hold_s must be > 0")
    else:
        gaps = np.diff(times)
        holds = np.append(gaps, np.median(gaps))
    return times, holds, values[:, 1:4]


def bench_tip_mm(theta_deg: float, pressures_mpa: np.ndarray, holds_s: np.ndarray,
                 dataset: Path | None = None) -> np.ndarray:
    """True tip (T, 3) mm of the virtual bench (SYNTHETIC) under commands from rest.

    The bench parameters and nominal curves are those of ``dataset`` (default the shipped
    bench dataset).
    """
    from studies.bench import BenchParams, bench_truth
    from studies.curves import AngleInterpolatedCurves
    from studies.schema import read_dataset
    from studies.shipped import bench_curves_path, bench_dataset_path, read_curves_table

    dataset = dataset or bench_dataset_path()
    _, meta = read_dataset(dataset)
    curves = bench_curves_path(meta, dataset)
    if curves is None or "bench_params" not in meta:
        raise ValueError(f"{dataset}: not a bench dataset with its curves file beside it")
    interp = AngleInterpolatedCurves(read_curves_table(curves))
    return bench_truth(interp, theta_deg, pressures_mpa, holds_s,
                       BenchParams(**meta["bench_params"]))


def fit_inverse_esn(dataset: Path | None = None, **params):
    """:class:`twin.track.InverseESN` fitted on a bench dataset's train split (recorded tips
    -> commanded pressures); ``params`` go to the InverseESN."""
    from studies.schema import read_dataset
    from studies.shipped import bench_dataset_path
    from twin.track import InverseESN

    df, _ = read_dataset(dataset or bench_dataset_path())
    if "split" in df.columns:
        df = df[df["split"] == "train"]
    groups = [g.sort_values("step") for _, g in df.groupby("sequence_id")]
    return InverseESN(**params).fit([g[list(_XYZ)].to_numpy() for g in groups],
                                    [float(g["theta_deg"].iloc[0]) for g in groups],
                                    [g["pressure_mpa"].to_numpy() for g in groups])


def run(args: argparse.Namespace) -> int:
    import pandas as pd

    from studies.atomic import atomic_path, check_writable
    from studies.commands.inverse import parse_range
    from twin.inverse import check_theta
    from twin.track import limit_pressures, receding_horizon, tracking_rmse_mm

    check_writable(args.out, flag="--out", suffixes=(".csv",))
    theta = check_theta(args.theta)
    times, holds, target = read_path(args.target)
    prange = parse_range(args.pressure_range)
    frame = pd.DataFrame({"time_s": times, "hold_s": holds})
    if args.method == "mpc":
        from esn import load_model

        if args.model is None or not args.model.is_file():
            raise FileNotFoundError(f"{args.model}: --method mpc needs a saved forward model "
                                    "(`spatwin study generalisation` saves them under "
                                    "OUT/models/)")
        result = receding_horizon(load_model(args.model), theta, target, horizon=args.horizon,
                                  pressure_range_mpa=prange, slew_mpa=args.slew)
        pressures = result.pressures_mpa
        frame[["model_x_mm", "model_y_mm", "model_z_mm"]] = result.predicted_mm
    else:
        inverse = fit_inverse_esn(args.data, pressure_range_mpa=prange)
        pressures = inverse.predict(target, theta, slew_mpa=args.slew)
    pressures = limit_pressures(pressures, pressure_range_mpa=prange, slew_mpa=args.slew)
    bench = bench_tip_mm(theta, pressures, holds, args.data)
    frame.insert(2, "pressure_mpa", pressures)
    frame[["target_x_mm", "target_y_mm", "target_z_mm"]] = target
    frame[["bench_x_mm", "bench_y_mm", "bench_z_mm"]] = bench
    with atomic_path(args.out) as tmp:
        frame.to_csv(tmp, index=False)
    print(f"{args.method} at theta {theta:g} deg: {len(frame)} commands "
          f"{pressures.min():.3f}..{pressures.max():.3f} MPa -> {args.out}")
    print(f"tracking RMSE through the virtual bench (synthetic): "
          f"{tracking_rmse_mm(bench, target):.3f} mm")
    if args.method == "mpc":
        print(f"tracking RMSE the forward model expects: "
              f"{tracking_rmse_mm(result.predicted_mm, target):.3f} mm")
    return 0
