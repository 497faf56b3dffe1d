"""The calibrated dynamic FEA response: the calibrated static FEA surface with the dynamics a
quasi-static solve has not got (hysteresis, settling, creep, Mullins softening).

A quasi-static FEA gives the tip at a pressure; a printed TPU actuator's recorded tip also
depends on the pressure's history and the time since the last command. This module puts
standard, physically motivated dynamics behind the calibrated FEA surface, with a few
constants shared by every angle and fitted by least squares on the recordings at the printed
angles (:func:`fit_dynamic`). Per sequence (it starts at rest, 0 MPa, on virgin material) and
step ``k`` (command ``p_k`` held ``h_k`` seconds):

1. **Hysteresis** (rate-independent, Prandtl-Ishlinskii): the effective pressure ``p_h`` is
   the mean of ``n_play`` play operators of radii ``r_i = hysteresis_mpa i / n_play``.
2. **Pressure warp** (power law): ``q = p_ref (p_h / p_ref) ** exponent`` (1: none; it is a
   regulator or material nonlinearity, not a Mooney-Rivlin constant).
3. **Static FEA**: the static displacement is the nominal FEA curve read at
   ``q / (scale f_k)``: a material ``scale`` times stiffer answers ``p`` as the nominal one
   answers ``p / scale`` (exact, :mod:`studies.calibration`), and Mullins softening is a
   stiffness factor ``f_k = 1 + (mullins_ratio - 1)(1 - d_k)`` with
   ``d_k = min(1, peak_k / p_ref)(1 - exp(-cycles_k / mullins_cycles))`` (``peak_k`` the
   largest command so far, ``cycles_k`` the pressure peaks passed; virgin material is
   ``mullins_ratio`` times stiffer): ``u_k = tip(theta, q_k / (scale f_k)) - tip(theta, 0)``.
4. **Relaxation** (a two-term Prony series of the displacement): two first-order stages
   follow ``u_k``, a fast one of time constant ``tau_k = settle_tau_s (1 + rate_gain
   rate_k / rate_ref_mpa_s)`` carrying ``1 - creep_fraction`` (``rate_k = |p_k - p_(k-1)| /
   h_(k-1)`` MPa/s, the first step over its own hold) and a slow creep of ``creep_tau_s``
   carrying ``creep_fraction``; exact between the piecewise-constant commands.
5. The position at the end of each hold (where a camera records the step) is
   ``tip(theta, 0) + stages``; :attr:`DynamicResponse.recording_offset_mm` is the frame of
   the recordings it was fitted to (the camera's zero error), kept apart from the response.

**Honesty.** These forms (PI play, two first-order stages, the power-law warp, the Mullins
factor) are the ones :mod:`studies.bench` makes its synthetic recordings with (the tests check
this module against it), so on the bench their fit can be close to exact by construction:
figures on the bench measure whether the constants are identifiable from four printed angles
and carry across angles, not whether the forms fit a real actuator. (The static part differs
from the bench's: the bench divides the FEA displacement by its stiffness ratio and by the
Mullins factor, this reads the FEA at a scaled pressure, as a stiffer material does; the two
agree where the FEA is linear in pressure.)

Two forms, equal to round-off (``tests/test_dynamic_prior.py``): the batch
:meth:`DynamicResponse.tip_sequence` / :meth:`DynamicResponse.tip_sequences` (whole sequences,
vectorised over them) and the online :meth:`DynamicResponse.step` (the caller owns a
:class:`DynamicState`; what a live twin runs).

>>> import numpy as np
>>> class Line:  # a toy "FEA curve": tip = (100, 0, -10 p) mm, p in MPa
...     def __init__(self, theta_deg): self.theta_deg, self.p_max_mpa = theta_deg, 0.6
...     def tip_at(self, p): return np.column_stack([np.full(len(p), 100.0),
...                                                  np.zeros(len(p)), -10.0 * np.asarray(p)])
>>> from fea.surface import AngleInterpolatedCurves
>>> surface = AngleInterpolatedCurves({t: Line(t) for t in (40.0, 80.0)})
>>> r = DynamicResponse(surface, DynamicParams(scale=2.0, hysteresis_mpa=0.0,
...                                            creep_fraction=0.0, settle_tau_s=1.0))
>>> tips = r.tip_sequence(60.0, [0.4, 0.4], [0.0, 1.0], hold_s=[1.0, 30.0])
>>> tips[:, 2].round(4).tolist()  # -2 mm static; 1 - exp(-1) of it after 1 s, settled later
[-1.2642, -2.0]
>>> state, tip = r.step(r.start(60.0), 0.4, 1.0)  # the same first step, online
>>> round(float(tip[2]), 4)
-1.2642
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from fea.surface import AngleInterpolatedCurves, CurveLike
from studies.calibration import CalibrationError, position_rmse

__all__ = ["DynamicCalibration", "DynamicParams", "DynamicResponse", "DynamicState",
           "fit_dynamic", "holds_of", "recording_holds"]

logger = logging.getLogger(__name__)

_POSITION = ["x_mm", "y_mm", "z_mm"]
#: Robust loss scale of the fit, mm (tracking outliers count linearly above it).
_LOSS_SCALE_MM = 1.0


@dataclass(frozen=True)
class DynamicParams:
    """The constants of the dynamic response (module docstring), shared by every angle.

    Attributes
    ----------
    scale
        Stiffness of the material over the nominal one (> 0): the FEA is read at ``p / scale``.
    exponent
        Power of the pressure warp (> 0; 1: none).
    hysteresis_mpa
        Largest play radius, MPa (in [0, 0.2]; 0: no hysteresis).
    n_play
        Play operators (>= 1; fixed, not fitted).
    settle_tau_s
        Fast settling time constant at rest rate, s (> 0).
    creep_fraction
        Share of a displacement change that arrives by slow creep, in [0, 1).
    creep_tau_s
        Creep time constant, s (> 0).
    rate_gain
        Rate dependence of the fast time constant (>= 0; 0: none).
    rate_ref_mpa_s
        Reference pressure rate of that law, MPa/s (> 0; fixed, only the gain is fitted).
    mullins_ratio
        Virgin over stabilised stiffness (>= 1; 1: no Mullins softening).
    mullins_cycles
        Load cycles over which the softening completes, e-folding (> 0).
    p_ref_mpa
        Reference pressure of the warp and of the softening's peak, MPa (> 0; fixed: the top
        of the command range).
    """

    scale: float = 1.0
    exponent: float = 1.0
    hysteresis_mpa: float = 0.0
    n_play: int = 5
    settle_tau_s: float = 1.0
    creep_fraction: float = 0.0
    creep_tau_s: float = 30.0
    rate_gain: float = 0.0
    rate_ref_mpa_s: float = 0.1
    mullins_ratio: float = 1.0
    mullins_cycles: float = 1.0
    p_ref_mpa: float = 0.6

    def __post_init__(self) -> None:
        rules = {
            "scale": self.scale > 0, "exponent": self.exponent > 0,
            "hysteresis_mpa": 0 <= self.hysteresis_mpa <= 0.2, "n_play": self.n_play >= 1,
            "settle_tau_s": self.settle_tau_s > 0, "creep_fraction": 0 <= self.creep_fraction < 1,
            "creep_tau_s": self.creep_tau_s > 0, "rate_gain": self.rate_gain >= 0,
            "rate_ref_mpa_s": self.rate_ref_mpa_s > 0, "mullins_ratio": self.mullins_ratio >= 1,
            "mullins_cycles": self.mullins_cycles > 0, "p_ref_mpa": self.p_ref_mpa > 0}
        bad = [f"{k} = {getattr(self, k)!r}" for k, ok in rules.items() if not ok]
        if bad:
            raise CalibrationError(f"DynamicParams: {', '.join(bad)} out of range (see the "
                                   "class docstring for what each takes)")

    def to_dict(self) -> dict:
        """The constants as a plain dict (JSON)."""
        return dataclasses.asdict(self)

    @property
    def radii_mpa(self) -> NDArray:
        """Play radii (n_play,) MPa."""
        return self.hysteresis_mpa * np.arange(1, self.n_play + 1) / self.n_play


@dataclass(frozen=True, eq=False)
class DynamicState:
    """Where one sequence stands between two commands (the caller owns it; see
    :meth:`DynamicResponse.step`).

    Attributes
    ----------
    theta_deg
        Angle of the actuator, degrees.
    play_mpa
        Output (n_play,) of every play operator, MPa.
    stages_mm
        Displacement (2, 3) of the fast and the slow relaxation stage, mm.
    pressure_mpa
        Last command, MPa (0 at rest).
    hold_s
        Hold of the last command, s (None before the first command).
    rising
        Whether the last command rose above the one before it.
    peak_mpa
        Largest command so far, MPa.
    cycles
        Pressure peaks passed (a rise followed by a fall).
    """

    theta_deg: float
    play_mpa: NDArray
    stages_mm: NDArray
    pressure_mpa: float = 0.0
    hold_s: float | None = None
    rising: bool = False
    peak_mpa: float = 0.0
    cycles: int = 0


def holds_of(time_s: ArrayLike, hold_s: ArrayLike | None = None) -> NDArray:
    """Hold (T,) s of every step: ``hold_s`` if given, else the time to the next command,
    the last step the median of the others (a single step: infinite, i.e. settled)."""
    if hold_s is not None:
        return np.asarray(hold_s, dtype=float)
    t = np.asarray(time_s, dtype=float)
    gaps = np.diff(t)
    last = np.median(gaps) if len(gaps) else np.inf
    return np.append(gaps, last)


def _settle(stages: NDArray, goal: NDArray, hold_s: float, taus_s: tuple[float, float],
            shares: tuple[float, float]) -> NDArray:
    """The two stages (2, 3) mm after ``hold_s`` s toward ``shares`` of ``goal`` (3,) mm."""
    out = np.empty_like(stages)
    for j in range(2):
        target = shares[j] * goal
        out[j] = target + (stages[j] - target) * np.exp(-hold_s / taus_s[j])
    return out


class DynamicResponse:
    """The calibrated dynamic FEA response (module docstring).

    Parameters
    ----------
    surface
        The NOMINAL FEA curves across angles (:class:`fea.surface.AngleInterpolatedCurves`);
        the material's scale is in ``params``.
    params
        The dynamic constants.
    recording_offset_mm
        Offset (3,) mm of the frame of the recordings the response was fitted to (the
        recorded minus the true position: a camera's zero error), which the response itself
        leaves out; a hybrid subtracts it from its training recordings
        (:class:`twin.hybrid.HybridModel`).

    Examples
    --------
    See the module docstring.
    """

    def __init__(self, surface: AngleInterpolatedCurves, params: DynamicParams,
                 recording_offset_mm: ArrayLike = (0.0, 0.0, 0.0)) -> None:
        self.surface = surface
        self.params = params
        self.recording_offset_mm = np.asarray(recording_offset_mm, dtype=float).reshape(3)

    def __repr__(self) -> str:
        return f"DynamicResponse({self.params!r})"

    def tip_at(self, theta_deg: float, pressure_mpa: ArrayLike) -> NDArray:
        """Settled tip (k, 3) mm on the stabilised material, no hysteresis, at pressures (k,)
        MPa (the static surface: the calibrated FEA with the warp)."""
        p = np.atleast_1d(np.asarray(pressure_mpa, dtype=float))
        return self._static(theta_deg, p, np.ones(len(p))) + self._rest(theta_deg)

    def _rest(self, theta_deg: float) -> NDArray:
        return self.surface.tip_at(theta_deg, [0.0])[0]

    def _static(self, theta_deg: float, p_eff_mpa: NDArray, softening: NDArray) -> NDArray:
        """Static displacement (k, 3) mm at effective pressures (k,) and Mullins factors (k,)."""
        prm = self.params
        q = prm.p_ref_mpa * np.clip(p_eff_mpa / prm.p_ref_mpa, 0.0, None) ** prm.exponent
        read = q / (prm.scale * softening)
        top = float(getattr(next(iter(self.surface.curves.values())), "p_max_mpa", np.inf))
        return self.surface.tip_at(theta_deg, np.minimum(read, top)) - self._rest(theta_deg)

    def _shares(self) -> tuple[float, float]:
        return 1.0 - self.params.creep_fraction, self.params.creep_fraction

    def tip_sequence(self, theta_deg: float, pressure_mpa: ArrayLike, time_s: ArrayLike, *,
                     hold_s: ArrayLike | None = None) -> NDArray:
        """Tip (T, 3) mm at the end of every hold of one sequence from rest (batch form).

        Parameters
        ----------
        theta_deg
            Angle, degrees (within the surface's span).
        pressure_mpa
            Commands (T,) MPa.
        time_s
            Step times (T,) s (when each command was given).
        hold_s
            Holds (T,) s; default :func:`holds_of` ``(time_s)`` (the last step's is then the
            median of the others).
        """
        return self.tip_sequences([theta_deg], [pressure_mpa], [time_s],
                                  None if hold_s is None else [hold_s])[0]

    def tip_sequences(self, theta_deg: ArrayLike, pressure_mpa: list, time_s: list,
                      hold_s: list | None = None) -> list[NDArray]:
        """:meth:`tip_sequence` of many sequences at once: angles (n,) degrees and per
        sequence commands (T_i,) MPa, step times (T_i,) s and (optionally) holds (T_i,) s;
        returns tips (T_i, 3) mm."""
        n = len(pressure_mpa)
        holds = [holds_of(t, None if hold_s is None else hold_s[i])
                 for i, t in enumerate(time_s)]
        p = [np.asarray(v, dtype=float) for v in pressure_mpa]
        for i in range(n):
            if p[i].ndim != 1 or p[i].shape != holds[i].shape:
                raise CalibrationError(f"sequence {i}: pressure_mpa and the step times must be "
                                       f"(T,) alike, got {p[i].shape} and {holds[i].shape}")
        lengths = [len(v) for v in p]
        width = max(lengths)
        # padded past each sequence's end (its last command held on): the response is causal
        P = np.array([np.pad(v, (0, width - len(v)), mode="edge") for v in p])
        H = np.array([np.pad(h, (0, width - len(h)), constant_values=1.0) for h in holds])
        tips = self._batch(np.asarray(theta_deg, dtype=float).reshape(n), P, H)
        return [tips[i, :lengths[i]] for i in range(n)]

    def _batch(self, thetas: NDArray, p: NDArray, holds: NDArray) -> NDArray:
        """Tips (n, T, 3) mm of sequences (n, T) of commands MPa and holds s at angles (n,)."""
        prm = self.params
        n, width = p.shape
        play = np.zeros((n, prm.n_play))
        p_eff = np.empty_like(p)
        for k in range(width):
            play = np.maximum(p[:, k, None] - prm.radii_mpa,
                              np.minimum(p[:, k, None] + prm.radii_mpa, play))
            p_eff[:, k] = play.mean(axis=1)
        previous = np.hstack([np.zeros((n, 1)), p[:, :-1]])
        rising = p > previous
        peaks = np.hstack([np.zeros((n, 1), bool), rising[:, :-1] & ~rising[:, 1:]])
        softened = np.minimum(1.0, np.maximum.accumulate(p, axis=1) / prm.p_ref_mpa) * (
            1.0 - np.exp(-np.cumsum(peaks, axis=1) / prm.mullins_cycles))
        factor = 1.0 + (prm.mullins_ratio - 1.0) * (1.0 - softened)
        rate = np.abs(p - previous) / np.hstack([holds[:, :1], holds[:, :-1]])
        fast = prm.settle_tau_s * (1.0 + prm.rate_gain * rate / prm.rate_ref_mpa_s)
        goals = np.empty((n, width, 3))
        rests = np.empty((n, 3))
        for theta in np.unique(thetas):
            at = thetas == theta
            goals[at] = self._static(theta, p_eff[at].ravel(), factor[at].ravel()).reshape(
                -1, width, 3)
            rests[at] = self._rest(theta)
        shares = np.array(self._shares())[:, None]  # (2, 1)
        stages = np.zeros((n, 2, 3))
        out = np.empty((n, width, 3))
        for k in range(width):
            taus = np.column_stack([fast[:, k], np.full(n, prm.creep_tau_s)])  # (n, 2)
            decay = np.exp(-holds[:, k, None] / taus)[:, :, None]
            target = shares * goals[:, k, None, :]
            stages = target + (stages - target) * decay
            out[:, k] = stages.sum(axis=1)
        return out + rests[:, None, :]

    def start(self, theta_deg: float) -> DynamicState:
        """The state of a sequence at rest (0 MPa, settled, virgin material)."""
        return DynamicState(float(theta_deg), np.zeros(self.params.n_play), np.zeros((2, 3)))

    def step(self, state: DynamicState, pressure_mpa: float, hold_s: float
             ) -> tuple[DynamicState, NDArray]:
        """Command ``pressure_mpa`` MPa and hold it ``hold_s`` s (online form).

        Returns the state at the end of the hold and the tip (3,) mm there. ``state`` is
        not changed, so the position ``dt`` after a command is ``step(state, p, dt)[1]``
        with the state before it; a twin commits the state of the full hold when the next
        command arrives. (The fast time constant reads the previous hold; the first
        command's reads its own, ``hold_s``.)
        """
        prm = self.params
        p = float(pressure_mpa)
        play = np.maximum(p - prm.radii_mpa, np.minimum(p + prm.radii_mpa, state.play_mpa))
        rising = p > state.pressure_mpa
        cycles = state.cycles + int(state.rising and not rising)
        peak = max(state.peak_mpa, p)
        softened = min(1.0, peak / prm.p_ref_mpa) * (1.0 - np.exp(-cycles / prm.mullins_cycles))
        factor = 1.0 + (prm.mullins_ratio - 1.0) * (1.0 - softened)
        goal = self._static(state.theta_deg, np.array([play.mean()]), np.array([factor]))[0]
        previous_hold = float(hold_s) if state.hold_s is None else state.hold_s
        rate = abs(p - state.pressure_mpa) / previous_hold
        fast = prm.settle_tau_s * (1.0 + prm.rate_gain * rate / prm.rate_ref_mpa_s)
        stages = _settle(state.stages_mm, goal, float(hold_s), (fast, prm.creep_tau_s),
                         self._shares())
        new = DynamicState(state.theta_deg, play, stages, p, float(hold_s), rising, peak, cycles)
        return new, stages.sum(axis=0) + self._rest(state.theta_deg)


def recording_holds(recordings: pd.DataFrame) -> pd.DataFrame:
    """The recordings sorted by sequence and step, with ``hold_s`` (s) of every step: the
    column if present, else the time to the next step (NaN for a sequence's last: unknown)."""
    need = {"sequence_id", "step", "time_s", "theta_deg", "pressure_mpa", *_POSITION}
    missing = need - set(recordings.columns)
    if missing:
        raise CalibrationError(f"recordings: missing column(s) {sorted(missing)}; a dynamic "
                               f"calibration needs {sorted(need)} (the tidy schema)")
    rows = recordings.sort_values(["sequence_id", "step"]).reset_index(drop=True)
    if "hold_s" not in rows.columns:
        rows["hold_s"] = -rows.groupby("sequence_id")["time_s"].diff(-1)
    return rows


@dataclass
class DynamicCalibration:
    """A fitted dynamic response and how well it fits.

    Attributes
    ----------
    response
        The fitted :class:`DynamicResponse` (its ``recording_offset_mm`` the mean offset).
    offsets_mm
        Fitted tip offset (3,) mm per printed angle: the camera's zero error plus that
        print's own offset; their mean is the response's ``recording_offset_mm``.
    residual_mm
        RMSE of the fit at the printed angles, mm (``x, y, z, 3d``), every fitted sample.
    static_residual_mm
        The same for the static calibration it starts from (its scale and offsets, no
        dynamics), on the same samples.
    n_rows
        Samples fitted (steps with a known hold).
    n_evals
        Evaluations of the model the least squares took.
    wall_s
        Time of the fit, s.
    fitted
        Names of the fitted constants.
    """

    response: DynamicResponse
    offsets_mm: dict[float, list[float]]
    residual_mm: dict[str, float]
    static_residual_mm: dict[str, float]
    n_rows: int
    n_evals: int
    wall_s: float
    fitted: tuple[str, ...] = field(default=())

    def record(self) -> dict:
        """Plain data for a report or JSON."""
        return {"params": self.response.params.to_dict(),
                "recording_offset_mm": self.response.recording_offset_mm.tolist(),
                "offsets_mm": {f"{t:g}": v for t, v in self.offsets_mm.items()},
                "residual_mm": self.residual_mm, "static_residual_mm": self.static_residual_mm,
                "n_rows": self.n_rows, "n_evals": self.n_evals, "wall_s": self.wall_s,
                "fitted": list(self.fitted)}


#: The fitted constants: (name, start, lower, upper); ``scale`` starts at the static fit.
_FREE = (("exponent", 1.0, 0.5, 2.0), ("hysteresis_mpa", 0.02, 0.0, 0.2),
         ("settle_tau_s", 1.0, 0.02, 30.0), ("creep_fraction", 0.05, 0.0, 0.5),
         ("creep_tau_s", 20.0, 2.0, 300.0))
_RATE = (("rate_gain", 0.5, 0.0, 20.0),)
_MULLINS = (("mullins_ratio", 1.1, 1.0, 2.0), ("mullins_cycles", 2.0, 0.2, 20.0))


def fit_dynamic(
    recordings: pd.DataFrame,
    curves: AngleInterpolatedCurves | Mapping[float, CurveLike],
    *,
    rate: bool = True,
    mullins: bool = True,
    n_play: int = 5,
    p_ref_mpa: float = 0.6,
) -> DynamicCalibration:
    """Fit the dynamic response to recordings at the printed angles (least squares).

    The constants (:class:`DynamicParams`: scale, exponent, hysteresis, the two stages, and
    with ``rate`` the rate gain, with ``mullins`` the Mullins ratio and cycles) are shared by
    every angle; a tip offset per printed angle is fitted beside them. Every recorded sample
    whose hold is known counts (transients too: the dynamics are what is fitted), with a
    robust loss against tracking outliers. The scale starts from the static calibration
    (:func:`studies.calibration.calibrate`, settled samples), the rest from generic values.

    Parameters
    ----------
    recordings
        Tidy recordings at the printed angles (``sequence_id, step, time_s, theta_deg,
        pressure_mpa, x_mm, y_mm, z_mm``; ``hold_s`` if known, see :func:`recording_holds`),
        mm, MPa, s.
    curves
        The nominal FEA curves at (at least) the recorded angles, and at the angles the
        response will be asked about.
    rate, mullins
        Fit the rate-dependent settling, the Mullins softening.
    n_play, p_ref_mpa
        Fixed: play operators, reference pressure (MPa).

    Returns
    -------
    DynamicCalibration
    """
    from fea.presets import TPU_95A
    from studies.calibration import calibrate

    start = time.perf_counter()
    surface = curves if isinstance(curves, AngleInterpolatedCurves) else \
        AngleInterpolatedCurves(dict(curves))
    rows = recording_holds(recordings)
    static = calibrate(rows, surface, TPU_95A, ("scale",))
    free = _FREE + (_RATE if rate else ()) + (_MULLINS if mullins else ())
    names = ("scale",) + tuple(f[0] for f in free)
    thetas = sorted(float(t) for t in rows["theta_deg"].unique())
    groups = [g for _, g in rows.groupby("sequence_id", sort=True)]
    seq_thetas = np.array([float(g["theta_deg"].iloc[0]) for g in groups])
    which = np.searchsorted(thetas, seq_thetas)
    pressures = [g["pressure_mpa"].to_numpy(float) for g in groups]
    times = [g["time_s"].to_numpy(float) for g in groups]
    holds = [g["hold_s"].to_numpy(float) for g in groups]
    known = np.concatenate([np.isfinite(h) for h in holds])
    holds = [np.where(np.isfinite(h), h, np.nanmedian(h) if np.isfinite(h).any() else 1.0)
             for h in holds]
    recorded = np.concatenate([g[_POSITION].to_numpy(float) for g in groups])
    rows_of = np.repeat(which, [len(p) for p in pressures])
    base = DynamicParams(n_play=n_play, p_ref_mpa=p_ref_mpa)

    def residual_of(prm: DynamicParams, offsets: NDArray) -> NDArray:
        """Model minus recording (n_rows, 3) mm over the samples with a known hold."""
        tips = DynamicResponse(surface, prm).tip_sequences(seq_thetas, pressures, times, holds)
        return (np.concatenate(tips) + offsets[rows_of] - recorded)[known]

    def unpack(x: NDArray) -> tuple[DynamicParams, NDArray]:
        prm = dataclasses.replace(base, **{k: float(v) for k, v in zip(names, x, strict=False)})
        return prm, x[len(names):].reshape(-1, 3)

    static_offsets = np.array([static.offsets_mm[t] for t in thetas])
    x0 = np.r_[static.scale, [f[1] for f in free], static_offsets.ravel()]
    s_min = float(rows["pressure_mpa"].max()) / min(
        float(getattr(c, "p_max_mpa", np.inf)) for c in surface.curves.values())
    n_off = static_offsets.size
    lower = np.r_[max(s_min, 0.1), [f[2] for f in free], np.full(n_off, -np.inf)]
    upper = np.r_[10.0, [f[3] for f in free], np.full(n_off, np.inf)]
    sol = least_squares(lambda x: residual_of(*unpack(x)).ravel(),
                        np.clip(x0, lower + 1e-6, upper - 1e-6), bounds=(lower, upper),
                        loss="soft_l1", f_scale=_LOSS_SCALE_MM, x_scale="jac")
    prm, off = unpack(sol.x)
    camera = off.mean(axis=0)
    response = DynamicResponse(surface, prm, recording_offset_mm=camera)
    logger.info("dynamic calibration: %s; offset %s mm; %d evaluations", prm, camera.round(3),
                sol.nfev)
    settled = dataclasses.replace(base, scale=static.scale, settle_tau_s=1e-6)
    return DynamicCalibration(
        response=response, offsets_mm={t: off[i].tolist() for i, t in enumerate(thetas)},
        residual_mm=position_rmse(residual_of(prm, off)),
        static_residual_mm=position_rmse(residual_of(settled, static_offsets)),
        n_rows=int(known.sum()), n_evals=int(sol.nfev), wall_s=time.perf_counter() - start,
        fitted=names)
