"""The virtual bench: lab-like recordings of a "real" actuator with a known ground truth.

The printed actuators behind the source study are not public, so the bench makes recordings
that behave like a lab's, starting from the nominal FEA tip curves and adding what a printed
TPU actuator does that the nominal FEA does not. The chain, per sequence (every sequence
starts at rest, at 0 MPa):

1. **Hysteresis** (rate-independent, on pressure): a Prandtl-Ishlinskii operator, the mean of
   ``n_play`` play operators with radii ``r_i = hysteresis_mpa * i / n_play`` (i = 1..n),
   turns the commanded pressure ``p`` into an effective pressure ``p_h`` that lags the
   command: the same ``p`` reached from below gives less travel than from above.
2. **Material warp**: the real material differs from the nominal one. The real displacement
   is the nominal FEA displacement at a warped pressure, scaled::

       u_real(p_h) = u_fea(q) / stiffness_ratio,   q = p_ref * (p_h / p_ref) ** nonlinearity

   ``stiffness_ratio > 1`` is a stiffer print (less travel), ``nonlinearity > 1`` a more
   progressive one (relatively less travel at low pressure). This is a phenomenological warp
   of the FEA curve, not a second Mooney-Rivlin solve: the FEA gives the trend, not the value.
3. **Settling and creep**: the displacement approaches each new static target through two
   first-order stages, a fast one (``settle_tau_s``) carrying ``1 - creep_fraction`` of the
   change and a slow creep (``creep_tau_s``) carrying ``creep_fraction``; exact between the
   piecewise-constant steps.
4. **Camera**: each step is recorded once, at the end of its hold (just before the next
   command), with Gaussian noise ``noise_mm`` per axis; with probability ``outlier_rate`` a
   recording is a tracking outlier displaced by ``outlier_mm`` in a random direction.

Positions are ``tip(0) + u``, with the tip at rest taken from the curve at 0 MPa. The ground
truth (steps 1-3, no camera) is kept in ``x_true_mm, y_true_mm, z_true_mm`` beside the noisy
``x_mm, y_mm, z_mm``, and is available at any angle inside the span of the curves through
:class:`studies.curves.AngleInterpolatedCurves` (:func:`bench_truth`).

**Profiles.** The default profile is the chain above, the same at every angle. The ``hard``
profile (:data:`studies.bench_params.BENCH_PROFILES`, :class:`BenchEffects`) adds what makes a
real bench harder to model:

- *per-print variation*: the actuator at each angle (printed, or any angle the truth is
  evaluated at) has its own stiffness factor and tip offset, drawn from the seed and the angle
  (:func:`print_variation`), so the truth at an unseen angle is a print never seen;
- *Mullins-type softening*: each sequence starts on the virgin material, ``mullins_ratio``
  times stiffer, and relaxes to the stabilised stiffness as the peak pressure grows and the
  load cycles accumulate (:func:`mullins_factor`);
- *rate-dependent settling*: a step's fast time constant grows with its pressure rate
  (:func:`settle_taus`);
- *camera calibration bias*: the recorded positions are in a slightly scaled, rotated and
  shifted frame (:func:`camera_frame`); the truth stays in the true frame.

All of it is synthetic, and labelled so (``source = "bench"``, metadata ``synthetic: true``,
``bench_profile``).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable, Mapping, Sequence

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from studies.bench_params import (
    PRINTED_THETAS_DEG,
    BenchEffects,
    BenchParams,
    bench_profile,
    profile_name,
)
from studies.curves import AngleInterpolatedCurves, CurveLike, curves_for
from studies.schema import content_id, validate
from studies.sequences import split_sequences
from twin import lag

__all__ = [
    "BenchEffects",
    "BenchParams",
    "PRINTED_THETAS_DEG",
    "bench_settings",
    "camera_frame",
    "mullins_factor",
    "play_hysteresis",
    "print_variation",
    "settle_taus",
    "bench_truth",
    "bench_trace",
    "bench_dataset",
    "hysteresis_loop",
    "loop_area",
]

logger = logging.getLogger(__name__)

def play_hysteresis(pressure_mpa: ArrayLike, params: BenchParams) -> NDArray:
    """Prandtl-Ishlinskii effective pressure (n,) MPa for a command path (n,) starting at rest.

    Rate-independent: only the order of the values matters. Exact for piecewise-constant
    (stepped) commands and for any path sampled finely enough between turning points.
    """
    radii = lag.pi_radii(params.hysteresis_mpa, params.n_play)
    return lag.play_operators(pressure_mpa, radii).mean(axis=-1)


def _warp(p_eff_mpa: NDArray, params: BenchParams) -> NDArray:
    ratio = np.clip(p_eff_mpa / params.p_ref_mpa, 0.0, None)
    return params.p_ref_mpa * ratio**params.nonlinearity


def _static(interp: AngleInterpolatedCurves, theta_deg: float, p_eff_mpa: NDArray,
            params: BenchParams) -> tuple[NDArray, NDArray]:
    """Tip at rest (3,) and real static displacement (n, 3) mm at effective pressures."""
    rest = interp.tip_at(theta_deg, [0.0])[0]
    u = (interp.tip_at(theta_deg, _warp(p_eff_mpa, params)) - rest) / params.stiffness_ratio
    return rest, u


def _respond(targets: NDArray, holds_s: NDArray, step_of: NDArray, offset_s: NDArray,
             params: BenchParams, settle_tau_s: NDArray | None = None) -> NDArray:
    """Displacement (m, 3) at ``offset_s`` (m,) after the start of step ``step_of`` (m,).

    ``targets`` (n, 3) are the static displacements of the n steps held ``holds_s`` (n,);
    the actuator starts at rest. ``settle_tau_s`` (n,): the fast time constant of every step,
    s (default ``params.settle_tau_s`` for all).
    """
    fast_tau = params.settle_tau_s if settle_tau_s is None else settle_tau_s
    stages = ((1.0 - params.creep_fraction, fast_tau),
              (params.creep_fraction, params.creep_tau_s))
    total = np.zeros((len(step_of), 3))
    for share, tau in stages:
        goals = share * targets
        ends = lag.stage_ends(goals, lag.decay(holds_s, tau)[:, None], np.zeros(3))
        start = np.vstack([np.zeros((1, 3)), ends[:-1]])  # the stage as each step begins
        point_tau = tau if np.ndim(tau) == 0 else tau[step_of]
        at_offset = lag.decay(offset_s, point_tau)[:, None]
        total += lag.relax(start[step_of], goals[step_of], at_offset)
    return total


def print_variation(theta_deg: float, seed: int, effects: BenchEffects
                    ) -> tuple[float, NDArray]:
    """Stiffness factor (stiffer > 1) and tip offset (3,) mm of the print at ``theta_deg``.

    Drawn from ``(seed, round(1000 theta))`` alone, so the same print comes back at the same
    angle whatever else is evaluated, and every angle (printed or not) is its own print.
    """
    rng = np.random.default_rng([int(seed), int(round(float(theta_deg) * 1000))])
    z = rng.standard_normal(4)
    return float(np.exp(effects.print_stiffness_sd * z[0])), effects.print_offset_mm * z[1:]


def mullins_factor(pressure_mpa: ArrayLike, effects: BenchEffects, p_ref_mpa: float) -> NDArray:
    """Stiffness over the stabilised one (n,) at each step of a sequence starting virgin.

    ``1 + (mullins_ratio - 1) (1 - d)`` with the softening ``d = min(1, peak / p_ref)
    (1 - exp(-cycles / mullins_cycles))``: ``peak`` the largest pressure so far (this step
    included), ``cycles`` the pressure peaks passed before this step (a rise followed by a
    fall; the first step rises from rest).
    """
    peak_mpa, cycles = lag.mullins_history(pressure_mpa)
    return lag.mullins_factor(peak_mpa, cycles, ratio=effects.mullins_ratio,
                              cycles_efold=effects.mullins_cycles, p_ref_mpa=p_ref_mpa)


def settle_taus(pressure_mpa: ArrayLike, hold_s: ArrayLike, params: BenchParams,
                effects: BenchEffects) -> NDArray:
    """Fast settling time constant (n,) s of every step of a sequence starting at rest.

    ``settle_tau_s (1 + settle_rate_gain * rate / settle_rate_ref_mpa_s)`` with the step's
    pressure rate ``rate = |p_k - p_(k-1)| / hold_(k-1)`` MPa/s (the first step: from 0 MPa
    over its own hold).
    """
    return lag.settle_tau(lag.pressure_rates(pressure_mpa, hold_s), tau_s=params.settle_tau_s,
                          gain=effects.settle_rate_gain,
                          rate_ref_mpa_s=effects.settle_rate_ref_mpa_s)


def camera_frame(xyz_mm: ArrayLike, effects: BenchEffects) -> NDArray:
    """Positions (m, 3) mm as the biased camera measures them: ``scale R x + offset`` (R the
    rotation of ``camera_rotvec_deg`` about the clamp-face origin)."""
    from scipy.spatial.transform import Rotation

    rot = Rotation.from_rotvec(np.deg2rad(effects.camera_rotvec_deg)).as_matrix()
    return (effects.camera_scale * np.asarray(xyz_mm, dtype=float) @ rot.T
            + np.asarray(effects.camera_offset_mm))


def bench_settings(meta: dict) -> tuple[BenchParams, BenchEffects, int]:
    """The bench model of a bench dataset from its metadata: ``(params, effects, seed)``
    (a dataset without ``bench_effects`` is the default profile)."""
    effects = meta.get("bench_effects")
    return (BenchParams(**meta["bench_params"]),
            BenchEffects() if effects is None else BenchEffects.from_dict(effects),
            int(meta.get("seed", 0)))


def bench_truth(
    interp: AngleInterpolatedCurves,
    theta_deg: float,
    pressure_mpa: ArrayLike,
    hold_s: ArrayLike,
    params: BenchParams,
    *,
    step_of: ArrayLike | None = None,
    offset_s: ArrayLike | None = None,
    profile: str | BenchEffects | None = None,
    seed: int = 0,
) -> NDArray:
    """True tip positions (m, 3) in mm of one sequence at any angle in the curves' span.

    Parameters
    ----------
    interp
        Nominal FEA curves across angles.
    theta_deg
        Angle of the actuator, degrees.
    pressure_mpa, hold_s
        The sequence's commands (n,) and hold times (n,).
    params
        The bench model.
    step_of, offset_s
        Where to evaluate: step index (m,) and time after that step's command (m,) s.
        Default: the end of every step's hold (what the camera records), m = n.
    profile
        The bench profile: ``"default"`` (or None), ``"hard"`` or its :class:`BenchEffects`.
    seed
        The bench's seed, which (with the angle) draws the print of a profile with per-print
        variation; the dataset's ``seed`` (:func:`bench_settings`).
    """
    p = np.asarray(pressure_mpa, dtype=float)
    holds = np.asarray(hold_s, dtype=float)
    if step_of is None:
        step_of, offset_s = np.arange(len(p)), holds
    step_of = np.asarray(step_of, dtype=int)
    offset_s = np.asarray(offset_s, dtype=float)
    effects = bench_profile(profile)
    rest, targets = _static(interp, theta_deg, play_hysteresis(p, params), params)
    if effects == BenchEffects():  # the default profile, exactly as it always was
        return rest + _respond(targets, holds, step_of, offset_s, params)
    stiffness, offset_mm = print_variation(theta_deg, seed, effects)
    targets = targets / (stiffness * mullins_factor(p, effects, params.p_ref_mpa))[:, None]
    taus = settle_taus(p, holds, params, effects)
    return rest + offset_mm + _respond(targets, holds, step_of, offset_s, params, taus)


def bench_trace(
    interp: AngleInterpolatedCurves,
    theta_deg: float,
    sequence: pd.DataFrame,
    params: BenchParams,
    *,
    points_per_step: int = 25,
    profile: str | BenchEffects | None = None,
    seed: int = 0,
) -> pd.DataFrame:
    """Dense ground truth of one sequence over time (for plots): ``time_s, pressure_mpa,
    x_true_mm, y_true_mm, z_true_mm``, ``points_per_step`` samples in every hold
    (``profile``, ``seed``: as :func:`bench_truth`)."""
    n = len(sequence)
    frac = np.linspace(0.0, 1.0, points_per_step)
    holds = sequence["hold_s"].to_numpy(dtype=float)
    step_of = np.repeat(np.arange(n), points_per_step)
    offset = (holds[:, None] * frac[None, :]).ravel()
    xyz = bench_truth(interp, theta_deg, sequence["pressure_mpa"], holds, params,
                      step_of=step_of, offset_s=offset, profile=profile, seed=seed)
    return pd.DataFrame({
        "time_s": sequence["time_s"].to_numpy(dtype=float)[step_of] + offset,
        "pressure_mpa": sequence["pressure_mpa"].to_numpy(dtype=float)[step_of],
        "x_true_mm": xyz[:, 0], "y_true_mm": xyz[:, 1], "z_true_mm": xyz[:, 2],
    })


def hysteresis_loop(interp: AngleInterpolatedCurves, theta_deg: float, params: BenchParams, *,
                    p_low_mpa: float = 0.1, p_high_mpa: float = 0.6, n: int = 101
                    ) -> pd.DataFrame:
    """Settled tip positions on a slow cycle rest -> low -> high -> low (the loop).

    Returns ``pressure_mpa, branch ("up"/"down"), x_mm, y_mm, z_mm``; the first pass from rest
    to ``p_low_mpa`` wipes the operator's initial state and is not returned.
    """
    up = np.linspace(p_low_mpa, p_high_mpa, n)
    path = np.concatenate([np.linspace(0.0, p_low_mpa, n), up, up[::-1][1:]])
    rest, u = _static(interp, theta_deg, play_hysteresis(path, params), params)
    xyz = (rest + u)[n:]
    return pd.DataFrame({
        "pressure_mpa": path[n:], "branch": ["up"] * n + ["down"] * (n - 1),
        "x_mm": xyz[:, 0], "y_mm": xyz[:, 1], "z_mm": xyz[:, 2],
    })


def loop_area(pressure_mpa: ArrayLike, position_mm: ArrayLike) -> float:
    """Area (MPa mm) enclosed by a closed pressure-position path (shoelace formula)."""
    x = np.asarray(pressure_mpa, dtype=float)
    y = np.asarray(position_mm, dtype=float)
    return float(0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def _assign_thetas(sequences: pd.DataFrame, thetas: Sequence[float]) -> pd.Series:
    ids = np.sort(sequences["sequence_id"].unique())
    return pd.Series(np.asarray(thetas, dtype=float)[np.arange(len(ids)) % len(thetas)],
                     index=ids, name="theta_deg")


def bench_dataset(
    curves: Mapping[float, CurveLike] | Callable[[float], CurveLike] | AngleInterpolatedCurves,
    sequences: pd.DataFrame,
    params: BenchParams | None = None,
    seed: int = 0,
    *,
    thetas: Sequence[float] = PRINTED_THETAS_DEG,
    n_test: int | None = None,
    n_test_steps: int | None = None,
    design_ids: Mapping[float, str] | None = None,
    profile: str | BenchEffects | None = None,
) -> tuple[pd.DataFrame, dict]:
    """Recordings of the virtual bench, one row per step, with the truth beside them.

    Parameters
    ----------
    curves
        Nominal FEA curves: a mapping ``theta -> curve``, a ``theta -> curve`` callable (e.g.
        a cached :func:`fea.response_curve`), or an :class:`AngleInterpolatedCurves`.
    sequences
        Pressure sequences (:func:`studies.sequences.generate_sequences` table). A
        ``theta_deg`` column, if present, gives each sequence's actuator; otherwise the
        sequences are dealt to ``thetas`` in turn (sequence i gets ``thetas[i % len]``).
    params
        The bench model; default ``BenchParams()``.
    seed
        Seed of the camera noise, the outliers and the split.
    thetas
        Angles of the printed actuators, degrees.
    n_test, n_test_steps
        If ``n_test`` is given, a ``split`` column marks ``n_test`` whole sequences as test,
        stratified by angle (and holding exactly ``n_test_steps`` steps if given).
    design_ids
        Optional id per angle of the nominal design the curves come from.
    profile
        The bench profile (``"default"``, ``"hard"`` or :class:`BenchEffects`); the default
        profile's table and metadata are exactly the ones of before profiles existed.

    Returns
    -------
    (pandas.DataFrame, dict)
        The tidy table (``source = "bench"``) plus ``x_true_mm, y_true_mm, z_true_mm,
        outlier`` (and ``split``), and its metadata.
    """
    params = BenchParams() if params is None else params
    effects = bench_profile(profile)
    hard = effects != BenchEffects()
    model_text = [json.dumps(params.to_dict(), sort_keys=True)]
    if hard:
        model_text.append(json.dumps(effects.to_dict(), sort_keys=True))
    if "theta_deg" in sequences.columns:
        theta_of = sequences.groupby("sequence_id")["theta_deg"].first().astype(float)
    else:
        theta_of = _assign_thetas(sequences, thetas)
    if isinstance(curves, AngleInterpolatedCurves):
        interp = curves
    else:
        interp = curves_for(sorted(set(theta_of)), curves)
    noise_rng, outlier_rng, split_rng = np.random.default_rng(seed).spawn(3)
    frames = []
    for sid, seq in sequences.groupby("sequence_id", sort=True):
        theta = float(theta_of.loc[sid])
        truth = bench_truth(interp, theta, seq["pressure_mpa"], seq["hold_s"], params,
                            profile=effects, seed=seed)
        base_id = (design_ids or {}).get(theta, f"theta={theta!r}")
        frames.append(pd.DataFrame({
            "source": "bench",
            "design_id": content_id(base_id, *model_text),
            "theta_deg": theta,
            "sequence_id": np.int64(sid),
            "step": seq["step"].to_numpy(dtype="int64"),
            "time_s": seq["time_s"].to_numpy(dtype=float),
            "hold_s": seq["hold_s"].to_numpy(dtype=float),
            "pressure_mpa": seq["pressure_mpa"].to_numpy(dtype=float),
            "x_true_mm": truth[:, 0], "y_true_mm": truth[:, 1], "z_true_mm": truth[:, 2],
        }))
    df = pd.concat(frames, ignore_index=True)
    truth = df[["x_true_mm", "y_true_mm", "z_true_mm"]].to_numpy()
    seen = camera_frame(truth, effects) if hard else truth
    recorded = seen + noise_rng.normal(0.0, params.noise_mm, truth.shape)
    outlier = outlier_rng.random(len(df)) < params.outlier_rate
    direction = outlier_rng.normal(size=truth.shape)
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    recorded[outlier] += params.outlier_mm * direction[outlier]
    df["x_mm"], df["y_mm"], df["z_mm"] = recorded.T
    df["outlier"] = outlier
    meta = {
        "source": "bench",
        "synthetic": True,
        "description": "virtual bench recordings (synthetic, NOT lab measurements): nominal "
                       "FEA curves warped, with hysteresis, settling, creep and camera noise",
        "seed": seed,
        "bench_params": params.to_dict(),
        "thetas_deg": sorted(set(theta_of.tolist())),
        "curve_thetas_deg": interp.thetas.tolist(),
        "n_sequences": int(df["sequence_id"].nunique()),
        "n_steps": len(df),
        "n_outliers": int(outlier.sum()),
    }
    if hard:  # the default profile's metadata stays as it was (bench.parquet bit for bit)
        meta["bench_profile"] = profile_name(effects)
        meta["bench_effects"] = effects.to_dict()
        meta["description"] += (f"; {meta['bench_profile']} profile: per-print stiffness and "
                                "offset, Mullins softening, rate-dependent settling, camera "
                                "calibration bias (truth in the true frame)")
    if n_test is not None:
        lengths = df.groupby("sequence_id").size()
        split = split_sequences(lengths, n_test=n_test, n_test_steps=n_test_steps,
                                strata=theta_of.loc[lengths.index],
                                seed=int(split_rng.integers(2**31)))
        df["split"] = split.loc[df["sequence_id"]].to_numpy()
        meta["split"] = {name: [int(i) for i in split.index[split == name]]
                         for name in ("train", "test")}
    validate(df)
    return df, meta
