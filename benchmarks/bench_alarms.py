"""False alarms and detection delays of the twin's CUSUM detectors on the virtual bench.

    .venv/bin/python benchmarks/bench_alarms.py [--thetas 35:145:5] [--positions 150,200,250]
        [--model settling|esn|hybrid] [--split test|train]

(SYNTHETIC: virtual-bench recordings.) The default model, ``settling``, is
:class:`twin.settling.SettlingHybrid`: the study's fixed ESN (N = 300, spectral radius 0.95,
sparsity 0.97, ridge 0.1, readout [1; u; x], seed 42) with the nominal FEA prior read at three
play-operator pressures (radii 0, 0.04, 0.08 MPa) in its readout, lagged over each step's hold
(settling 0.8 s, creep 30 s carrying 8 %; all chosen by CV on the training split,
``benchmarks/bench_settling.py``); fitted on the shipped bench's 36 training sequences at the
four printed angles. ``--model esn`` is that ESN alone (inputs pressure and angle, no hold),
``--model hybrid`` the ESN on the residual of the nominal FEA prior
(:class:`twin.hybrid.HybridModel`, residual mode). The virtual bench is built from the same
FEA curves (and, for ``settling``, with the same forms: play hysteresis, two first-order
stages), so the prior is favoured here; on a real rig it is only as good as the FEA. The
predictive spread comes from a 5-fold CV by sequence on the same data; the simulator is the
shipped FEA response table.

1. False alarms: the bench's 16 test sequences (334 steps) recorded again at every angle
   (``--seeds`` camera-noise draws each), with and without a 300-step rest at 0 MPa first:
   steps with any alarm on (either channel) over the test steps.
2. Faults: each fault of :mod:`twin.faults` injected at test step ``--positions`` of every
   angle's run: the delay (steps) from the injection to the first fault alarm of the
   measurement channel, and for the dropout whether it was reported as a dropout and raised
   no fault within 20 steps.
"""

from __future__ import annotations

import argparse
import logging
import time

import numpy as np
from threadpoolctl import threadpool_limits

from studies.bench_faults import (
    REST_SEQUENCE_ID,
    bench_responder,
    bench_run,
    shipped_bench,
    with_holds,
)
from studies.generalisation import sequences_of
from studies.shipped import read_curves_table
from studies.sweep import parse_thetas
from twin import DetectorSettings, PredictiveSpread, ResponseTableSimulator, Twin, cv_residuals
from twin.faults import Fault, inject
from twin.hybrid import HybridModel, prior_tip_mm
from twin.replay import replay
from twin.settling import SettlingHybrid, default_learner

REST_STEPS = 300
MAX_DELAY = 20
FAULTS = [("leak", "y"), ("stiffening", "y"), ("offset", "x"), ("offset", "y"),
          ("offset", "z"), ("marker_swap", "y"), ("dropout", "y")]


class SteppedHybrid:
    """A fitted residual-mode :class:`twin.hybrid.HybridModel` stepped one command at a time
    (``initial_state``, ``step(state, u)``, as :class:`twin.Twin` runs a model): its ESN's step
    plus the FEA prior at the command. The hybrid itself only predicts whole sequences."""

    def __init__(self, hybrid: HybridModel) -> None:
        self.hybrid = hybrid

    def initial_state(self):
        return self.hybrid.learner_.initial_state()

    def step(self, state, u):
        state, residual = self.hybrid.learner_.step(state, u)
        return state, np.asarray(residual) + prior_tip_mm(self.hybrid.prior, np.asarray(u)[None])[0]


def unfitted(kind: str = "settling"):
    """The model of ``kind`` (unfitted) and its training sequences: inputs X, tips Y."""
    data, interp = shipped_bench()
    train = data[data["split"] == "train"]
    X, Y, _, _ = sequences_of(train)
    model = default_learner()
    if kind == "hybrid":
        model = HybridModel(model, prior=interp, mode="residual")
    elif kind == "settling":
        model, X = SettlingHybrid(model, prior=interp), with_holds(train, X)
    return model, X, Y


def setup(kind: str = "settling"):
    model, X, Y = unfitted(kind)
    t0 = time.perf_counter()
    spread = PredictiveSpread.from_residuals(*cv_residuals(model, X, Y, n_folds=5, seed=0))
    cv_s = time.perf_counter() - t0
    model.fit(X, Y)
    if kind == "hybrid":
        model, hybrid = SteppedHybrid(model), model
        state, tips = model.initial_state(), []
        for u in X[0]:
            state, tip = model.step(state, u)
            tips.append(tip)
        if not np.allclose(tips, hybrid.predict(X[:1])[0], rtol=0.0, atol=1e-9):
            raise RuntimeError("SteppedHybrid does not reproduce HybridModel.predict")
    curves = read_curves_table("studies/data/bench_curves.parquet")
    return model, spread, ResponseTableSimulator.from_curves(list(curves.values())), cv_s


def false_alarms(model, spread, table, thetas, settings=None, split="test", seeds=1) -> None:
    print(f"\n## False alarms on clean bench {split} runs, {seeds} camera-noise seed(s) per "
          "angle (steps with an alarm on / steps after the rest)")
    print("| rest first | runs | steps | alarmed steps | rate | worst angle | "
          "fault onsets sim / meas | outliers clipped |")
    print("|---|---|---|---|---|---|---|---|")
    for rest in (0, REST_STEPS):
        steps = alarmed = 0
        onsets = np.zeros(2, dtype=int)
        worst = (0, None)
        outliers = 0
        runs = [(theta, 1000 + 100 * s + i) for s in range(seeds)
                for i, theta in enumerate(thetas)]
        for theta, seed in runs:
            run = bench_run(theta, rest_steps=rest, seed=seed, split=split)
            twin = Twin(model, table, theta, spread=spread, detector=settings)
            log = replay(twin, run, progress=False)
            test = log[log["sequence_id"] != REST_SEQUENCE_ID] if rest else log
            n_bad = int((test["n_alarms"] > 0).sum())
            steps, alarmed = steps + len(test), alarmed + n_bad
            counts = twin.alarm_counts
            onsets += [sum(counts["simulator"].values()), sum(counts["measurement"].values())]
            outliers += twin.detectors["measurement"].n_outliers
            worst = max(worst, (n_bad, theta), key=lambda w: w[0])
        print(f"| {rest} steps | {len(runs)} | {steps} | {alarmed} | "
              f"{100 * alarmed / steps:.3f} % | {worst[1]} ({worst[0]}) | {onsets[0]} / "
              f"{onsets[1]} | {outliers} |")


def delays(model, spread, table, thetas, positions, settings=None, split="test") -> None:
    print(f"\n## Faults injected at {split} steps {positions} of every angle's run "
          f"({len(thetas)} angles): delay to the first fault alarm of the measurement channel")
    print("| fault | runs | detected | within 20 steps | delay median | p90 | max | "
          "false before injection | angles with a delay > 20 |")
    print("|---|---|---|---|---|---|---|---|---|")
    runs = {theta: bench_run(theta, seed=2000 + i, split=split)
            for i, theta in enumerate(thetas)}
    for kind, axis in FAULTS:
        found, fast, early, lost = [], 0, 0, 0
        slow_angles: set[float] = set()
        dropouts_reported = 0
        for theta in thetas:
            respond = bench_responder(theta)
            for pos in positions:
                faulty = inject(runs[theta], Fault(kind, pos, axis=axis), respond)
                twin = Twin(model, table, theta, spread=spread, detector=settings)
                log = replay(twin, faulty, progress=False)
                meas = log["alarms"].str.contains("measurement:").to_numpy()
                early += bool(meas[:pos].any())
                onset = np.flatnonzero(log["events"].str.contains("fault:measurement").to_numpy()
                                       & (np.arange(len(log)) >= pos))
                if kind == "dropout":
                    dropouts_reported += "dropout:measurement" in log.loc[pos, "events"]
                    lost += bool(onset.size and onset[0] - pos <= MAX_DELAY)
                    continue
                if onset.size:
                    found.append(int(onset[0] - pos))
                    fast += found[-1] <= MAX_DELAY
                if not onset.size or found[-1] > MAX_DELAY:
                    slow_angles.add(theta)
        n = len(thetas) * len(positions)
        label = Fault(kind, 0, axis=axis).label
        if kind == "dropout":
            print(f"| {label} | {n} | reported as dropout: {dropouts_reported} / {n}; fault "
                  f"alarm within 20 steps: {lost} | - | - | - | - | {early} | - |")
            continue
        d = np.array(found) if found else np.array([np.nan])
        print(f"| {label} | {n} | {len(found)} | {fast} | {np.median(d):.0f} | "
              f"{np.percentile(d, 90):.0f} | {d.max():.0f} | {early} | "
              f"{', '.join(f'{t:g}' for t in sorted(slow_angles)) or '-'} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--thetas", default="35:145:5")
    parser.add_argument("--seeds", type=int, default=3,
                        help="camera-noise seeds per angle of the clean runs")
    parser.add_argument("--positions", default="150,200,250",
                        help="steps at which faults are injected (comma list)")
    parser.add_argument("--split", choices=("test", "train"), default="test",
                        help="replay the bench's test sequences (default) or its training "
                             "ones (where settings are chosen, e.g. --thetas 40:145:15 "
                             "--positions 150,350,550)")
    parser.add_argument("--model", choices=("settling", "esn", "hybrid"), default="settling",
                        help="the hold-aware hybrid (default), the study's ESN, or that ESN "
                             "on the residual of the FEA prior")
    args = parser.parse_args()
    logging.disable(logging.WARNING)
    thetas = parse_thetas(args.thetas)
    positions = [int(p) for p in args.positions.split(",")]
    with threadpool_limits(1):
        model, spread, table, cv_s = setup(args.model)
        name = {"esn": "ESN N=300", "hybrid": "hybrid: FEA prior + ESN N=300 residual",
                "settling": "SettlingHybrid: FEA prior at play pressures + ESN N=300, lagged "
                            "over each hold"}[args.model]
        print(f"model: {name} on the bench's training split; spread from 5-fold CV "
              f"({cv_s:.1f} s): late-step sd x/y/z {np.median(spread.sd_mm, axis=0).round(2)} "
              f"mm, first-step factor {spread.start_factor[0].round(2)}")
        print(f"detector: {DetectorSettings()}")
        t0 = time.perf_counter()
        false_alarms(model, spread, table, thetas, seeds=args.seeds, split=args.split)
        delays(model, spread, table, thetas, positions, split=args.split)
        print(f"\n(took {time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
