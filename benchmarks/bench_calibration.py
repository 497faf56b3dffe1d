"""Calibrated FEA against the bench truth at the 19 unseen angles, side by side, both profiles.

For each bench profile (the shipped ``studies/data/bench.parquet`` and ``bench_hard.parquet``,
both SYNTHETIC): calibrate the material on the train split's recordings at the four printed
angles (:func:`studies.calibration.calibrate`), then score the tip positions of every test
sequence at the 19 angles never printed (40..140 deg without 60 and 120) against the bench's
noise-free truth there (each unseen angle its own print on the hard profile), pooled, on two
sets of samples side by side:

- ``all``: every recorded instant, transients included (the end of every hold, short or long);
- ``settled``: the instants calibration fits, the last sample of each pressure step held
  ``>= 2 s`` (:func:`studies.calibration.settled_rows`, the same rule): the positions a
  quasi-static FEA is meant to give, so the gap a material calibration is for.

Rows:

- ``nominal FEA``: the nominal curves at the commanded pressure (the reference gap);
- ``calibrated, scale``: every constant and K times s (no FEA solve);
- ``calibrated, scale + nonlinear`` (``--nonlinear``): also the second-order ratio, by FEA
  solves at the printed angles and then at all 23 angles (cached in ``.cache/fea-curves``);
- ``--variants``: the same scale-only calibration fitted on other subsets of the settled
  training samples (what it would take to fit a stabilised or a hysteresis-midline material):
  ``holds >= 4 s`` (better settled), ``from step 6`` (after the first load cycles: Mullins
  softening mostly done) and ``rising = falling`` (as many steps after a rising command as after
  a falling one at each angle, then the settled ones of those: the hysteresis midline);
- ``--parts``: what limits the closure: the same calibration and the nominal FEA scored again
  against the truth with one bench effect switched off at a time (per-print variation,
  hysteresis, Mullins, rate-dependent settling, all settling and creep), a second table;
- ``calibrated FEA + dynamics``: the calibrated dynamic FEA response
  (:func:`studies.dynamic_prior.fit_dynamic`: the scale, a power-law pressure warp, play
  hysteresis, a two-stage relaxation over each hold with rate-dependent settling, and Mullins
  softening; constants shared by the angles, a tip offset per printed angle, fitted by least
  squares on every training sample; no FEA solve), every test sequence run from rest at each
  unseen angle. Its forms are the ones the bench makes its data with (on the bench the fit
  can be close to exact by construction: the row measures identifiability from four printed
  angles and transfer across angles, not the forms' adequacy for a real actuator). With
  ``--variants`` also without Mullins, without rate dependence, and with the creep time
  constant kept <= 60 s;
- ``average print (oracle)``: the bench's own truth for the average print (no per-print
  stiffness or offset draw) in the true frame: the best any model of the recordings can do
  at an unseen print (a dynamic model can reach it, a static one cannot);
- ``static floor``: the best ANY static map tip(theta, p) could do on that set of samples: at
  each unseen angle and commanded pressure the mean of the truth itself (an oracle that knows
  each unseen print). What is left is the dynamics a quasi-static FEA cannot hold (hysteresis,
  settling, creep, Mullins).

"closes" is ``1 - RMSE / RMSE(nominal)`` per axis and for the 3D distance; "of closable" is
the same over the gap the static floor leaves, ``(nominal - model) / (nominal - floor)`` (above
100 % for a model with dynamics, which the static floor does not bound).

    .venv/bin/python benchmarks/bench_calibration.py --variants --parts   # no solve, minutes
    .venv/bin/python benchmarks/bench_calibration.py --nonlinear --profiles hard \
        --thetas 50,75,90,105,130     # FEA solves: 3 ratios x 4 printed angles + 5

Prints a Markdown report (a section of benchmarks/RESULTS.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import logging
import platform
import time

import numpy as np
import pandas as pd

from fea.presets import TPU_95A
from studies.bench import bench_settings, bench_truth
from studies.bench_params import PRINTED_THETAS_DEG, BenchEffects, BenchParams
from studies.calibration import calibrate, position_rmse
from studies.dynamic_prior import fit_dynamic
from studies.schema import read_dataset
from studies.shipped import bench_curves, bench_dataset_path

AXES = ("x", "y", "z", "3d")
SAMPLES = ("all", "settled")
_POSITION = ["x_mm", "y_mm", "z_mm"]
#: Hold of the "holds >= 4 s" variant, s, and the first step of the "from step 6" one.
_LONG_HOLD_S = 4.0
_FIRST_STEP = 6
#: Shortest hold whose end counts as settled, s (the calibration's ``min_hold_s``).
_SETTLED_HOLD_S = 2.0


def unseen_angles(interp, only: list[float] | None = None) -> list[float]:
    """The curves' angles that were not printed (or the ones of ``only``)."""
    return [float(t) for t in interp.thetas
            if t not in PRINTED_THETAS_DEG and (only is None or t in only)]


def unseen_truth(df: pd.DataFrame, meta: dict, interp, thetas: list[float], *,
                 average: bool = False) -> pd.DataFrame:
    """The bench truth of every test sequence at every angle of ``thetas``, one tidy table
    (``theta_deg, sequence_id, step, time_s, hold_s, pressure_mpa, x_mm, y_mm, z_mm``, mm, MPa,
    s) with a ``settled`` column: the samples :func:`studies.calibration.settled_rows` takes
    (the end of a step held >= 2 s). ``average``: the truth of the average print (no
    per-print stiffness or offset draw), an oracle reference."""
    params, effects, seed = bench_settings(meta)
    if average:
        effects = dataclasses.replace(effects, print_stiffness_sd=0.0, print_offset_mm=0.0)
    test = df[df["split"] == "test"].sort_values(["sequence_id", "step"])
    frames = []
    for theta in thetas:
        for _, g in test.groupby("sequence_id", sort=True):
            truth = bench_truth(interp, theta, g["pressure_mpa"], g["hold_s"], params,
                                profile=effects, seed=seed)
            frames.append(g[["sequence_id", "step", "time_s", "hold_s", "pressure_mpa"]].assign(
                theta_deg=float(theta), **dict(zip(_POSITION, truth.T, strict=True))))
    table = pd.concat(frames, ignore_index=True)
    return table.assign(settled=(table["hold_s"] >= _SETTLED_HOLD_S)
                        & (table["pressure_mpa"] > 0))


def static_tips(curves, truth: pd.DataFrame) -> np.ndarray:
    """Tips (n, 3) mm of a static map ``curves.tip_at(theta, p)`` at the truth's rows."""
    out = np.empty((len(truth), 3))
    for t, g in truth.groupby("theta_deg", sort=True):
        out[truth.index.get_indexer(g.index)] = curves.tip_at(t, g["pressure_mpa"].to_numpy())
    return out


def dynamic_tips(response, truth: pd.DataFrame) -> np.ndarray:
    """Tips (n, 3) mm of a :class:`studies.dynamic_prior.DynamicResponse` at the truth's
    rows: every sequence run from rest at each angle, read at the end of every hold."""
    out = np.empty((len(truth), 3))
    groups = [g for _, g in truth.groupby(["theta_deg", "sequence_id"], sort=True)]
    tips = response.tip_sequences([g["theta_deg"].iloc[0] for g in groups],
                                  [g["pressure_mpa"].to_numpy() for g in groups],
                                  [g["time_s"].to_numpy() for g in groups],
                                  [g["hold_s"].to_numpy() for g in groups])
    for g, tip in zip(groups, tips, strict=True):
        out[truth.index.get_indexer(g.index)] = tip
    return out


def scores(tips: np.ndarray, truth: pd.DataFrame) -> dict[str, dict[str, float]]:
    """Pooled RMSE per axis and 3D (mm) of tips (n, 3) against the truth, on ``all`` samples
    and the ``settled`` ones."""
    err = tips - truth[_POSITION].to_numpy()
    return {"all": position_rmse(err), "settled": position_rmse(err[truth["settled"]])}


def static_floors(truth: pd.DataFrame) -> dict[str, dict[str, float]]:
    """RMSE (mm) of the per-angle, per-pressure mean of the truth (the best static map), on
    ``all`` samples and on the ``settled`` ones (each its own mean)."""
    def floor(t: pd.DataFrame) -> dict[str, float]:
        mean = t.groupby([t["theta_deg"], t["pressure_mpa"].round(6)])[_POSITION].transform(
            "mean")
        return position_rmse((t[_POSITION] - mean).to_numpy())

    return {"all": floor(truth), "settled": floor(truth[truth["settled"]])}


def training_variants(train: pd.DataFrame) -> dict[str, tuple[pd.DataFrame, float]]:
    """Subsets of the training recordings and the hold each calibration takes as settled, s:
    the default, and (``--variants``) a stabilised or a hysteresis-midline fit."""
    train = train.sort_values(["sequence_id", "step"])
    rising = train.groupby("sequence_id")["pressure_mpa"].diff().fillna(train["pressure_mpa"]) > 0
    balanced = []  # of the steps, before calibrate keeps the settled ones (holds are drawn
    for _, g in train.groupby("theta_deg", sort=True):  # independently of the direction)
        up, down = g[rising.loc[g.index]], g[~rising.loc[g.index]]
        n = min(len(up), len(down))
        balanced += [up.sample(n, random_state=0), down.sample(n, random_state=0)]
    return {"": (train, 2.0), f", holds >= {_LONG_HOLD_S:g} s": (train, _LONG_HOLD_S),
            f", from step {_FIRST_STEP}": (train[train["step"] >= _FIRST_STEP], 2.0),
            ", rising = falling": (pd.concat(balanced), 2.0)}


def dynamic_variants(variants: bool) -> dict[str, dict]:
    """The dynamic calibrations to run: name suffix -> :func:`fit_dynamic` keywords (every
    effect; with ``variants`` also without Mullins, without rate dependence, and with the creep
    time constant kept within a sequence's length)."""
    runs = {"": {}}
    if variants:
        runs |= {", no Mullins": {"mullins": False}, ", no rate dependence": {"rate": False},
                 ", creep tau <= 60 s": {"creep_tau_max_s": 60.0}}
    return runs


def effects_off(params: BenchParams, effects: BenchEffects
                ) -> dict[str, tuple[BenchParams, BenchEffects]]:
    """The bench with one effect switched off at a time: ``name -> (params, effects)``."""
    rep = dataclasses.replace
    return {"per-print variation": (params, rep(effects, print_stiffness_sd=0.0,
                                                print_offset_mm=0.0)),
            "hysteresis": (rep(params, hysteresis_mpa=0.0), effects),
            "Mullins": (params, rep(effects, mullins_ratio=1.0)),
            "rate-dependent settling": (params, rep(effects, settle_rate_gain=0.0)),
            "settling and creep": (rep(params, settle_tau_s=0.0, creep_fraction=0.0), effects)}


def limits(df: pd.DataFrame, meta: dict, interp, thetas: list[float], models: dict
           ) -> list[str]:
    """Markdown table: 3D RMSE (closes %) of the nominal FEA, each of ``models`` (label ->
    function of a truth table giving tips (n, 3) mm) and the static floor against the truth as
    it is and with each effect of :func:`effects_off` switched off."""
    params, effects, _ = bench_settings(meta)
    cases = {"none (the bench as it is)": (params, effects), **effects_off(params, effects)}
    names = " / ".join(["nominal", *models, "floor"])
    lines = ["| effect switched off in the truth | "
             + " | ".join(f"{s} 3D: {names}" for s in SAMPLES) + " |",
             "|---|" + "---|" * len(SAMPLES)]
    for name, (p, e) in cases.items():
        truth = unseen_truth(df, {**meta, "bench_params": p.to_dict(),
                                  "bench_effects": e.to_dict()}, interp, thetas)
        got = [scores(fn(truth), truth) for fn in models.values()]
        nominal, floor = scores(static_tips(interp, truth), truth), static_floors(truth)
        cells = []
        for s in SAMPLES:
            n = nominal[s]["3d"]
            cells.append(" / ".join([f"{n:.3f}"] + [
                f"{v:.3f} ({100 * (1 - v / n):.0f} %)"
                for v in [g[s]["3d"] for g in got] + [floor[s]["3d"]]]))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def run_profile(profile: str, nonlinear: bool, variants: bool, parts: bool, workers: int,
                only: list[float] | None) -> tuple[list[dict], list[str], list[str]]:
    """The rows of one profile, notes on its calibrations and (``parts``) the limits table."""
    path = bench_dataset_path(profile)
    df, meta = read_dataset(path)
    interp = bench_curves(meta, path)
    thetas = unseen_angles(interp, only)
    truth = unseen_truth(df, meta, interp, thetas)
    final = sorted(set(PRINTED_THETAS_DEG) | set(thetas))
    rows = [{"model": "nominal FEA", **scores(static_tips(interp, truth), truth), "solves": 0,
             "time_s": None}]
    notes, extra = [], []
    fits = training_variants(df[df["split"] == "train"])
    runs = [(("scale",), "")] + ([(("scale", "nonlinear"), "")] if nonlinear else [])
    runs += [(("scale",), name) for name in fits if name and variants]
    for params, name in runs:
        executor = None
        if workers > 1 and "nonlinear" in params:
            from concurrent.futures import ProcessPoolExecutor
            executor = ProcessPoolExecutor(workers)
        train, min_hold_s = fits[name]
        t0 = time.perf_counter()
        try:
            cal = calibrate(train, interp, TPU_95A, params, min_hold_s=min_hold_s,
                            executor=executor, final_thetas=final)
        finally:
            if executor is not None:
                executor.shutdown()
        wall = time.perf_counter() - t0
        label = f"calibrated, {' + '.join(params)}{name}"
        rows.append({"model": label, **scores(static_tips(cal.curves, truth), truth),
                     "solves": cal.n_solves, "time_s": wall})
        if params == ("scale",) and not name:
            static_fit = cal
        c = cal.material.to_dict()
        notes.append(f"{profile}, {label}: scale {cal.scale:.4f}, ratio {cal.ratio:.4f}; "
                     f"c10 {c['c10_pa'] / 1e6:.5g}, c01 {c['c01_pa'] / 1e6:.5g}, "
                     f"c20 {c['c20_pa'] / 1e6:.4g}, c11 {c['c11_pa'] / 1e6:.4g}, c02 "
                     f"{c['c02_pa'] / 1e6:.4g}, K {c['bulk_modulus_pa'] / 1e6:.5g} MPa; "
                     f"residual at the printed angles x/y/z/3d "
                     + " / ".join(f"{cal.residual_mm[a]:.3f}" for a in AXES)
                     + f" mm on {cal.n_rows} settled samples (nominal "
                     + " / ".join(f"{cal.nominal_residual_mm[a]:.3f}" for a in AXES) + ")")
    dynamic_fit = None
    for name, kwargs in dynamic_variants(variants).items():
        t0 = time.perf_counter()
        dyn = fit_dynamic(fits[""][0], interp, **kwargs)
        dynamic_fit = dynamic_fit or dyn
        rows.append({"model": f"calibrated FEA + dynamics{name}",
                     **scores(dynamic_tips(dyn.response, truth), truth), "solves": 0,
                     "time_s": time.perf_counter() - t0})
        notes.append(f"{profile}, calibrated FEA + dynamics{name}: " + ", ".join(
            f"{k} {v:.4g}" for k, v in dyn.response.params.to_dict().items()
            if k in dyn.fitted) + "; recording offset (mean of the printed angles') "
            + " / ".join(f"{v:+.3f}" for v in dyn.response.recording_offset_mm)
            + " mm; residual at the printed angles x/y/z/3d "
            + " / ".join(f"{dyn.residual_mm[a]:.3f}" for a in AXES)
            + f" mm on {dyn.n_rows} samples (static start "
            + " / ".join(f"{dyn.static_residual_mm[a]:.3f}" for a in AXES)
            + f"); {dyn.n_evals} evaluations")
    if parts and profile != "default":
        extra += [f"**{profile} profile: what limits the closure (calibrated, scale; calibrated "
                  "FEA + dynamics; the static floor; truth with one effect off; the rows do not "
                  "add up)**", "", *limits(df, meta, interp, thetas, {
                      "calibrated": lambda t: static_tips(static_fit.curves, t),
                      "dynamic": lambda t: dynamic_tips(dynamic_fit.response, t)}), ""]
    average = unseen_truth(df, meta, interp, thetas, average=True)
    rows.append({"model": "average print (oracle)", **scores(
        average[_POSITION].to_numpy(), truth), "solves": None, "time_s": None})
    rows.append({"model": "static floor (oracle)", **static_floors(truth), "solves": None,
                 "time_s": None})
    for r in rows:
        r["profile"] = profile
    counts = {"all": len(truth), "settled": int(truth["settled"].sum())}
    notes.insert(0, f"{profile}: {len(thetas)} unseen angles, {counts['all']} samples, "
                    f"{counts['settled']} settled")
    return rows, notes, extra


def _cell(r: dict, nominal: dict, samples: str, axis: str) -> str:
    value = r[samples][axis]
    return f"{value:.3f} ({100 * (1 - value / nominal[samples][axis]):.0f} %)"


def report(rows: list[dict], notes: list[str], extra: list[str]) -> str:
    """One Markdown table of every profile and model, all and settled samples side by side."""
    lines = [f"date {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, "
             f"{platform.node()}, python {platform.python_version()}", "",
             "RMSE mm (closes %) against bench truth at the unseen angles", "",
             "| profile | model | " + " | ".join(f"{s} {a}" for s in SAMPLES for a in AXES)
             + " | of closable 3D all / settled | FEA solves | time s |",
             "|---|---|" + "---|" * (2 * len(AXES) + 3)]
    for profile in dict.fromkeys(r["profile"] for r in rows):
        part = [r for r in rows if r["profile"] == profile]
        nominal, floor = part[0], part[-1]
        for r in part:
            shares = [(nominal[s]["3d"] - r[s]["3d"]) / (nominal[s]["3d"] - floor[s]["3d"])
                      for s in SAMPLES]
            closable = " / ".join(f"{100 * v:.0f} %" for v in shares)
            lines.append(f"| {profile} | {r['model']} | "
                         + " | ".join(_cell(r, nominal, s, a) for s in SAMPLES for a in AXES)
                         + f" | {closable} | "
                         + ("-" if r["solves"] is None else str(r["solves"])) + " | "
                         + ("-" if r["time_s"] is None else f"{r['time_s']:.1f}") + " |")
    lines += ["", *[f"- {n}" for n in notes], "", *extra]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profiles", default="default,hard")
    parser.add_argument("--nonlinear", action="store_true",
                        help="also the 2-parameter calibration (FEA solves, cached)")
    parser.add_argument("--variants", action="store_true",
                        help="also the scale fitted on longer holds, after the first load "
                             "cycles and on the hysteresis midline (no solve)")
    parser.add_argument("--parts", action="store_true",
                        help="also score against the truth with one bench effect off at a "
                             "time (profiles other than default)")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--thetas", default=None,
                        help="score at these unseen angles only, deg (comma list; default all "
                             "19): the 2-parameter curves are solved at them")
    args = parser.parse_args()
    only = None if args.thetas is None else [float(t) for t in args.thetas.split(",")]
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(name)s: %(message)s")
    rows, notes, extra = [], [], []
    for profile in args.profiles.split(","):
        r, n, e = run_profile(profile, args.nonlinear, args.variants, args.parts, args.workers,
                           only)
        rows += r
        notes += n
        extra += e
    print(report(rows, notes, extra))


if __name__ == "__main__":
    main()
