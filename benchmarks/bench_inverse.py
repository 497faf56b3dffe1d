"""Inverse use: static, trajectory and design inverse against their acceptance figures.

    .venv/bin/python benchmarks/bench_inverse.py [--parts track,design,static]
        [--n-static 20] [--n-design 10] [--n-track 10] [--model PATH.npz] [--json OUT]

1. **Static inverse** (``--n-static`` targets, random theta in 35..145 deg and pressure in
   0.1..0.6 MPa): the target is the FEA response surface's tip there (the shipped
   default-mesh curves of 23 angles, interpolated in angle and pressure);
   :func:`twin.inverse.static_inverse` returns a pressure and one fresh FEA solve at the
   default mesh ramps to it. Figure: distance of the FEA tip from the target (acceptance
   <= 0.5 mm).
2. **Trajectory inverse** (``--n-track`` smooth paths: a smooth random pressure profile of 40
   steps with holds of 2-5 s at a random theta, run through the virtual bench, so the path is
   inside the bench actuator's workspace). The commands of (a) the receding-horizon
   inversion through a forward ESN, (b) the inverse ESN and (c) the per-step static inverse
   through the FEA curves (which ignores the bench's stiffer print, hysteresis and settling)
   are run through the bench; figure: tracking RMSE (acceptance <= 1.0 mm for (a)). The
   forward ESNs (the study's fixed-parameter ESN, N = 300) and the inverse ESNs are fitted
   here on bench recordings: the shipped dataset's train split (4 printed angles) and a
   fresh bench dataset at all 23 FEA angles; ``--model`` adds a saved forward model (e.g.
   the study's ESN-tuned). (a) also runs with a slew limit of 0.05 MPa/step at horizons 1
   and 4. The bench is SYNTHETIC.
3. **Design inverse** (``--n-design`` targets on the surface at random theta and pressure):
   :func:`twin.inverse.design_search` and one fresh FEA solve at the chosen design; figures:
   the FEA tip's distance from the target (acceptance <= 1.0 mm) and the time per search,
   confirmation included (acceptance <= 2 min on 2 cores).
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

import numpy as np

from esn import ESN, load_model
from studies.bench_params import PRINTED_THETAS_DEG
from studies.commands.inverse import load_table
from studies.commands.track import bench_tip_mm
from studies.schema import read_dataset
from studies.shipped import bench_dataset_path
from twin.inverse import confirm_tip_mm, design_search, static_inverse
from twin.track import InverseESN, receding_horizon, tracking_rmse_mm

log = logging.getLogger("bench_inverse")
_SEED = 2026
#: Slew limit of the rate-limited runs, MPa per step (the smooth paths need up to ~0.07).
SLEW_MPA = 0.05


def _draws(rng: np.random.Generator, n: int) -> list[tuple[float, float]]:
    return [(float(rng.uniform(35.0, 145.0)), float(rng.uniform(0.1, 0.6))) for _ in range(n)]


def static_part(table, n: int, rng: np.random.Generator) -> list[dict]:
    rows = []
    for theta, p in _draws(rng, n):
        target = table.tip_mm(p, theta)[0]
        t0 = time.perf_counter()
        answer = static_inverse(table, theta, target)
        t1 = time.perf_counter()
        fea = confirm_tip_mm(theta, answer.pressure_mpa)
        t2 = time.perf_counter()
        rows.append({"theta_deg": theta, "p_true_mpa": p, "pressure_mpa": answer.pressure_mpa,
                     "distance_mm": answer.distance_mm,
                     "confirmed_distance_mm": float(np.linalg.norm(fea - target)),
                     "inverse_s": t1 - t0, "fea_s": t2 - t1})
        log.info("static %s", rows[-1])
    return rows


def design_part(table, n: int, rng: np.random.Generator) -> list[dict]:
    rows = []
    for theta, p in _draws(rng, n):
        target = table.tip_mm(p, theta)[0]
        t0 = time.perf_counter()
        answer = design_search(table, target)
        t1 = time.perf_counter()
        fea = confirm_tip_mm(answer.theta_deg, answer.pressure_mpa)
        t2 = time.perf_counter()
        rows.append({"theta_true_deg": theta, "p_true_mpa": p, "theta_deg": answer.theta_deg,
                     "pressure_mpa": answer.pressure_mpa, "distance_mm": answer.distance_mm,
                     "confirmed_distance_mm": float(np.linalg.norm(fea - target)),
                     "search_s": t1 - t0, "total_s": t2 - t0})
        log.info("design %s", rows[-1])
    return rows


def _recordings(all_angles: bool) -> list:
    """Sequences (pressure, theta, recorded tip) of the virtual bench (SYNTHETIC): the shipped
    dataset's train split (4 printed angles), or ``all_angles``: a fresh bench dataset of 10
    sequences at each of the 23 FEA angles (same bench parameters and curves, seed 7)."""
    from studies.bench import BenchParams, bench_dataset
    from studies.curves import AngleInterpolatedCurves
    from studies.sequences import generate_sequences
    from studies.shipped import bench_curves_path, read_curves_table

    df, meta = read_dataset(bench_dataset_path())
    if all_angles:
        curves = read_curves_table(bench_curves_path(meta, bench_dataset_path()))
        seqs = generate_sequences(n_sequences=10 * len(curves), n_steps=220 * len(curves),
                                  seed=7)
        df, _ = bench_dataset(AngleInterpolatedCurves(curves), seqs,
                              BenchParams(**meta["bench_params"]), seed=7,
                              thetas=sorted(curves))
    else:
        df = df[df["split"] == "train"]
    return [g.sort_values("step") for _, g in df.groupby("sequence_id")]


def _forward_esn(groups: list) -> ESN:
    """The study's fixed-parameter ESN (N = 300, readout with intercept) on recordings."""
    X = [np.column_stack([g["pressure_mpa"], np.radians(g["theta_deg"])]) for g in groups]
    Y = [g[["x_mm", "y_mm", "z_mm"]].to_numpy() for g in groups]
    return ESN(n_reservoir=300, spectral_radius=0.95, sparsity=0.97, ridge=0.1,
               readout="1_u_x", seed=42).fit(X, Y)


def _inverse_esn(groups: list) -> InverseESN:
    """The inverse ESN (recorded tip and angle -> commanded pressure) on recordings."""
    return InverseESN().fit([g[["x_mm", "y_mm", "z_mm"]].to_numpy() for g in groups],
                            [float(g["theta_deg"].iloc[0]) for g in groups],
                            [g["pressure_mpa"].to_numpy() for g in groups])


def _smooth_path(rng: np.random.Generator, theta: float, n_steps: int = 40):
    k = np.arange(n_steps)
    periods = rng.uniform(12.0, 30.0, 2)
    phases = rng.uniform(0.0, 2 * np.pi, 2)
    p = (0.35 + 0.13 * np.sin(2 * np.pi * k / periods[0] + phases[0])
         + 0.07 * np.sin(2 * np.pi * k / periods[1] + phases[1]))
    holds = rng.uniform(2.0, 5.0, n_steps)
    return np.clip(p, 0.1, 0.6), holds


def track_part(table, thetas: list[float], rng: np.random.Generator, models: dict,
               inverses: dict) -> list[dict]:
    rows = []
    for theta in thetas:
        p_true, holds = _smooth_path(rng, theta)
        target = bench_tip_mm(theta, p_true, holds)
        row = {"theta_deg": theta}
        for name, model in models.items():
            t0 = time.perf_counter()
            result = receding_horizon(model, theta, target)
            row[f"mpc_s[{name}]"] = time.perf_counter() - t0
            row[f"mpc[{name}]"] = tracking_rmse_mm(bench_tip_mm(theta, result.pressures_mpa,
                                                                holds), target)
            row[f"mpc_model[{name}]"] = tracking_rmse_mm(result.predicted_mm, target)
        slewed = next(k for k in models if "23" in k)  # the valve's rate limit, two horizons
        for horizon in (1, 4):
            result = receding_horizon(models[slewed], theta, target, horizon=horizon,
                                      slew_mpa=SLEW_MPA)
            row[f"mpc_slew_h{horizon}[{slewed}]"] = tracking_rmse_mm(
                bench_tip_mm(theta, result.pressures_mpa, holds), target)
        for name, inverse in inverses.items():
            p_inv = inverse.predict(target, theta)
            row[f"inverse[{name}]"] = tracking_rmse_mm(bench_tip_mm(theta, p_inv, holds),
                                                       target)
        p_static = [static_inverse(table, theta, x).pressure_mpa for x in target]
        row["static_fea"] = tracking_rmse_mm(bench_tip_mm(theta, np.array(p_static), holds),
                                             target)
        rows.append(row)
        log.info("track %s", row)
    return rows


def _summary(name: str, values: list[float], unit: str) -> str:
    v = np.asarray(values)
    return (f"{name}: median {np.median(v):.3f} {unit}, max {v.max():.3f} {unit}, "
            f"mean {v.mean():.3f} {unit} (n = {v.size})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--parts", default="track,design,static")
    parser.add_argument("--n-static", type=int, default=20)
    parser.add_argument("--n-design", type=int, default=10)
    parser.add_argument("--n-track", type=int, default=10)
    parser.add_argument("--track-thetas", choices=("random", "printed"), default="random",
                        help="trajectory paths at random angles in 35..145 deg or cycling "
                             "through the 4 printed ones")
    parser.add_argument("--model", type=Path, default=None,
                        help="a saved forward model for the trajectory inverse, beside the "
                             "fitted ESN")
    parser.add_argument("--json", type=Path, default=None,
                        help="write the rows as JSON here (default: not written)")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    parts = args.parts.split(",")
    table = load_table(None)
    rng_static, rng_design, rng_track = np.random.default_rng(_SEED).spawn(3)
    out: dict = {"seed": _SEED}
    if "track" in parts:
        data = {"4-angles": _recordings(False), "23-angles": _recordings(True)}
        models = {f"ESN-{k}": _forward_esn(g) for k, g in data.items()}
        if args.model is not None:
            models[args.model.stem] = load_model(args.model)
        inverses = {f"InvESN-{k}": _inverse_esn(g) for k, g in data.items()}
        if args.track_thetas == "printed":
            thetas = [PRINTED_THETAS_DEG[i % 4] for i in range(args.n_track)]
        else:
            thetas = [float(t) for t in rng_track.uniform(35.0, 145.0, args.n_track)]
        out["track"] = track_part(table, thetas, rng_track, models, inverses)
        out["track_thetas"] = args.track_thetas
        for key in out["track"][0]:
            if key != "theta_deg":
                print(_summary(f"track {key}", [r[key] for r in out["track"]],
                               "s" if "_s[" in key else "mm"))
    if "design" in parts:
        out["design"] = design_part(table, args.n_design, rng_design)
        for key in ("distance_mm", "confirmed_distance_mm", "search_s", "total_s"):
            print(_summary(f"design {key}", [r[key] for r in out["design"]],
                           "s" if key.endswith("_s") else "mm"))
    if "static" in parts:
        out["static"] = static_part(table, args.n_static, rng_static)
        for key in ("distance_mm", "confirmed_distance_mm", "inverse_s", "fea_s"):
            print(_summary(f"static {key}", [r[key] for r in out["static"]],
                           "s" if key.endswith("_s") else "mm"))
    if args.json is not None:
        args.json.write_text(json.dumps(out, indent=1, default=float))
        print(f"rows: {args.json}")


if __name__ == "__main__":
    main()
