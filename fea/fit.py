"""Fit the five Mooney-Rivlin constants to uniaxial, equibiaxial and planar test curves.

The model is incompressible. Along each homogeneous path (`fea.material.INCOMPRESSIBLE_PATHS`,
stretch ``λ`` of the loaded direction) the strain energy ``W(λ)`` gives the nominal stress of a
loaded direction, and the true (Cauchy) stress is ``σ = λ P``:

=============  ==========================  ==============  =====================
mode           principal stretches         nominal ``P``   true ``σ``
=============  ==========================  ==============  =====================
uniaxial       ``(λ, λ^-1/2, λ^-1/2)``     ``dW/dλ``       ``λ dW/dλ``
equibiaxial    ``(λ, λ, λ^-2)``            ``dW/dλ / 2``   ``λ/2 dW/dλ`` (each)
planar         ``(λ, 1, 1/λ)``             ``dW/dλ``       ``λ dW/dλ`` (along λ)
=============  ==========================  ==============  =====================

(equibiaxial: two directions do work, ``dW = 2 P dλ``; planar, or pure shear: the width is
held, ``λ2 = 1``, and does none). With ``W1 = dW/dI1``, ``W2 = dW/dI2`` these are the closed
forms ``σ_uni = 2 (λ² - 1/λ)(W1 + W2/λ)``, ``σ_eb = 2 (λ² - λ^-4)(W1 + λ² W2)`` and
``σ_pl = 2 (λ² - λ^-2)(W1 + W2)``. Each is linear in ``(c10, c01, c20, c11, c02)``, so points
of all modes are fitted jointly in one least-squares problem (a ``mode`` column in the CSV).
Test data alone rarely pin five constants, so the fit is constrained:

- only points with ``min_stretch <= λ <= max_stretch`` are used (the range the walls reach);
- a small ridge penalty ``regularization * |(c20, c11, c02)|² / σ_scale²`` keeps the higher
  order terms no larger than the data need;
- stability (Drucker-type): ``d²W/dλ²`` must stay above ``stability_margin * E0`` (``E0 = 6
  (c10 + c01)``, the small-strain Young's modulus) along incompressible uniaxial, equibiaxial
  and planar paths for every ``λ`` in ``stable_range`` and in
  `fea.material.STABLE_STRETCH_RANGE` (every material must be stable there); this includes
  ``λ = 1``, hence ``mu0 = 2 (c10 + c01) > 0``; checked again after the fit (``ValueError`` if
  it fails); the result reports the whole stable interval (`fea.material.stable_interval`);
- sanity bounds ``|c_ij| <= 10 σ_scale``.

Model and constraints being linear in the constants, the fit is a linearly constrained linear
least-squares problem: started from the unconstrained ridge solution (``numpy.linalg.lstsq``) and
solved with ``scipy.optimize.minimize(method="SLSQP")`` with a ``LinearConstraint``.

Implausible data are refused (:class:`fea.errors.FitDataError`) before fitting: stresses above
`MAX_PLAUSIBLE_STRESS_MPA` or stretches above `MAX_PLAUSIBLE_STRETCH` (a unit mix-up, e.g. Pa
read as MPa), and so is a fit that misses a data point by more than `MAX_FIT_ERROR` times the
largest stress.
"""

from __future__ import annotations

import csv
import logging
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import LinearConstraint, minimize

from fea.errors import FitDataError
from fea.material import (
    INCOMPRESSIBLE_PATHS,
    STABLE_SEARCH_RANGE,
    STABLE_STRETCH_RANGE,
    MooneyRivlin,
    path_derivatives,
    path_stiffness,
    stability_grid,
    stable_interval,
)
from fea.material_file import material_record

__all__ = [
    "FIT_MODES",
    "MAX_PLAUSIBLE_STRESS_MPA",
    "MAX_PLAUSIBLE_STRETCH",
    "MAX_FIT_ERROR",
    "FitResult",
    "fit_mooney_rivlin",
    "fit_record",
    "nominal_stress_mpa",
    "plot_fit",
    "read_test_csv",
    "stability_check",
    "true_stress_mpa",
]

logger = logging.getLogger(__name__)

#: Test modes a data point may have (the ``mode`` column), default ``uniaxial``.
FIT_MODES = tuple(INCOMPRESSIBLE_PATHS)
#: Loaded directions doing work along each mode's path (``dW/dλ = n P``).
_LOADED_DIRECTIONS = {"uniaxial": 1, "equibiaxial": 2, "planar": 1}
#: True stress above which test data are refused, MPa: elastomers (TPU breaks at 30-60 MPa)
#: never get near it, data in Pa or kPa read as MPa do.
MAX_PLAUSIBLE_STRESS_MPA = 1.0e3
#: Stretch above which test data are refused (elastomers break below ~10).
MAX_PLAUSIBLE_STRETCH = 20.0
#: Largest error of the fit at a data point, relative to the largest stress, before the fit is
#: refused.
MAX_FIT_ERROR = 1.0


@dataclass(frozen=True)
class FitResult:
    """Outcome of `fit_mooney_rivlin`.

    Attributes
    ----------
    material : MooneyRivlin
        The fitted material (bulk modulus as requested or 100 x shear modulus).
    rmse_mpa : float
        Root-mean-square error of the true stress over the fitted points (λ != 1), MPa.
    max_rel_error : float
        Largest ``|σ_fit - σ_data| / |σ_data|`` over the fitted points (λ != 1).
    stretch_range : tuple of float
        ``(min, max)`` stretch of the fitted points.
    n_points : int
        Number of fitted points (λ != 1).
    stable_range : tuple of float
        Stretch range over which stability was required and verified.
    min_path_stiffness_mpa : float
        Smallest ``d²W/dλ²`` (MPa) over ``stable_range`` and the three paths (> 0: stable).
    points_per_mode : dict of str to int
        Fitted points of each mode present in the data.
    drucker_range : tuple of float
        The whole stretch interval around 1 in which the fit is stable on all three paths
        (`fea.material.stable_interval`; an end at `fea.material.STABLE_SEARCH_RANGE`'s means
        "at least").
    """

    material: MooneyRivlin
    rmse_mpa: float
    max_rel_error: float
    stretch_range: tuple[float, float]
    n_points: int
    stable_range: tuple[float, float]
    min_path_stiffness_mpa: float
    points_per_mode: dict[str, int]
    drucker_range: tuple[float, float]


def read_test_csv(path: str | Path) -> tuple[NDArray, NDArray, NDArray]:
    """Read a CSV with columns ``stretch``, ``true_stress_mpa`` and optionally ``mode``.

    ``mode`` is one of `FIT_MODES` (case and surrounding blanks ignored); without the column
    every row is ``uniaxial``. A UTF-8 byte-order mark (Excel's "CSV UTF-8" export) is
    accepted.

    Returns
    -------
    stretch, true_stress_mpa : ndarray of float, shape (n,)
    modes : ndarray of str, shape (n,)

    Raises
    ------
    FitDataError
        A ``ValueError`` naming the file, row and column for a missing column, a row with
        more or fewer fields than the header, a non-numeric/NaN value or an unknown mode.
    """
    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:
            reader = csv.DictReader(fh)
            header = [h.strip() for h in reader.fieldnames or []]
            reader.fieldnames = header
            missing = {"stretch", "true_stress_mpa"} - set(header)
            if missing:
                raise FitDataError(f"{path}: missing column(s) {sorted(missing)}, "
                                   f"found {header}")
            rows = [_row(path, irow, row, len(header))
                    for irow, row in enumerate(reader, start=2)]
    except UnicodeDecodeError as exc:
        raise FitDataError(f"{path}: not a UTF-8 text file ({exc}); save it as CSV UTF-8"
                           ) from None
    if not rows:
        raise FitDataError(f"{path}: no data rows below the header")
    lam, sig, modes = zip(*rows, strict=True)
    return np.array(lam, dtype=float), np.array(sig, dtype=float), np.array(modes)


def _row(path: Path, irow: int, row: dict, n_fields: int) -> tuple[float, float, str]:
    """The (stretch, stress, mode) of one CSV row (``irow``: line number), checked."""
    if None in row or None in row.values():
        n = n_fields + len(row.get(None, ())) - sum(v is None for v in row.values())
        raise FitDataError(f"{path}: row {irow}: {n} fields but the header has {n_fields} "
                           "(an extra or a missing field, or a truncated file)")
    values = []
    for col in ("stretch", "true_stress_mpa"):
        try:
            value = float(row[col])
        except ValueError:
            value = float("nan")
        if not np.isfinite(value):
            raise FitDataError(f"{path}: row {irow}, column {col!r}: expected a finite "
                               f"number, got {row[col]!r}")
        values.append(value)
    mode = row.get("mode", "uniaxial").strip().lower()
    if mode not in FIT_MODES:
        raise FitDataError(f"{path}: row {irow}, column 'mode': expected one of "
                           f"{', '.join(FIT_MODES)}, got {row['mode']!r}")
    return values[0], values[1], mode


def nominal_stress_mpa(constants_mpa: ArrayLike, stretch: ArrayLike, mode: str = "uniaxial"
                       ) -> NDArray:
    """Incompressible nominal stress of a loaded direction along ``mode`` (module doc), in the
    unit of ``constants_mpa`` (shape (5,)); shape of ``stretch``."""
    return path_derivatives(constants_mpa, stretch, mode)[0] / _LOADED_DIRECTIONS[mode]


def true_stress_mpa(constants_mpa: ArrayLike, stretch: ArrayLike, mode: str = "uniaxial"
                    ) -> NDArray:
    """Incompressible true stress ``λ P`` of a loaded direction along ``mode`` (module doc)."""
    return np.asarray(stretch, dtype=float) * nominal_stress_mpa(constants_mpa, stretch, mode)


def _model_mpa(constants_mpa: ArrayLike, stretch: NDArray, modes: NDArray) -> NDArray:
    """True stress at points of mixed modes, shape (n,)."""
    out = np.empty_like(stretch)
    for mode in np.unique(modes):
        at = modes == mode
        out[at] = true_stress_mpa(constants_mpa, stretch[at], str(mode))
    return out


def stability_check(material: MooneyRivlin, stable_range: tuple[float, float] = (0.7, 2.0)
                    ) -> float:
    """Smallest ``d²W/dλ²`` (MPa) over ``stable_range`` (and λ = 1) along the uniaxial,
    equibiaxial and planar incompressible paths; the material is stable there if it is > 0."""
    constants_mpa = material.constants_pa * 1e-6
    return float(path_stiffness(constants_mpa, stability_grid(stable_range)).min())


def _check_inputs(stretch: NDArray, stress: NDArray, modes: NDArray, min_stretch: float,
                  max_stretch: float, stable_range: tuple[float, float],
                  regularization: float) -> None:
    if (stretch.ndim != 1 or stretch.shape != stress.shape or stretch.shape != modes.shape
            or stretch.size == 0):
        raise FitDataError(f"stretch, true_stress_mpa and modes must be 1-D of equal length, "
                           f"not empty, got shapes {stretch.shape}, {stress.shape} and "
                           f"{modes.shape}")
    unknown = sorted(set(modes.tolist()) - set(FIT_MODES))
    if unknown:
        raise FitDataError(f"modes must be in {FIT_MODES}, got {unknown}")
    for name, arr in (("stretch", stretch), ("true_stress_mpa", stress)):
        if not np.all(np.isfinite(arr)):
            raise FitDataError(f"{name} must be finite, got NaN/inf at index "
                               f"{int(np.flatnonzero(~np.isfinite(arr))[0])}")
    if np.any(stretch <= 0.0):
        raise FitDataError(f"stretch must be > 0, got min {stretch.min()!r}")
    for name, arr, limit in (("stretch", stretch, MAX_PLAUSIBLE_STRETCH),
                             ("true_stress_mpa", np.abs(stress), MAX_PLAUSIBLE_STRESS_MPA)):
        if arr.max() > limit:
            raise FitDataError(
                f"{name} {arr.max():.4g} (index {int(np.argmax(arr))}) is implausible for an "
                f"elastomer (limit {limit:g}); check the units (stress in MPa, stretch = L/L0, "
                "not strain in %)")
    if not 0.0 <= min_stretch < max_stretch:
        raise FitDataError(f"need 0 <= min_stretch < max_stretch, got {min_stretch!r}, "
                           f"{max_stretch!r}")
    lo, hi = stable_range
    if not 0.0 < lo < 1.0 < hi:
        raise FitDataError(f"stable_range must satisfy 0 < lo < 1 < hi, got {stable_range!r}")
    if not regularization >= 0.0:
        raise FitDataError(f"regularization must be >= 0, got {regularization!r}")


def fit_mooney_rivlin(
    stretch: ArrayLike,
    true_stress_mpa: ArrayLike,
    *,
    modes: ArrayLike | None = None,
    min_stretch: float = 0.0,
    max_stretch: float = 2.0,
    bulk_modulus: float | None = None,
    stable_range: tuple[float, float] = (0.7, 2.0),
    regularization: float = 1e-3,
    stability_margin: float = 0.02,
) -> FitResult:
    """Fit ``(c10, c01, c20, c11, c02)`` to true-stress curves of any modes jointly
    (constraints: module doc).

    Parameters
    ----------
    stretch : array_like, shape (n,)
        Stretch ``λ = L/L0`` of the loaded direction.
    true_stress_mpa : array_like, shape (n,)
        True (Cauchy) stress in MPa at ``stretch`` (in a loaded direction).
    modes : array_like of str, shape (n,), optional
        Mode of each point, in `FIT_MODES` (default: every point ``uniaxial``).
    min_stretch, max_stretch : float
        Only points in ``[min_stretch, max_stretch]`` are fitted (λ = 1 points carry no
        information and are skipped).
    bulk_modulus : float, optional
        Bulk modulus of the returned material in MPa (default 100 x fitted shear modulus).
    stable_range : (float, float)
        Stretch range ``lo < 1 < hi`` over which the model must be stable.
    regularization : float
        Ridge weight on the higher-order constants (dimensionless, relative to the data scale).
    stability_margin : float
        Required ``d²W/dλ² >= stability_margin * E0`` on the stability grid.

    Returns
    -------
    FitResult

    Raises
    ------
    FitDataError
        A ``ValueError``: bad or implausible inputs, fewer than 2 points in range, no stable
        fit, or a fit that misses the data by more than `MAX_FIT_ERROR`.
    """
    lam_all = np.asarray(stretch, dtype=float)
    sig_all = np.asarray(true_stress_mpa, dtype=float)
    mode_all = (np.full(lam_all.shape, "uniaxial") if modes is None
                else np.asarray(modes, dtype=str))
    _check_inputs(lam_all, sig_all, mode_all, min_stretch, max_stretch, stable_range,
                  regularization)
    keep = (lam_all >= min_stretch) & (lam_all <= max_stretch) & (np.abs(lam_all - 1.0) > 1e-9)
    lam, sig, mode = lam_all[keep], sig_all[keep], mode_all[keep]
    if lam.size < 2:
        raise FitDataError(f"need >= 2 data points with stretch in [{min_stretch}, {max_stretch}] "
                           f"and != 1, got {lam.size}")
    scale = float(np.max(np.abs(sig)))
    grid = np.union1d(stability_grid(stable_range), stability_grid(STABLE_STRETCH_RANGE))

    # The model and the stability measures are linear in c: columns for unit constants.
    unit = np.eye(5)
    basis = np.array([_model_mpa(e, lam, mode) for e in unit]).T  # (n, 5), x = c / scale
    fit_matrix = np.vstack([basis, np.sqrt(regularization) * unit[2:]])
    target = np.concatenate([sig / scale, np.zeros(3)])
    young = 6.0 * (unit[0] + unit[1])  # E0 = 6 (c10 + c01) per unit c
    stiffness = np.vstack([path_stiffness(e, grid).ravel() for e in unit]).T
    constraint = LinearConstraint(stiffness - stability_margin * young[None, :], lb=0.0)
    x0 = np.linalg.lstsq(fit_matrix, target, rcond=None)[0]
    bound = 10.0
    sol = minimize(
        lambda x: 0.5 * float(np.sum((fit_matrix @ x - target) ** 2)), np.clip(x0, -bound, bound),
        jac=lambda x: fit_matrix.T @ (fit_matrix @ x - target), method="SLSQP",
        bounds=[(-bound, bound)] * 5, constraints=[constraint],
        options={"ftol": 1e-15, "maxiter": 500},
    )
    c = sol.x * scale
    min_stiff = float(path_stiffness(c, grid).min())
    if not (c[0] + c[1] > 0.0 and min_stiff > 0.0):
        raise FitDataError(f"no stable Mooney-Rivlin fit over stretch {stable_range}: best "
                           f"constants {c.tolist()} MPa have min d2W/dlambda2 {min_stiff:.4g} MPa")
    material = MooneyRivlin.from_mpa(*c, bulk_modulus=bulk_modulus)
    err = _model_mpa(c, lam, mode) - sig
    worst = np.abs(err) / scale
    if worst.max() > MAX_FIT_ERROR:
        i = int(np.argmax(worst))
        raise FitDataError(
            f"the best stable Mooney-Rivlin fit misses the data by {worst.max():.3g} x their "
            f"largest stress at {mode[i]} stretch {lam[i]:.4g} (limit {MAX_FIT_ERROR:g}): "
            "the data are not test curves of a stable elastomer in this range (check the "
            "mode column) or narrow --max-stretch")
    result = FitResult(
        material=material,
        rmse_mpa=float(np.sqrt(np.mean(err**2))),
        max_rel_error=float(np.max(np.abs(err) / np.abs(sig))),
        stretch_range=(float(lam.min()), float(lam.max())),
        n_points=int(lam.size),
        stable_range=(float(stable_range[0]), float(stable_range[1])),
        min_path_stiffness_mpa=min_stiff,
        points_per_mode={m: int(np.sum(mode == m)) for m in FIT_MODES if np.any(mode == m)},
        drucker_range=stable_interval(c),
    )
    logger.info("Mooney-Rivlin fit: mu0 %.4g MPa, rmse %.3g MPa, max rel err %.3g on %d points "
                "%s; Drucker-stable for stretch in [%.3g, %.3g]",
                material.shear_modulus_pa * 1e-6, result.rmse_mpa, result.max_rel_error,
                result.n_points, result.points_per_mode, *result.drucker_range)
    return result


def fit_record(result: FitResult, stretch: ArrayLike, true_stress_mpa: ArrayLike,
               source: str, modes: ArrayLike | None = None) -> dict:
    """JSON-ready record of a fit: a material record (`fea.material_file.material_record`,
    readable by ``--material``) with the fit's errors, ranges, the data and its source.

    Adds, per mode, the stress error at the data points above the fitted range (an
    extrapolation check, these points were not fitted) and the fitted model's stress at every
    data point.
    """
    lam = np.asarray(stretch, dtype=float)
    sig = np.asarray(true_stress_mpa, dtype=float)
    mode = np.full(lam.shape, "uniaxial") if modes is None else np.asarray(modes, dtype=str)
    mat = result.material
    model = _model_mpa(mat.constants_pa * 1e-6, lam, mode)
    above = lam > result.stretch_range[1]
    extrapolation = {
        m: {f"{x:.4f}": float((f - y) / y)
            for x, y, f in zip(lam[above & (mode == m)], sig[above & (mode == m)],
                               model[above & (mode == m)], strict=True)}
        for m in FIT_MODES if np.any(above & (mode == m))}
    return {
        **material_record(mat),
        "source": source,
        "model": "incompressible 5-parameter Mooney-Rivlin fitted to true stress = stretch * "
                 "nominal stress, nominal = dW/dlambda (uniaxial, planar) or dW/dlambda / 2 "
                 "(equibiaxial); data read as true stress: an assumption",
        "points_per_mode": result.points_per_mode,
        "shear_modulus_mpa": mat.shear_modulus_pa * 1e-6,
        "young_modulus_small_strain_mpa": 3.0 * mat.shear_modulus_pa * 1e-6,
        "poisson_ratio": mat.poisson_ratio,
        "rmse_mpa": result.rmse_mpa,
        "max_rel_error": result.max_rel_error,
        "n_points": result.n_points,
        "stretch_range": list(result.stretch_range),
        "stable_range": list(result.stable_range),
        "min_path_stiffness_mpa": result.min_path_stiffness_mpa,
        "drucker_stable_stretch_range": list(result.drucker_range),
        "drucker_search_range": list(STABLE_SEARCH_RANGE),
        "extrapolation_rel_error_above_range": extrapolation,
        "data": {"stretch": lam.tolist(), "true_stress_mpa": sig.tolist(),
                 "mode": mode.tolist(), "model_true_stress_mpa": model.tolist()},
        "content_hash": mat.content_hash(),
    }


def plot_fit(results: dict[str, tuple[FitResult, NDArray, NDArray, NDArray]],
             path: str | Path, max_plot_stretch: float = 3.0) -> Path:
    """PNG of fitted curves against data, one colour per label, one line style per mode;
    returns the path.

    Parameters
    ----------
    results : dict
        ``label -> (FitResult, stretch, true_stress_mpa, modes)``.
    path : str or Path
        Output PNG (written atomically).
    max_plot_stretch : float
        Upper end of the stretch axis.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    styles = dict(zip(FIT_MODES, ("-", "--", ":"), strict=True))
    markers = dict(zip(FIT_MODES, ("o", "s", "^"), strict=True))
    for (label, (res, lam, sig, modes)), color in zip(results.items(), plt.cm.tab10.colors,
                                                      strict=False):
        grid = np.linspace(0.7, max_plot_stretch, 200)
        mat = res.material
        c_mpa = mat.constants_pa * 1e-6
        for mode in res.points_per_mode:
            ax.plot(grid, true_stress_mpa(c_mpa, grid, mode), styles[mode], color=color,
                    label=f"{label} {mode}: fit, mu0 = {mat.shear_modulus_pa * 1e-6:.2f} MPa")
            shown = (lam <= max_plot_stretch) & (modes == mode)
            ax.plot(lam[shown], sig[shown], markers[mode], color=color, mfc="none")
        ax.axvspan(*res.stretch_range, color="0.9", zorder=0)
        for mode in FIT_MODES:
            ax2.plot(grid, path_derivatives(c_mpa, grid, mode)[1], styles[mode], color=color,
                     label=f"{label} {mode}")
    ax.set(xlabel="stretch λ", ylabel="true stress (MPa)",
           title="data (o uniaxial, s equibiaxial, ^ planar) and fit; grey = fitted range")
    ax.legend(fontsize=7)
    ax2.axhline(0.0, color="k", lw=0.8)
    ax2.set_yscale("symlog", linthresh=1.0)
    ax2.set(xlabel="stretch λ", ylabel="d²W/dλ² (MPa)", title="stability along paths (> 0)")
    ax2.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fd, tmp = tempfile.mkstemp(suffix=".png", dir=path.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=120)
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        if os.path.exists(tmp):
            os.remove(tmp)
    return path
