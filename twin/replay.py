"""Replay of a recorded (or bench) run through a twin, into a tidy log table.

The run is the project's tidy table (one row per actuation step: ``sequence_id``, ``step``,
``time_s``, ``pressure_mpa`` and the measured ``x_mm``, ``y_mm``, ``z_mm``; a ``hold_s``
column, if present, goes to :meth:`twin.Twin.step` as each step's hold). Each sequence starts
from rest (:meth:`twin.Twin.start_sequence`); the step count and the detectors' learned normal
carry on.
With ``realtime`` the replay keeps the recorded pace (``time_s`` differences, scaled by
``speed``); otherwise it runs as fast as the twin steps.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from twin.alarms import AXES
from twin.core import Twin

__all__ = ["replay", "LOG_COLUMNS"]

_REQUIRED = ("sequence_id", "step", "time_s", "pressure_mpa")
_MEASURED = ("x_mm", "y_mm", "z_mm")
_TRIPLES = ("model", "sim", "meas", "res_sim", "res_meas")

#: Columns of the replay log, in order.
LOG_COLUMNS = (
    ["sequence_id", "step", "twin_step", "time_s", "pressure_mpa"]
    + [f"{kind}_{a}_mm" for kind in _TRIPLES for a in AXES]
    + ["sim_step", "lag_steps", "lag_s", "n_alarms", "alarms", "events", "step_latency_us"]
)


def _ordered(run: pd.DataFrame) -> pd.DataFrame:
    missing = [c for c in _REQUIRED if c not in run.columns]
    if missing:
        raise ValueError(f"the run table lacks column(s) {missing}; it has {list(run.columns)}")
    if len(run) == 0:
        raise ValueError("the run table has no rows")
    return run.sort_values(["sequence_id", "step"], kind="stable").reset_index(drop=True)


def replay(
    twin: Twin,
    run: pd.DataFrame,
    *,
    measured: bool = True,
    realtime: bool = False,
    speed: float = 1.0,
    progress: bool = True,
) -> pd.DataFrame:
    """Stream ``run`` through ``twin`` and return the log (columns :data:`LOG_COLUMNS`).

    Parameters
    ----------
    twin : Twin
        Reset before the replay.
    run : DataFrame
        Tidy table of one angle (the caller selects it); measured tip columns are used when
        present and ``measured``.
    measured : bool
        Feed the recorded tip to the twin as measurements (residuals, alarms, adaptation).
    realtime : bool
        Keep the recorded pace.
    speed : float
        Pace factor for ``realtime`` (> 0; 2 replays twice as fast).
    progress : bool
        Show a progress bar.

    Returns
    -------
    DataFrame
        One row per step: commands, model tip, simulator tip, measurement, both residuals,
        simulator lag, the alarms on after the step (``n_alarms``; ``alarms``: their
        ``"channel:axis"`` joined by ``;``), the detectors' events of the step (``events``:
        ``"kind:channel:axis"``, see :mod:`twin.alarms`) and the wall time of the twin's step in
        microseconds.
    """
    if not speed > 0.0:
        raise ValueError(f"speed must be > 0, got {speed!r}")
    run = _ordered(run)
    use_meas = measured and all(c in run.columns for c in _MEASURED)
    n = len(run)
    seq = run["sequence_id"].to_numpy()
    t_s = run["time_s"].to_numpy(dtype=float)
    p = run["pressure_mpa"].to_numpy(dtype=float)
    meas = run[list(_MEASURED)].to_numpy(dtype=float) if use_meas else None
    hold = run["hold_s"].to_numpy(dtype=float) if "hold_s" in run.columns else None
    triples = np.full((n, len(_TRIPLES), 3), np.nan)
    ints = np.zeros((n, 4), dtype=np.int64)  # twin_step, sim_step, lag_steps, n_alarms
    lag_s = np.full(n, np.nan)
    latency_us = np.zeros(n)
    alarms: list[str] = [""] * n
    events: list[str] = [""] * n
    # wall-clock schedule: recorded time differences within a sequence, none between them
    gaps = np.where(np.r_[True, seq[1:] != seq[:-1]], 0.0, np.diff(t_s, prepend=t_s[0]))
    schedule = np.cumsum(np.maximum(gaps, 0.0)) / speed
    twin.reset()
    start = time.perf_counter()
    for i in tqdm(range(n), disable=not progress, desc="twin replay", unit="step"):
        if i > 0 and seq[i] != seq[i - 1]:
            twin.start_sequence()
        if realtime:
            wait = start + schedule[i] - time.perf_counter()
            if wait > 0.0:
                time.sleep(wait)
        t0 = time.perf_counter()
        out = twin.step(p[i], None if meas is None else meas[i],
                        hold_s=None if hold is None else hold[i])
        latency_us[i] = (time.perf_counter() - t0) * 1e6
        triples[i, 0], triples[i, 1], triples[i, 3] = (
            out.model_mm, out.simulator_mm, out.residual_sim_mm)
        if out.measurement_mm is not None:
            triples[i, 2], triples[i, 4] = out.measurement_mm, out.residual_meas_mm
        ints[i] = (out.step, out.simulator_step, out.lag_steps, len(out.active))
        lag_s[i] = out.lag_s
        if out.active:
            alarms[i] = ";".join(out.active)
        if out.alarms:
            events[i] = ";".join(e.label for e in out.alarms)
    columns: dict[str, Any] = {
        "sequence_id": seq,
        "step": run["step"].to_numpy(),
        "twin_step": ints[:, 0],
        "time_s": t_s,
        "pressure_mpa": p,
    }
    for k, kind in enumerate(_TRIPLES):
        for a, axis in enumerate(AXES):
            columns[f"{kind}_{axis}_mm"] = triples[:, k, a]
    columns |= {
        "sim_step": ints[:, 1],
        "lag_steps": ints[:, 2],
        "lag_s": lag_s,
        "n_alarms": ints[:, 3],
        "alarms": alarms,
        "events": events,
        "step_latency_us": latency_us,
    }
    return pd.DataFrame(columns, columns=LOG_COLUMNS)
