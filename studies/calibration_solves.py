"""The calibration's second parameter: the ratio ``r`` of the second-order constants, by solves.

Unlike the stiffness scale (free, see :mod:`studies.calibration`), ``r`` changes the shape of
the response, so each ``r`` tried costs one FEA solve per printed angle. The solves use the
design, mesh and solver settings recorded in the given curves' metadata (the cached mesh) and
go through :func:`studies.curve_sweep.sweep_curves`, so each curve is cached by content hash
and a rerun solves nothing. At every ``r`` the scale (and the offsets) are fitted again, free.

Search, in ``u = log r``: the nominal ``r = 1`` (the given curves, no solve), the ends of a
bracket (``studies.calibration._RATIO_BRACKET``, its lower end raised until the material is
Drucker-stable) and the vertex of the parabola through the three costs (clipped to the
bracket): at most 3 new ``r``, 3 x the printed angles in solves; then the chosen material at
the other angles (``final_thetas``) for the calibrated curves.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from fea.errors import MaterialError
from fea.material import MooneyRivlin
from studies.curves import CurveLike

__all__ = ["fit_ratio", "stable_ratio_bracket"]

logger = logging.getLogger(__name__)


def stable_ratio_bracket(base: MooneyRivlin, lo: float, hi: float) -> tuple[float, float]:
    """``(lo', hi)``: ``lo`` raised toward 1 (bisection, 30 halvings in log) until the
    second-order constants times it are Drucker-stable; ``hi`` must be stable."""
    from studies.calibration import calibrated_material

    def stable(r: float) -> bool:
        try:
            calibrated_material(base, 1.0, r)
        except MaterialError:
            return False
        return True

    if not stable(hi):
        raise MaterialError(f"the second-order constants times {hi:g} are Drucker-unstable")
    if stable(lo):
        return lo, hi
    bad, good = np.log(lo), 0.0
    for _ in range(30):
        mid = 0.5 * (bad + good)
        bad, good = (bad, mid) if stable(float(np.exp(mid))) else (mid, good)
    return float(np.exp(good)), hi


def _settings(curve: CurveLike, base: MooneyRivlin):
    """Design, mesh and solver settings of a curve from its metadata."""
    from fea import SolverSettings
    from geometry import MeshSettings, SPADesign
    from studies.calibration import CalibrationError

    meta = getattr(curve, "meta", None) or {}
    if not {"design", "mesh", "solver"} <= set(meta):
        raise CalibrationError(
            "the nonlinear calibration solves on the curves' own mesh and solver settings, and "
            f"the curve at {curve.theta_deg:g} deg records none (meta keys {sorted(meta)}); use "
            "curves written by `spatwin bench` or `spatwin fea-dataset`")
    material = meta.get("material")
    if material is not None and MooneyRivlin(**material, stable_range=None) != base:
        raise CalibrationError(
            f"the curves were solved with {material} (Pa), not the base material "
            f"{base.to_dict()}; calibrate from the material the curves were made with")
    return (SPADesign(**meta["design"]), MeshSettings(**meta["mesh"]),
            SolverSettings(**meta["solver"]))


def fit_ratio(rows: pd.DataFrame, known: Mapping[float, CurveLike], base: MooneyRivlin,
              nominal_fit, *, fit_offsets: bool, printed: Sequence[float],
              final_thetas: Sequence[float] | None, cache_dir=None, executor=None,
              progress: bool = False):
    """Fit ``r`` (and the scale) by solves at the printed angles (see the module doc).

    Returns
    -------
    (ratio, fit, curves, n_solves, history)
        The chosen ratio; its scale fit (``studies.calibration._Fit``); its curves at scale 1
        keyed by angle (every angle of ``final_thetas``, default those of ``known``); the FEA
        solves made; and ``{"ratio", "scale", "cost"}`` per ratio tried.
    """
    from studies.calibration import (
        _RATIO_BRACKET,
        CalibrationError,
        _fit_scale,
        calibrated_material,
    )
    from studies.curve_sweep import DEFAULT_CACHE_DIR, sweep_curves

    design, mesh, solver = _settings(known[printed[0]], base)
    p_max = float(min(getattr(known[t], "p_max_mpa", 0.6) for t in printed))
    solves = 0

    def solve(ratio: float, thetas: Sequence[float]) -> dict[float, CurveLike]:
        nonlocal solves
        sweep = sweep_curves(thetas, design=design, material=calibrated_material(base, 1, ratio),
                             mesh=mesh, solver=solver, p_max_mpa=p_max,
                             cache_dir=cache_dir or DEFAULT_CACHE_DIR, executor=executor,
                             progress=progress)
        solves += len(sweep.computed)
        if sweep.failures:
            raise CalibrationError(f"FEA failed for second-order ratio {ratio:.4g}: "
                                   + "; ".join(f"{f['theta_deg']:g} deg: {f['reason']}"
                                               for f in sweep.failures))
        return sweep.curves

    fits = {0.0: nominal_fit}

    def evaluate(u: float) -> None:
        ratio = float(np.exp(u))
        fits[u] = _fit_scale(solve(ratio, printed), rows, nominal_fit.scale, fit_offsets)
        logger.info("second-order ratio %.4g: scale %.4g, cost %.6g", ratio, fits[u].scale,
                    fits[u].cost)

    lo, hi = stable_ratio_bracket(base, *_RATIO_BRACKET)
    ends = (float(np.log(lo)), float(np.log(hi)))
    for u in ends:
        evaluate(u)
    us = np.array([ends[0], 0.0, ends[1]])
    costs = np.array([fits[u].cost for u in us])
    a, b, _ = np.polyfit(us, costs, 2)
    if a > 0:  # a minimum inside (or beyond) the bracket
        vertex = float(np.clip(-b / (2 * a), *ends))
        if min(abs(vertex - u) for u in fits) > 1e-3:
            evaluate(vertex)
    best = min(fits, key=lambda u: fits[u].cost)
    ratio = float(np.exp(best))
    thetas = sorted(known) if final_thetas is None else sorted(float(t) for t in final_thetas)
    curves = dict(known) if best == 0.0 else solve(ratio, thetas)
    history = [{"ratio": float(np.exp(u)), "scale": f.scale, "cost": f.cost}
               for u, f in sorted(fits.items())]
    return ratio, fits[best], {t: curves[t] for t in thetas}, solves, history
