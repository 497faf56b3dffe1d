"""Bench runs for judging the twin's alarms: clean test runs at any angle, a rest before them,
and faults injected at a known step (SYNTHETIC: virtual-bench recordings, not lab data).

A clean run replays the shipped bench's test sequences (their pressure programs and hold times)
on the virtual bench at one angle: every angle in the span of the shipped FEA curves
(35..145 deg) is reachable, not only the four printed ones. A rest period is one extra
sequence at 0 MPa before them (the rig sitting still). The faults of :mod:`twin.faults` that
change the actuator (a leak, a stiffening) are played through the bench's own chain
(hysteresis, settling, creep) by :func:`bench_responder`.

>>> runs = bench_run(60.0, rest_steps=5)
>>> runs.groupby("sequence_id").size().iloc[0], float(runs["pressure_mpa"].iloc[0])
(np.int64(5), 0.0)
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator

import numpy as np
import pandas as pd

from studies.bench import BenchParams, bench_dataset, bench_truth
from studies.curves import AngleInterpolatedCurves
from studies.shipped import bench_dataset_path, read_curves_table

__all__ = ["REST_SEQUENCE_ID", "bench_run", "bench_responder", "bench_samples", "parse_fault",
           "shipped_bench", "with_holds"]

#: ``sequence_id`` of the rest period placed before a run's sequences (theirs then move up by 1).
REST_SEQUENCE_ID = 0
_SEQUENCE_COLUMNS = ["sequence_id", "step", "time_s", "hold_s", "pressure_mpa"]


def shipped_bench() -> tuple[pd.DataFrame, AngleInterpolatedCurves]:
    """The shipped bench dataset and its nominal FEA curves across angles."""
    path = bench_dataset_path()
    curves = read_curves_table(path.with_name("bench_curves.parquet"))
    return pd.read_parquet(path), AngleInterpolatedCurves(curves)


def bench_run(
    theta_deg: float,
    *,
    rest_steps: int = 0,
    rest_hold_s: float = 1.0,
    split: str = "test",
    seed: int = 0,
    params: BenchParams | None = None,
) -> pd.DataFrame:
    """The shipped bench's ``split`` sequences recorded again at ``theta_deg``.

    Parameters
    ----------
    theta_deg : float
        Actuator angle, degrees (35..145).
    rest_steps : int
        Steps (>= 0) of a rest at 0 MPa before the sequences, one camera frame per
        ``rest_hold_s`` seconds, as sequence :data:`REST_SEQUENCE_ID` (the sequences' own ids
        then move up by one).
    split : {"test", "train"}
        Which sequences of the shipped bench to replay.
    seed : int
        Seed of the camera noise and outliers.
    params : BenchParams, optional
        The bench model (default: the shipped one's defaults).

    Returns
    -------
    DataFrame
        Tidy bench table (``x_mm`` ... measured, ``x_true_mm`` ... truth, ``hold_s``), rows in
        replay order (rest first).
    """
    if rest_steps < 0:
        raise ValueError(f"rest_steps must be >= 0, got {rest_steps!r}")
    bench, interp = shipped_bench()
    seqs = bench.loc[bench["split"] == split, _SEQUENCE_COLUMNS]
    if seqs.empty:
        raise ValueError(f"split must be 'train' or 'test', got {split!r}")
    if rest_steps:
        seqs = seqs.assign(sequence_id=seqs["sequence_id"] + 1)
        rest = pd.DataFrame({
            "sequence_id": REST_SEQUENCE_ID, "step": np.arange(rest_steps),
            "time_s": np.arange(rest_steps) * rest_hold_s, "hold_s": rest_hold_s,
            "pressure_mpa": 0.0})
        seqs = pd.concat([rest, seqs], ignore_index=True)
    df, _ = bench_dataset(interp, seqs.assign(theta_deg=float(theta_deg)), params, seed)
    return df


def bench_responder(theta_deg: float, params: BenchParams | None = None):
    """``respond(pressure_mpa (n,), hold_s (n,), stiffness_gain (n,)) -> tip (n, 3) mm``: the
    bench's true tip for one sequence's command path at ``theta_deg``, with the actuator's
    displacement divided by ``stiffness_gain`` step by step (1 = as built)."""
    _, interp = shipped_bench()
    params = BenchParams() if params is None else params

    def respond(pressure_mpa: np.ndarray, hold_s: np.ndarray, gain: np.ndarray) -> np.ndarray:
        truth = bench_truth(interp, theta_deg, pressure_mpa, hold_s, params)
        rest = interp.tip_at(theta_deg, [0.0])[0]
        return rest + (truth - rest) / np.asarray(gain, dtype=float)[:, None]

    return respond


def parse_fault(text: str):
    """``KIND@STEP[:AXIS]`` (e.g. ``leak@150``, ``offset@200:z``) -> :class:`twin.faults.Fault`."""
    from twin.faults import FAULT_KINDS, Fault

    kind, sep, rest = text.partition("@")
    step, _, axis = rest.partition(":")
    if not sep or not step.isdigit():
        raise ValueError(f"--fault must be KIND@STEP[:AXIS] with KIND in {sorted(FAULT_KINDS)}"
                         f", e.g. leak@150 or offset@200:z; got {text!r}")
    return Fault(kind, int(step), axis=axis or "y")


def with_holds(table: pd.DataFrame, X: list[np.ndarray]) -> list[np.ndarray]:
    """The inputs ``X`` of :func:`studies.scoring.sequences_of` on ``table`` with each step's
    hold (``hold_s``, s) as a third column: ``[pressure_mpa, theta_rad, hold_s]`` (the
    inputs of :class:`twin.settling.SettlingHybrid`)."""
    if "hold_s" not in table.columns:
        raise ValueError(f"the table has no hold_s column (it has {list(table.columns)}); a "
                         "model told each step's hold needs it")
    groups = table.sort_values(["theta_deg", "sequence_id", "step"]).groupby(
        ["theta_deg", "sequence_id"], sort=True)
    holds = [g["hold_s"].to_numpy(float) for _, g in groups]
    return [np.column_stack([x, h]) for x, h in zip(X, holds, strict=True)]


def bench_samples(run: pd.DataFrame, *, rate_hz: float, repeat: bool = False,
                  clock: str = "rate") -> Iterator:
    """The rows of ``run`` as a rig's samples (:class:`twin.stream.Sample`), one per row.

    ``clock="rate"``: the rig's clock ticks at ``rate_hz`` (``t = n / rate_hz``);
    ``"recorded"``: ``t`` is the recorded end of each step's hold (the run's ``hold_s``
    summed over the rows, on through repeats), so a twin whose model needs each step's hold
    takes it as the time since the previous sample (:func:`twin.session.run_live`). The run is
    then played faster than it was recorded (``rate_hz`` samples per second of wall clock,
    1-12 s of rig time each), so the rig's clock runs ahead and no sample can be late.
    ``seq`` counts the sequences (on through repeats); the measured tip is sent when the run
    has ``x_mm, y_mm, z_mm``. With ``repeat`` the run starts over when it ends (a long
    session).
    """
    from twin.stream import Sample

    if clock not in ("rate", "recorded"):
        raise ValueError(f"clock must be 'rate' or 'recorded', got {clock!r}")
    p = run["pressure_mpa"].to_numpy(dtype=float)
    ends = np.cumsum(run["hold_s"].to_numpy(dtype=float)) if clock == "recorded" else None
    tips = (run[["x_mm", "y_mm", "z_mm"]].to_numpy(dtype=float)
            if {"x_mm", "y_mm", "z_mm"} <= set(run.columns) else None)
    sid = run["sequence_id"].to_numpy()
    starts = np.r_[True, sid[1:] != sid[:-1]]
    n = seq = 0
    for lap in itertools.count() if repeat else range(1):
        for i in range(len(run)):
            if starts[i] and n:
                seq += 1
            tip = None if tips is None else tuple(tips[i].tolist())
            t = n / rate_hz if ends is None else lap * ends[-1] + ends[i]
            yield Sample(n, float(t), float(p[i]), tip, seq)
            n += 1
