"""Fit the five Mooney-Rivlin constants to a uniaxial tension curve.

The model is the incompressible uniaxial closed form, true (Cauchy) stress
``σ(λ) = λ P(λ) = 2 (λ² - 1/λ)(W1 + W2/λ)``, which is linear in ``(c10, c01, c20, c11, c02)``.
Uniaxial data alone cannot pin five constants, so the fit is constrained:

- only points with ``min_stretch <= λ <= max_stretch`` are used (the range the walls reach);
- a small ridge penalty ``regularization * |(c20, c11, c02)|² / σ_scale²`` keeps the higher
  order terms no larger than the data need;
- stability (Drucker-type): ``d²W/dλ²`` must stay above ``stability_margin * E0`` (``E0 = 6
  (c10 + c01)``, the small-strain Young's modulus) along incompressible uniaxial, equibiaxial
  and planar paths for every ``λ`` in ``stable_range`` and in
  `fea.material.STABLE_STRETCH_RANGE` (every material must be stable there); this includes
  ``λ = 1``, hence ``mu0 = 2 (c10 + c01) > 0``; checked again after the fit (``ValueError`` if
  it fails);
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
    STABLE_STRETCH_RANGE,
    MooneyRivlin,
    path_derivatives,
    path_stiffness,
    stability_grid,
)

__all__ = [
    "MAX_PLAUSIBLE_STRESS_MPA",
    "MAX_PLAUSIBLE_STRETCH",
    "MAX_FIT_ERROR",
    "FitResult",
    "fit_mooney_rivlin",
    "fit_record",
    "plot_fit",
    "read_uniaxial_csv",
    "stability_check",
]

logger = logging.getLogger(__name__)

#: True stress above which uniaxial data are refused, MPa: elastomers (TPU breaks at 30-60 MPa)
#: never get near it, data in Pa or kPa read as MPa do.
MAX_PLAUSIBLE_STRESS_MPA = 1.0e3
#: Stretch above which uniaxial data are refused (elastomers break below ~10).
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
    """

    material: MooneyRivlin
    rmse_mpa: float
    max_rel_error: float
    stretch_range: tuple[float, float]
    n_points: int
    stable_range: tuple[float, float]
    min_path_stiffness_mpa: float


def read_uniaxial_csv(path: str | Path) -> tuple[NDArray, NDArray]:
    """Read a CSV with columns ``stretch`` and ``true_stress_mpa``.

    A UTF-8 byte-order mark (Excel's "CSV UTF-8" export) is accepted.

    Returns
    -------
    stretch, true_stress_mpa : ndarray, shape (n,)

    Raises
    ------
    FitDataError
        A ``ValueError`` naming the file, row and column for a missing column, a row with
        more or fewer fields than the header, or a non-numeric/NaN value.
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
    data = np.array(rows, dtype=float).reshape(-1, 2)
    return data[:, 0], data[:, 1]


def _row(path: Path, irow: int, row: dict, n_fields: int) -> list[float]:
    """The (stretch, stress) of one CSV row (``irow``: line number), checked."""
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
    return values


def _true_stress_mpa(constants_mpa: NDArray, stretch: NDArray) -> NDArray:
    return stretch * path_derivatives(constants_mpa, stretch, "uniaxial")[0]


def stability_check(material: MooneyRivlin, stable_range: tuple[float, float] = (0.7, 2.0)
                    ) -> float:
    """Smallest ``d²W/dλ²`` (MPa) over ``stable_range`` (and λ = 1) along the uniaxial,
    equibiaxial and planar incompressible paths; the material is stable there if it is > 0."""
    constants_mpa = material.constants_pa * 1e-6
    return float(path_stiffness(constants_mpa, stability_grid(stable_range)).min())


def _check_inputs(stretch: NDArray, stress: NDArray, min_stretch: float, max_stretch: float,
                  stable_range: tuple[float, float], regularization: float) -> None:
    if stretch.ndim != 1 or stretch.shape != stress.shape or stretch.size == 0:
        raise FitDataError(f"stretch and true_stress_mpa must be 1-D of equal length, not "
                         "empty, got shapes "
                         f"{stretch.shape} and {stress.shape}")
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
    min_stretch: float = 0.0,
    max_stretch: float = 2.0,
    bulk_modulus: float | None = None,
    stable_range: tuple[float, float] = (0.7, 2.0),
    regularization: float = 1e-3,
    stability_margin: float = 0.02,
) -> FitResult:
    """Fit ``(c10, c01, c20, c11, c02)`` to a uniaxial true-stress curve (constraints: module doc).

    Parameters
    ----------
    stretch : array_like, shape (n,)
        Uniaxial stretch ``λ = L/L0``.
    true_stress_mpa : array_like, shape (n,)
        True (Cauchy) stress in MPa at ``stretch``.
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
    _check_inputs(lam_all, sig_all, min_stretch, max_stretch, stable_range, regularization)
    keep = (lam_all >= min_stretch) & (lam_all <= max_stretch) & (np.abs(lam_all - 1.0) > 1e-9)
    lam, sig = lam_all[keep], sig_all[keep]
    if lam.size < 2:
        raise FitDataError(f"need >= 2 data points with stretch in [{min_stretch}, {max_stretch}] "
                         f"and != 1, got {lam.size}")
    scale = float(np.max(np.abs(sig)))
    grid = np.union1d(stability_grid(stable_range), stability_grid(STABLE_STRETCH_RANGE))

    # The model and the stability measures are linear in c: columns for unit constants.
    unit = np.eye(5)
    basis = np.array([_true_stress_mpa(e, lam) for e in unit]).T  # (n, 5), x = c / scale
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
    err = _true_stress_mpa(c, lam) - sig
    worst = np.abs(err) / scale
    if worst.max() > MAX_FIT_ERROR:
        raise FitDataError(
            f"the best stable Mooney-Rivlin fit misses the data by {worst.max():.3g} x their "
            f"largest stress at stretch {lam[np.argmax(worst)]:.4g} (limit {MAX_FIT_ERROR:g}): "
            "the data are not a uniaxial tension curve of a stable elastomer in this range; "
            "check the data or narrow --max-stretch")
    result = FitResult(
        material=material,
        rmse_mpa=float(np.sqrt(np.mean(err**2))),
        max_rel_error=float(np.max(np.abs(err) / np.abs(sig))),
        stretch_range=(float(lam.min()), float(lam.max())),
        n_points=int(lam.size),
        stable_range=(float(stable_range[0]), float(stable_range[1])),
        min_path_stiffness_mpa=min_stiff,
    )
    logger.info("Mooney-Rivlin fit: mu0 %.4g MPa, rmse %.3g MPa, max rel err %.3g on %d points",
                material.shear_modulus_pa * 1e-6, result.rmse_mpa, result.max_rel_error,
                result.n_points)
    return result


def fit_record(result: FitResult, stretch: ArrayLike, true_stress_mpa: ArrayLike,
               source: str) -> dict:
    """JSON-ready record of a fit: constants (MPa), errors, ranges, the data and its source.

    Adds the stress error at the data points above the fitted range (an extrapolation check,
    these points were not fitted) and the fitted model's stress at every data point.
    """
    lam = np.asarray(stretch, dtype=float)
    sig = np.asarray(true_stress_mpa, dtype=float)
    mat = result.material
    model = mat.uniaxial_true_stress_pa(lam) * 1e-6
    above = lam > result.stretch_range[1]
    return {
        "source": source,
        "model": "incompressible uniaxial 5-parameter Mooney-Rivlin, true stress = "
                 "stretch * nominal stress (data read as true stress: an assumption)",
        "constants_mpa": {k.removesuffix("_pa"): v * 1e-6 for k, v in mat.to_dict().items()},
        "shear_modulus_mpa": mat.shear_modulus_pa * 1e-6,
        "young_modulus_small_strain_mpa": 3.0 * mat.shear_modulus_pa * 1e-6,
        "poisson_ratio": mat.poisson_ratio,
        "rmse_mpa": result.rmse_mpa,
        "max_rel_error": result.max_rel_error,
        "n_points": result.n_points,
        "stretch_range": list(result.stretch_range),
        "stable_range": list(result.stable_range),
        "min_path_stiffness_mpa": result.min_path_stiffness_mpa,
        "extrapolation_rel_error_above_range": {
            f"{x:.4f}": float((m - y) / y) for x, y, m in zip(lam[above], sig[above],
                                                               model[above], strict=True)
        },
        "data": {"stretch": lam.tolist(), "true_stress_mpa": sig.tolist(),
                 "model_true_stress_mpa": model.tolist()},
        "content_hash": mat.content_hash(),
    }


def plot_fit(results: dict[str, tuple[FitResult, NDArray, NDArray]], path: str | Path,
             max_plot_stretch: float = 3.0) -> Path:
    """PNG of fitted curves against data, one colour per label; returns the path.

    Parameters
    ----------
    results : dict
        ``label -> (FitResult, stretch, true_stress_mpa)``.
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
    for (label, (res, lam, sig)), color in zip(results.items(), plt.cm.tab10.colors,
                                               strict=False):
        grid = np.linspace(0.7, max_plot_stretch, 200)
        mat = res.material
        ax.plot(grid, mat.uniaxial_true_stress_pa(grid) * 1e-6, color=color,
                label=f"{label}: fit, mu0 = {mat.shear_modulus_pa * 1e-6:.2f} MPa")
        shown = lam <= max_plot_stretch
        ax.plot(lam[shown], sig[shown], "o", color=color, mfc="none")
        ax.axvspan(*res.stretch_range, color="0.9", zorder=0)
        c_mpa = mat.constants_pa * 1e-6
        for mode, style in zip(INCOMPRESSIBLE_PATHS, ("-", "--", ":"), strict=True):
            ax2.plot(grid, path_derivatives(c_mpa, grid, mode)[1], style, color=color,
                     label=f"{label} {mode}")
    ax.set(xlabel="stretch λ", ylabel="true stress (MPa)",
           title="uniaxial: data (o) and fit (line); grey = fitted range")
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
