"""Residual alarms with a known false-alarm rate: a standardised CUSUM against a learned normal.

Per channel (model - simulator, model - measurement) and axis, every scored step turns the
residual r into a standardised innovation and feeds a two-sided CUSUM:

    e = r - n(p)                             innovation against the normal at this pressure
    z = clip(e / (s * sd(p, j)), -c, c)      sd: the model's predictive spread (CV residuals),
                                             j: step of the sequence, s: the run's scale
    S+ = min(2h, max(0, S+ + z - k)),  S- = min(2h, max(0, S- - z - k))

and an alarm goes on when ``max(S+, S-) > h`` and off when it falls below ``h / 2``. For
independent unit-normal z the mean number of steps between false alarms of one lane is
Siegmund's

    ARL0 = A / 2,   A = (exp(2 k b) - 2 k b - 1) / (2 k^2),   b = h + 1.166

(:func:`cusum_arl0`: 5.2e5 steps at the defaults k = 0.5, h = 12), and a shift of d sigmas is
found after about ``b / (d - k)`` steps (at least ``h / (c - k)`` = 6). The clip bounds what one
tracking outlier can add (c - k = 2 < h), so outliers do not alarm; a lasting fault does. A
model's residuals are neither independent nor normal, so the rate on a real run is measured
(``benchmarks/bench_alarms.py``), not assumed.

Measurement channels have a fourth lane, ``"gain"``, for faults that scale the actuator's travel
(a leak, a stiffening): such a change by a fraction g moves the residual by about
``g (yhat - y_rest)``, the model's displacement from rest (``y_rest``: the model's line in
pressure at 0 MPa). With ``w = (yhat - y_rest) / sigma`` per axis, the innovations pooled over
the axes, ``u = (z . w) / |w|``, have unit spread and a shift ``g |w|``, so a step is worth
``d = g0 |w| / s`` sigmas at the change ``g0 = gain_size`` the lane is tuned to (high pressures
carry the signal, low ones almost none), and the lane is the CUSUM of the log-likelihood ratio
of that change against none:

    S+ = min(2h', max(0, S+ + d (u / s - d / 2))),  S- likewise with -u,  alarm at h' = gain_h

(nats). The model's own gain error at an angle it was not trained on is constant in time and
sits in the learned normal; a fault changes the gain at one step.

The normal ``n(p) = a + b p`` per axis is a least-squares line over the pressure (the model's
error at an angle it was not trained on grows with the bending, like a gain): fitted on the
run's first ``warmup_steps`` scored steps, then with a memory of ``memory_steps`` steps, learning
from the clipped residual at every scored step, in alarm or not (so the normal never locks on
an old regime). The run's scale s per lane starts as the clipped RMS of the warm-up's
innovations about that line and then follows the run with the same memory; it is never below
the spread's ``floor`` (1 for a CV spread: a run is never judged tighter than the CV). Explicit
rules:

- **rest and holds**: a command outside the pressures the spread was measured on (0 MPa at
  rest: the model never saw it) or repeated more than ``max_repeats`` times in a row (the
  training sequences never hold a command) is not scored: the CUSUM and the normal wait;
- **sequence starts**: the spread of the first steps of a sequence is the CV's own wider one
  (:class:`twin.spread.PredictiveSpread`'s start factors), and they do not teach the normal;
- **a new normal**: an alarm lasting ``new_normal_steps`` scored steps ends with a
  ``"new_normal"`` event and the detector warms up again on the new level;
- **dropouts**: a NaN measurement is reported as a dropout (not a fault) and not scored.
"""

from __future__ import annotations

import logging
import math

from twin.alarms import AXES, AlarmEvent
from twin.cusum import DetectorSettings, cusum_arl0
from twin.spread import PredictiveSpread

__all__ = ["LANES", "DetectorSettings", "ResidualDetector", "cusum_arl0"]  # settings: twin.cusum

log = logging.getLogger(__name__)

_MAD = 1.4826
#: The lanes of a detector: the three axes and the displacement-scaling ("gain") projection.
LANES = (*AXES, "gain")
_CLIPPED_SD = 0.98  # sd of a unit normal clipped at 2.5 sd (the default clip)
_CACHE_SIZE = 4096  # spreads remembered by (command in kPa, sequence step)
_RESCALE_EVERY = 25  # scored steps between updates of the run's scale
_RIDGE = 1e-3  # MPa^2 x steps: holds the slope of the normal at 0 until pressures vary


class ResidualDetector:
    """Two-sided CUSUMs on one residual channel against a learned normal.

    The lanes are the axes x, y, z and, with ``model_mm`` given to :meth:`check`, ``"gain"``:
    the log-likelihood ratio of a change of the actuator's travel by ``gain_size`` (a leak, a
    stiffening or a softening), from the innovations of all axes projected on the model's
    displacement from rest over its spread (the module docstring), which sees such a fault
    sooner than any one axis.

    Parameters
    ----------
    channel : str
        Name carried by the events.
    spread : PredictiveSpread
        The model's predictive spread (:meth:`PredictiveSpread.unit` to learn it per run).
    settings : DetectorSettings
    nan_is_dropout : bool
        Report NaN residuals as dropouts (the measurement channel); otherwise they are
        ignored silently (a simulator that has not answered yet).

    Attributes
    ----------
    counts : dict[str, int]
        Fault onsets per lane since the last :meth:`reset`.
    active : list[bool]
        Whether each lane (x, y, z, gain) is in alarm now.
    statistic : list[float]
        ``max(S+, S-)`` per lane after the last scored step, sigmas.
    baseline_mm, sigma_mm : list[float]
        The normal and the spread of the last scored step per axis, mm (for a band).
    status : str
        ``"warmup"``, ``"scored"``, ``"rest"`` (not scored: rest or hold) or ``"dropout"``.
    n_outliers : int
        Scored steps clipped on some axis (single tracking outliers and the like).
    """

    def __init__(self, channel: str, spread: PredictiveSpread,
                 settings: DetectorSettings | None = None, *, nan_is_dropout: bool = False
                 ) -> None:
        self.channel = channel
        self.spread = spread
        self.settings = settings or DetectorSettings()
        self.nan_is_dropout = nan_is_dropout
        lo, hi = spread.pressure_range_mpa
        tol = 1e-9
        self._p_range = (lo - tol, hi + tol)
        self._sd_cache: dict[tuple[int, int], list[float]] = {}
        self._n_start = len(spread.start_factor)
        s = self.settings
        self._constants = (s.clip, s.k, s.h, 1.0 - 1.0 / s.memory_steps, s.min_sigma_mm,
                           s.gain_size, s.gain_h)
        self.reset()

    def reset(self) -> None:
        """A new run: forget the normal, the scale, the CUSUMs and the counts."""
        self.counts = dict.fromkeys(LANES, 0)
        self.n_outliers = 0
        self._last_p = math.nan
        self._repeats = 0
        self._dropout_start = -1
        self.status = "warmup"
        self._restart()

    def _restart(self) -> None:
        """Warm up again (a run's start, or a new normal)."""
        self._w = [0.0, 0.0, 0.0]  # weighted sums of 1, p, p^2
        self._t = [[0.0, 0.0] for _ in range(6)]  # of r and p r per axis, then of the model's y
        self._warm: list[tuple] = []  # (p, sd, r, model y) of the warm-up's steps
        self._n_scored = 0
        self._scale = [1.0, 1.0, 1.0, 1.0]
        self._var = [1.0, 1.0, 1.0, 1.0]
        self._pos = [0.0, 0.0, 0.0, 0.0]
        self._neg = [0.0, 0.0, 0.0, 0.0]
        self._alarm_steps = [0, 0, 0, 0]
        self.active = [False, False, False, False]
        self.statistic = [0.0, 0.0, 0.0, 0.0]
        self.baseline_mm = [0.0, 0.0, 0.0]
        self.sigma_mm = [math.nan, math.nan, math.nan]

    def _sd(self, p: float, seq_step: int) -> list[float]:
        """The spread at a command (to 1 kPa) and sequence step, from a cache keyed by both."""
        key = (round(p * 1000.0), seq_step if seq_step < self._n_start else self._n_start)
        sd = self._sd_cache.get(key)
        if sd is None:
            if len(self._sd_cache) > _CACHE_SIZE:
                self._sd_cache.clear()
            sd = self.spread.sigma_mm(key[0] / 1000.0, key[1])
            self._sd_cache[key] = sd
        return sd

    def _line(self, p: float, first: int) -> list[float]:
        """The weighted least-squares lines a + b p of sums ``first:first + 3`` at ``p``."""
        s0, s1, s2 = self._w
        det = s0 * (s2 + _RIDGE) - s1 * s1
        if s0 <= 0.0 or det <= 0.0:
            return [0.0, 0.0, 0.0]
        out = []
        for t0, t1 in self._t[first:first + 3]:
            slope = (s0 * t1 - s1 * t0) / det
            out.append((t0 - slope * s1) / s0 + slope * p)
        return out

    def _learn(self, p: float, values: list[float], forget: float) -> None:
        """Add the point (p, values (6,)) to the weighted sums (older ones x ``forget``)."""
        s0, s1, s2 = self._w
        self._w = [forget * s0 + 1.0, forget * s1 + p, forget * s2 + p * p]
        for t, v in zip(self._t, values, strict=False):
            t[0] = forget * t[0] + v
            t[1] = forget * t[1] + p * v

    def check(self, step: int, residual_mm, pressure_mpa: float, seq_step: int,
              model_mm=None) -> tuple[AlarmEvent, ...]:
        """Score one residual.

        Parameters
        ----------
        step : int
            Twin step, for the events.
        residual_mm : sequence of 3 floats
            The residual (x, y, z), mm; NaN: no value (dropout or no answer).
        pressure_mpa : float
            The command of this step, MPa.
        seq_step : int
            Steps since the start of the current sequence (0 at its first).
        model_mm : sequence of 3 floats, optional
            The model's tip at this step, mm: turns on the ``"gain"`` lane.

        Returns
        -------
        tuple of AlarmEvent
            What changed at this step (usually nothing).
        """
        r = residual_mm.tolist() if hasattr(residual_mm, "tolist") else list(residual_mm)
        if pressure_mpa == self._last_p:  # holds: the same command again
            self._repeats += 1
        else:
            self._repeats = 0
            self._last_p = pressure_mpa
        lo, hi = self._p_range
        scored = lo <= pressure_mpa <= hi and self._repeats <= self.settings.max_repeats
        if math.isnan(r[0] + r[1] + r[2]):
            return self._missing(step)
        events: tuple[AlarmEvent, ...] = ()
        if self._dropout_start >= 0:
            events = (AlarmEvent(step, self.channel, "xyz", "dropout_end", math.nan, math.nan,
                                 math.nan, float(step - self._dropout_start)),)
            log.info("%s dropout ended at step %d after %d steps", self.channel, step,
                     step - self._dropout_start)
            self._dropout_start = -1
        if not scored:
            self.status = "rest"
            return events
        if self._n_scored < self.settings.warmup_steps:
            return events + self._warm_up(r, pressure_mpa, seq_step, model_mm)
        return events + self._score(step, r, pressure_mpa, seq_step, model_mm)

    def _warm_up(self, r: list[float], p: float, seq_step: int, model_mm) -> tuple:
        """A warm-up step: learn the normal (and the model's line), keep the step for the scale."""
        s = self.settings
        sd = self._sd(p, seq_step)
        normal = self._line(p, 0)
        floor = max(self.spread.floor, 1.0)
        learned = [0.0] * 6
        for a in range(3):
            e = r[a] - normal[a]
            limit = s.clip * sd[a] * floor
            learned[a] = normal[a] + max(-limit, min(limit, e))
            self.baseline_mm[a] = normal[a]
            self.sigma_mm[a] = max(sd[a], s.min_sigma_mm)
        y = None
        if model_mm is not None:
            y = model_mm.tolist() if hasattr(model_mm, "tolist") else list(model_mm)
            learned[3:] = y
        if seq_step >= len(self.spread.start_factor):  # a sequence's start is no normal
            self._learn(p, learned, 1.0)
        self._n_scored += 1
        self.status = "warmup"
        self._warm.append((p, sd, r, y))
        if self._n_scored == s.warmup_steps:
            self._end_warmup()
        return ()

    def _score(self, step: int, r: list[float], p: float, seq_step: int, model_mm) -> tuple:
        """A scored step: the CUSUMs, then the normal and the scale learn from it."""
        sd = self._sd(p, seq_step)
        s0, s1, s2 = self._w
        det = s0 * (s2 + _RIDGE) - s1 * s1
        inv_det = 1.0 / det if det > 0.0 and s0 > 0.0 else 0.0  # no data yet: the normal is 0
        inv_s0 = 1.0 / s0 if s0 > 0.0 else 0.0
        t, base, sig = self._t, self.baseline_mm, self.sigma_mm
        scale, var = self._scale, self._var
        clip, k_axis, h_axis, keep, min_sigma, gain_size, gain_h = self._constants
        new = 1.0 - keep
        z = [0.0, 0.0, 0.0, 0.0]
        lanes = 3
        learn = seq_step >= self._n_start
        w_sum = w_dot = delta = 0.0
        y = None
        if model_mm is not None:
            y = model_mm.tolist() if hasattr(model_mm, "tolist") else list(model_mm)
        for a in range(3):
            ta = t[a]
            t0, t1 = ta
            slope = (s0 * t1 - s1 * t0) * inv_det
            normal = (t0 - slope * s1) * inv_s0 + slope * p
            e = r[a] - normal
            sigma = sd[a] * scale[a]
            if sigma < min_sigma:
                sigma = min_sigma
            za = z[a] = e / sigma
            base[a] = normal
            sig[a] = sigma
            u = e / sd[a]
            cap = clip * scale[a]
            var[a] = keep * var[a] + new * (u * u if -cap < u < cap else cap * cap)
            if learn:
                limit = clip * sigma
                used = normal + (e if -limit < e < limit else (limit if e > 0 else -limit))
                ta[0] = keep * t0 + used
                ta[1] = keep * t1 + p * used
            if y is not None:
                m0, m1 = t[3 + a]
                m_slope = (s0 * m1 - s1 * m0) * inv_det
                w = (y[a] - (m0 - m_slope * s1) * inv_s0) / sigma  # displacement over spread
                w_sum += w * w
                w_dot += za * w
        if y is not None:
            if w_sum > 0.0:
                norm = math.sqrt(w_sum)
                u = w_dot / norm
                z[3] = u / scale[3]
                delta = gain_size * norm / scale[3]  # the shift of z[3] at the tuned change
                cap = clip * scale[3]
                var[3] = keep * var[3] + new * (u * u if -cap < u < cap else cap * cap)
                lanes = 4
            if learn:
                for a in range(3):
                    ta = t[3 + a]
                    ta[0] = keep * ta[0] + y[a]
                    ta[1] = keep * ta[1] + p * y[a]
        if learn:
            self._w = [keep * s0 + 1.0, keep * s1 + p, keep * s2 + p * p]
        self._n_scored += 1
        if self._n_scored % _RESCALE_EVERY == 0:
            self._rescale()
        self.status = "scored"
        events: tuple[AlarmEvent, ...] = ()
        pos, neg, stat, active = self._pos, self._neg, self.statistic, self.active
        c, k, h = 1.0, k_axis, h_axis
        clipped = False
        for a in range(lanes):
            za = z[a]
            if za > clip:
                za, clipped = clip, True
            elif za < -clip:
                za, clipped = -clip, True
            if a == 3:  # the gain lane: the log-likelihood ratio, c (z - c / 2)
                c, k, h = delta, 0.5, gain_h
            cap = 2.0 * h
            up = pos[a] + c * (za - k * c)
            down = neg[a] - c * (za + k * c)
            pos[a] = cap if up > cap else (up if up > 0.0 else 0.0)
            neg[a] = cap if down > cap else (down if down > 0.0 else 0.0)
            st = stat[a] = pos[a] if pos[a] > neg[a] else neg[a]
            if st > h:
                self._alarm_steps[a] += 1
                if not active[a]:
                    events += self._onset(step, a, r)
            elif active[a] and st < 0.5 * h:  # hysteresis: no chatter about the threshold
                active[a] = False
                self._alarm_steps[a] = 0
                events += (self._event(step, a, "cleared", r),)
        self.n_outliers += clipped
        if events or active[0] or active[1] or active[2] or active[3]:
            if max(self._alarm_steps) >= self.settings.new_normal_steps:
                events += self._new_normal(step, r)
        return events

    def _onset(self, step: int, lane: int, r: list[float]) -> tuple[AlarmEvent, ...]:
        self.active[lane] = True
        self.counts[LANES[lane]] += 1
        log.warning("fault alarm at step %d: %s %s, CUSUM %.1f > %g", step, self.channel,
                    LANES[lane], self.statistic[lane],
                    self.settings.gain_h if lane == 3 else self.settings.h)
        return (self._event(step, lane, "fault", r),)

    def _end_warmup(self) -> None:
        """The run's scale: the robust spread of the warm-up's steps about the learned normal."""
        axes: list[list[float]] = [[], [], []]
        gain: list[float] = []
        floor = max(self.spread.floor, 1e-6)
        for p, sd, r, _ in self._warm:
            normal = self._line(p, 0)
            for a in range(3):
                axes[a].append((r[a] - normal[a]) / sd[a])
        clip = self.settings.clip
        self._var = [_clipped_ms(v, clip) for v in axes] + [1.0]
        self._rescale()
        for p, sd, r, y in self._warm:
            if y is None:
                continue
            normal, rest = self._line(p, 0), self._line(0.0, 3)
            sigma = [sd[a] * max(floor, self._scale[a]) for a in range(3)]
            w = [(y[a] - rest[a]) / sigma[a] for a in range(3)]
            norm = math.sqrt(sum(v * v for v in w))
            if norm > 0.0:
                gain.append(sum((r[a] - normal[a]) / sigma[a] * w[a] for a in range(3)) / norm)
        self._var[3] = _clipped_ms(gain, clip) if len(gain) >= 2 else 1.0
        self._rescale()
        self._warm = []

    def _rescale(self) -> None:
        floor = max(self.spread.floor, 1e-6)
        self._scale = [max(floor, math.sqrt(v) / _CLIPPED_SD) for v in self._var]

    def _event(self, step: int, lane: int, kind: str, r: list[float]) -> AlarmEvent:
        a = min(lane, 2)
        if lane == 3:  # the gain lane: the residual's norm against the normal's
            res = math.dist(r, [0.0, 0.0, 0.0])
            base, sigma = math.dist(self.baseline_mm, [0.0, 0.0, 0.0]), math.nan
            return AlarmEvent(step, self.channel, "gain", kind, res, base, sigma,
                              self.statistic[lane])
        return AlarmEvent(step, self.channel, LANES[lane], kind, r[a], self.baseline_mm[a],
                          self.sigma_mm[a], self.statistic[lane])

    def _missing(self, step: int) -> tuple[AlarmEvent, ...]:
        if not self.nan_is_dropout:
            return ()
        self.status = "dropout"
        if self._dropout_start >= 0:
            return ()
        self._dropout_start = step
        log.info("%s dropout from step %d", self.channel, step)
        return (AlarmEvent(step, self.channel, "xyz", "dropout", math.nan, math.nan, math.nan,
                           0.0),)

    def _new_normal(self, step: int, r: list[float]) -> tuple[AlarmEvent, ...]:
        events = tuple(self._event(step, lane, "new_normal", r)
                       for lane in range(4) if self.active[lane])
        log.warning("%s: an alarm lasted %d steps; its level is the new normal (warming up "
                    "again from step %d)", self.channel, self.settings.new_normal_steps, step)
        self._restart()
        return events


def _clipped_ms(values: list[float], clip: float) -> float:
    """Mean square of ``values`` about their median, each clipped at ``clip`` robust sds."""
    v = sorted(values)
    med = v[len(v) // 2]
    cap = (clip * max(_robust_sd(values), 1e-12)) ** 2
    return sum(min((x - med) ** 2, cap) for x in v) / len(v)


def _robust_sd(values: list[float]) -> float:
    if len(values) < 2:
        return 1.0
    v = sorted(values)
    med = v[len(v) // 2]
    dev = sorted(abs(x - med) for x in v)
    return _MAD * dev[len(dev) // 2]
