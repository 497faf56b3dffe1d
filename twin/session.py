"""A live session: samples from a receiver step the twin; each step goes to a log and a board.

:func:`run_live` is the loop behind ``spatwin twin --listen``: every accepted sample is one twin
step (a new ``seq`` starts a new sequence from rest), logged as one CSV row
(:data:`LIVE_COLUMNS`, by :class:`twin.livelog.LineLog`) and pushed to the dashboard's state.
Its latency is the time from the datagram's arrival to the end of that work. A sample whose
pressure the simulator would refuse (outside its table) is counted as rejected, not stepped.
Each sample is the tip at the end of its command's hold, the command given at the previous
sample (at rig time 0 for the first): a model that needs each step's hold
(:class:`twin.settling.SettlingHybrid`) gets ``t_s`` minus the previous accepted sample's
``t_s`` (never below 0).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from twin.alarms import AXES
from twin.core import Twin

__all__ = ["LIVE_COLUMNS", "LiveSummary", "run_live"]

_log = logging.getLogger(__name__)

_TRIPLES = ("model", "sim", "meas", "res_sim", "res_meas")

#: Columns of the live log, in order.
LIVE_COLUMNS = (["n", "t_s", "seq", "twin_step", "pressure_mpa"]
                + [f"{kind}_{a}_mm" for kind in _TRIPLES for a in AXES]
                + ["n_alarms", "alarms", "events", "latency_us"])


@dataclass
class LiveSummary:
    """What a live session did.

    Attributes
    ----------
    n_steps : int
        Twin steps (one per accepted sample).
    wall_s : float
        Time from the first to the last step, s.
    latency_us : ndarray
        Per-step latency (arrival of the datagram to the end of its step, log row and board
        update), microseconds.
    stream : dict
        The receiver's counts (:meth:`twin.stream.StreamStats.as_dict`).
    alarm_counts : dict
        Fault onsets per channel and lane.
    events : list of str
        Every detector event, ``"step kind:channel:lane"``.
    """

    n_steps: int = 0
    wall_s: float = 0.0
    latency_us: np.ndarray = field(default_factory=lambda: np.zeros(0))
    stream: dict = field(default_factory=dict)
    alarm_counts: dict = field(default_factory=dict)
    events: list[str] = field(default_factory=list)

    def percentile_us(self, q: float) -> float:
        """A latency percentile, µs (NaN without steps)."""
        return float(np.percentile(self.latency_us, q)) if self.n_steps else math.nan


def _fmt(values) -> str:
    return ",".join("" if v != v else f"{v:.4f}" for v in values)  # v != v: NaN -> empty


def run_live(twin: Twin, receiver: Any, *, log: Any = None, board: Any = None
             ) -> LiveSummary:
    """Step ``twin`` with every sample of ``receiver`` until its stream ends.

    Parameters
    ----------
    twin : Twin
        Reset first.
    receiver : twin.stream.UdpReceiver (or anything with ``samples()`` and ``stats``)
    log : twin.livelog.LineLog, optional
        Gets one row per step.
    board : twin.dashboard.BoardState, optional
        Gets every step and event.
    """
    twin.reset()
    lo, hi = getattr(twin.simulator, "pressure_range_mpa", (-math.inf, math.inf))
    latency: list[float] = []
    events: list[str] = []
    last_seq = None
    last_t = 0.0  # rig time of the previous sample (when this one's command was given)
    first = last = math.nan
    nan3 = (math.nan, math.nan, math.nan)
    for sample, arrival in receiver.samples():
        if not lo <= sample.pressure_mpa <= hi:  # the simulator would refuse it
            receiver.stats.rejected += 1
            if receiver.stats.rejected <= 10:
                _log.warning("sample %d rejected: pressure %.4g MPa outside the simulator's "
                             "[%g, %g] MPa", sample.n, sample.pressure_mpa, lo, hi)
            continue
        if last_seq is not None and sample.seq != last_seq:
            twin.start_sequence()
        last_seq = sample.seq
        hold_s, last_t = max(sample.t_s - last_t, 0.0), sample.t_s
        out = twin.step(sample.pressure_mpa, sample.tip_mm, hold_s=hold_s)
        model = out.model_mm.tolist()
        meas = nan3 if out.measurement_mm is None else out.measurement_mm.tolist()
        res_meas = nan3 if out.residual_meas_mm is None else out.residual_meas_mm.tolist()
        labels = ";".join(e.label for e in out.alarms)
        if out.alarms:
            events.extend(f"{out.step} {e.label}" for e in out.alarms)
        if log is not None:
            log.append(f"{sample.n},{sample.t_s:.6f},{sample.seq},{out.step},"
                       f"{sample.pressure_mpa:.6f},{_fmt(model)},{_fmt(out.simulator_mm)},"
                       f"{_fmt(meas)},{_fmt(out.residual_sim_mm)},{_fmt(res_meas)},"
                       f"{len(out.active)},{';'.join(out.active)},{labels},"
                       f"{(time.perf_counter() - arrival) * 1e6:.1f}")
        if board is not None:
            board.push(out, sample, model, meas, res_meas, receiver.stats,
                       twin.detectors["measurement"])
        done = time.perf_counter()
        latency.append(done - arrival)
        if first != first:
            first = done
        last = done
    summary = LiveSummary(
        n_steps=len(latency), wall_s=0.0 if not latency else last - first,
        latency_us=np.array(latency) * 1e6, stream=receiver.stats.as_dict(),
        alarm_counts=twin.alarm_counts, events=events)
    if board is not None:
        board.finish(receiver.stats)
    return summary
