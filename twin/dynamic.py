"""The calibrated dynamic FEA response: the calibrated static FEA surface with the dynamics a
quasi-static solve has not got (hysteresis, settling, creep, Mullins softening).

A quasi-static FEA gives the tip at a pressure; a printed TPU actuator's recorded tip also
depends on the pressure's history and the time since the last command. This module puts
standard, physically motivated dynamics behind the calibrated FEA surface, with a few
constants shared by every angle and fitted by least squares on the recordings at the printed
angles (:func:`studies.dynamic_prior.fit_dynamic`). Per sequence (it starts at rest, 0 MPa, on
virgin material) and step ``k`` (command ``p_k`` held ``h_k`` seconds):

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
factor) are the ones :mod:`studies.bench` makes its synthetic recordings with (both take them
from :mod:`twin.lag`; the tests check this module against the bench), so on the bench their
fit can be close to exact by construction: figures on the bench measure whether the constants
are identifiable from four printed angles and carry across angles, not whether the forms fit a
real actuator. (The static part differs from the bench's: the bench divides the FEA
displacement by its stiffness ratio and by the Mullins factor, this reads the FEA at a scaled
pressure, as a stiffer material does; the two agree where the FEA is linear in pressure.)

Two forms, equal to round-off (``tests/test_dynamic_prior.py``): the batch
:meth:`DynamicResponse.tip_sequence` / :meth:`DynamicResponse.tip_sequences` (whole sequences,
vectorised over them) and the online :meth:`DynamicResponse.step` (the caller owns a
:class:`DynamicState`; what a live twin runs). As the prior of a :class:`twin.hybrid.HybridModel`
it takes inputs ``[pressure_mpa, theta_rad, hold_s]`` per step; :meth:`DynamicResponse.record`
and :meth:`DynamicResponse.from_record` keep it in a saved hybrid.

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
import hashlib
import json
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fea.surface import AngleInterpolatedCurves
from twin import lag
from twin.errors import TwinError

__all__ = ["DynamicParams", "DynamicResponse", "DynamicState", "holds_of"]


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
            raise TwinError(f"DynamicParams: {', '.join(bad)} out of range (see the class "
                            "docstring for what each takes)")

    def to_dict(self) -> dict:
        """The constants as a plain dict (JSON)."""
        return dataclasses.asdict(self)

    @property
    def radii_mpa(self) -> NDArray:
        """Play radii (n_play,) MPa."""
        return lag.pi_radii(self.hysteresis_mpa, self.n_play)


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


def holds_of(time_s: ArrayLike | None, hold_s: ArrayLike | None = None) -> NDArray:
    """Hold (T,) s of every step: ``hold_s`` if given, else the time to the next command,
    the last step the median of the others (a single step: infinite, i.e. settled)."""
    if hold_s is not None:
        return np.asarray(hold_s, dtype=float)
    t = np.asarray(time_s, dtype=float)
    gaps = np.diff(t)
    last = np.median(gaps) if len(gaps) else np.inf
    return np.append(gaps, last)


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
        leaves out: add it to compare with those recordings (the study's dynamic hybrid
        subtracts it from its training tips, :mod:`studies.surrogates`).

    Examples
    --------
    See the module docstring.
    """

    def __init__(self, surface: AngleInterpolatedCurves, params: DynamicParams,
                 recording_offset_mm: ArrayLike = (0.0, 0.0, 0.0)) -> None:
        self.surface = surface
        self.params = params
        self.recording_offset_mm = np.asarray(recording_offset_mm, dtype=float).reshape(3)
        self._fingerprint: str | None = None

    def __repr__(self) -> str:
        return f"DynamicResponse({self.params!r})"

    def record(self) -> dict[str, Any]:
        """The constants and the recording offset as plain data (the surface is kept apart:
        :meth:`twin.hybrid.HybridModel.save` writes its curves)."""
        return {"kind": "dynamic", "params": self.params.to_dict(),
                "recording_offset_mm": self.recording_offset_mm.tolist()}

    @classmethod
    def from_record(cls, surface: AngleInterpolatedCurves, record: dict[str, Any]
                    ) -> DynamicResponse:
        """Inverse of :meth:`record` over the same ``surface``."""
        try:
            return cls(surface, DynamicParams(**record["params"]),
                       record["recording_offset_mm"])
        except (KeyError, TypeError) as exc:
            raise TwinError(f"not a dynamic response record ({exc}): expected kind, params "
                            "and recording_offset_mm") from None

    @property
    def fingerprint(self) -> str:
        """SHA-256 of the constants, the offset and the surface's angles, pressure nodes and
        tips (the curves must have ``pressures_mpa`` and ``tip_mm``), for caches."""
        if self._fingerprint is None:
            h = hashlib.sha256(json.dumps(self.record(), sort_keys=True).encode())
            for theta, c in self.surface.curves.items():
                for a in (np.float64(theta), c.pressures_mpa, c.tip_mm):
                    h.update(np.ascontiguousarray(a, dtype=float).tobytes())
            self._fingerprint = h.hexdigest()
        return self._fingerprint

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

    def _shares(self) -> NDArray:
        """Shares (2,) of the fast and the slow relaxation stage."""
        return np.array([1.0 - self.params.creep_fraction, self.params.creep_fraction])

    def _mullins(self) -> dict[str, float]:
        """The Mullins constants as :func:`twin.lag.mullins_factor` takes them."""
        prm = self.params
        return {"ratio": prm.mullins_ratio, "cycles_efold": prm.mullins_cycles,
                "p_ref_mpa": prm.p_ref_mpa}

    def _fast_tau(self, rate_mpa_s: ArrayLike) -> ArrayLike:
        """Fast settling time constant s at pressure rates MPa/s (:func:`twin.lag.settle_tau`)."""
        prm = self.params
        return lag.settle_tau(rate_mpa_s, tau_s=prm.settle_tau_s, gain=prm.rate_gain,
                              rate_ref_mpa_s=prm.rate_ref_mpa_s)

    def tip_sequence(self, theta_deg: float, pressure_mpa: ArrayLike,
                     time_s: ArrayLike | None, *, hold_s: ArrayLike | None = None) -> NDArray:
        """Tip (T, 3) mm at the end of every hold of one sequence from rest (batch form).

        Parameters
        ----------
        theta_deg
            Angle, degrees (within the surface's span).
        pressure_mpa
            Commands (T,) MPa.
        time_s
            Step times (T,) s (when each command was given; unused if ``hold_s`` is given).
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
                raise TwinError(f"sequence {i}: pressure_mpa and the step times must be "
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
        p_eff = lag.play_operators(p, prm.radii_mpa).mean(axis=-1)
        factor = lag.mullins_factor(*lag.mullins_history(p), **self._mullins())
        fast = self._fast_tau(lag.pressure_rates(p, holds))
        goals = np.empty((n, width, 3))
        rests = np.empty((n, 3))
        for theta in np.unique(thetas):
            at = thetas == theta
            goals[at] = self._static(theta, p_eff[at].ravel(), factor[at].ravel()).reshape(
                -1, width, 3)
            rests[at] = self._rest(theta)
        taus = np.stack([fast, np.full_like(fast, prm.creep_tau_s)], axis=-1)  # (n, T, 2)
        targets = self._shares()[:, None] * goals[:, :, None, :]  # (n, T, 2, 3)
        stages = lag.stage_ends(targets.swapaxes(0, 1),  # time first: (T, n, 2, 3)
                                lag.decay(holds[..., None], taus).swapaxes(0, 1)[..., None],
                                np.zeros((n, 2, 3)))
        return stages.sum(axis=2).swapaxes(0, 1) + rests[:, None, :]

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
        play = lag.play(p, prm.radii_mpa, state.play_mpa)
        rising = p > state.pressure_mpa
        cycles = state.cycles + int(state.rising and not rising)
        peak = max(state.peak_mpa, p)
        factor = lag.mullins_factor(peak, cycles, **self._mullins())
        goal = self._static(state.theta_deg, np.array([play.mean()]), np.array([factor]))[0]
        previous_hold = float(hold_s) if state.hold_s is None else state.hold_s
        fast = self._fast_tau(abs(p - state.pressure_mpa) / previous_hold)
        taus = np.array([fast, prm.creep_tau_s])
        stages = lag.relax(state.stages_mm, self._shares()[:, None] * goal,
                           lag.decay(float(hold_s), taus)[:, None])
        new = DynamicState(state.theta_deg, play, stages, p, float(hold_s), rising, peak, cycles)
        return new, stages.sum(axis=0) + self._rest(state.theta_deg)
