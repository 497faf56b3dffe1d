"""Five-parameter Mooney-Rivlin material, nearly incompressible, as vectorised numpy.

Strain energy per unit reference volume (Pa), with the isochoric invariants
``Ī1 = J^(-2/3) I1`` and ``Ī2 = J^(-4/3) I2`` of the right Cauchy-Green tensor ``C``::

    W = c10 (Ī1-3) + c01 (Ī2-3) + c20 (Ī1-3)^2 + c11 (Ī1-3)(Ī2-3) + c02 (Ī2-3)^2
        + K/2 (J-1)^2

The volumetric part ``U(J) = K/2 (J-1)^2`` is the one of sfepy's ``dw_tl_bulk_penalty``
(``S = K (J-1) J C^-1``) and of the mixed u-p form with ``dw_tl_bulk_pressure`` and a
``p = -K (J-1)`` constraint (``p`` positive in compression; the stress term is ``-p J C^-1``,
the same ``K (J-1) J C^-1`` as the penalty). The initial shear modulus is
``mu0 = 2 (c10 + c01)``; the small-strain bulk modulus is ``K``. If no bulk modulus is given,
``K = 100 mu0`` (Poisson ratio ~0.495).

Tensor conventions: stress and tangent act on stacks of ``C`` with shape ``(..., 3, 3)``.
``pk2_stress`` returns ``S = 2 dW/dC`` (..., 3, 3) and ``material_tangent`` returns
``D = dS/dE = 4 d2W/dC2`` (..., 3, 3, 3, 3) with ``E = (C - I)/2``. ``to_voigt_stress`` and
``to_voigt_tangent`` map them to sfepy's Voigt order (11, 22, 33, 12, 13, 23) holding plain tensor
components (no factor 2 on shear), which is what sfepy's hyperelastic kernels produce.

The incompressible closed forms (uniaxial, equibiaxial, planar/plane-strain) evaluate ``W`` on
isochoric principal stretches, where ``Ī1 = I1`` and ``Ī2 = I2``.

Stability (Drucker-type): ``d²W/dλ² > 0`` along the incompressible uniaxial, equibiaxial and
planar paths. A material is refused (:class:`fea.errors.MaterialError`) unless it holds for
every stretch in ``STABLE_STRETCH_RANGE`` (0.7..2.0, the range the actuator walls reach and the
fits of :mod:`fea.fit` are required stable on); ``stable_range=None`` skips the check, for
deliberately unstable materials (e.g. a limit-point test).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable
from dataclasses import InitVar, asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fea.errors import MaterialError

__all__ = [
    "DEFAULT_BULK_TO_SHEAR",
    "INCOMPRESSIBLE_PATHS",
    "STABLE_SEARCH_RANGE",
    "STABLE_STRETCH_RANGE",
    "MooneyRivlin",
    "invariant_derivatives",
    "path_derivatives",
    "path_stiffness",
    "stability_grid",
    "stable_interval",
    "to_voigt_stress",
    "to_voigt_tangent",
]

#: Default ratio of bulk modulus to initial shear modulus (nu = (3k-2)/(6k+2) ~ 0.495).
DEFAULT_BULK_TO_SHEAR = 100.0

#: Voigt order of sfepy: 11, 22, 33, 12, 13, 23.
VOIGT_INDEX = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))

_CONSTANT_NAMES = ("c10_pa", "c01_pa", "c20_pa", "c11_pa", "c02_pa")

#: Stretches over which every material must be stable (see the module doc).
STABLE_STRETCH_RANGE = (0.7, 2.0)
_N_STABILITY_POINTS = 41
#: Stretches in which `stable_interval` looks for the ends of the stable interval.
STABLE_SEARCH_RANGE = (0.2, 5.0)


def invariant_derivatives(
    constants_pa: ArrayLike, i1: ArrayLike, i2: ArrayLike
) -> tuple[NDArray, NDArray]:
    """First derivatives of the isochoric energy with respect to the (isochoric) invariants.

    Parameters
    ----------
    constants_pa : array_like, shape (..., 5)
        ``(c10, c01, c20, c11, c02)`` in Pa; leading axes broadcast against ``i1``.
    i1, i2 : array_like
        Isochoric invariants ``Ī1``, ``Ī2`` (dimensionless), broadcastable shapes.

    Returns
    -------
    w1, w2 : ndarray
        ``dW/dĪ1 = c10 + 2 c20 (Ī1-3) + c11 (Ī2-3)`` and
        ``dW/dĪ2 = c01 + c11 (Ī1-3) + 2 c02 (Ī2-3)`` in Pa. The second derivatives are the
        constants ``W11 = 2 c20``, ``W12 = c11``, ``W22 = 2 c02``.
    """
    c = np.asarray(constants_pa, dtype=float)
    a, b = np.asarray(i1, dtype=float) - 3.0, np.asarray(i2, dtype=float) - 3.0
    w1 = c[..., 0] + 2.0 * c[..., 2] * a + c[..., 3] * b
    w2 = c[..., 1] + c[..., 3] * a + 2.0 * c[..., 4] * b
    return w1, w2


def _uniaxial(lam: NDArray) -> tuple[NDArray, ...]:
    return (lam**2 + 2 / lam, 2 * lam - 2 / lam**2, 2 + 4 / lam**3,
            2 * lam + 1 / lam**2, 2 - 2 / lam**3, 6 / lam**4)


def _equibiaxial(lam: NDArray) -> tuple[NDArray, ...]:
    return (2 * lam**2 + lam**-4, 4 * lam - 4 * lam**-5, 4 + 20 * lam**-6,
            lam**4 + 2 * lam**-2, 4 * lam**3 - 4 * lam**-3, 12 * lam**2 + 12 * lam**-4)


def _planar(lam: NDArray) -> tuple[NDArray, ...]:
    i, di, ddi = lam**2 + 1 + lam**-2, 2 * lam - 2 * lam**-3, 2 + 6 * lam**-4
    return i, di, ddi, i, di, ddi


#: Incompressible homogeneous paths, stretch lam -> (I1, I1', I1'', I2, I2', I2'') along lam.
#: uniaxial: (lam, lam^-1/2, lam^-1/2); equibiaxial: (lam, lam, lam^-2);
#: planar (pure shear / plane strain, e.g. tube inflation): (lam, 1, 1/lam).
INCOMPRESSIBLE_PATHS: dict[str, Callable[[NDArray], tuple[NDArray, ...]]] = {
    "uniaxial": _uniaxial,
    "equibiaxial": _equibiaxial,
    "planar": _planar,
}


def path_derivatives(
    constants_pa: ArrayLike, stretch: ArrayLike, mode: str = "uniaxial"
) -> tuple[NDArray, NDArray]:
    """``dW/dλ`` and ``d²W/dλ²`` (Pa) along an incompressible homogeneous path.

    ``dW/dλ`` is the nominal stress for ``uniaxial``, twice the in-plane nominal stress for
    ``equibiaxial`` and the nominal stress ``P_1`` for ``planar``. ``d²W/dλ² > 0`` is the
    (Drucker-type) stability condition along the path.

    Parameters
    ----------
    constants_pa : array_like, shape (5,)
        ``(c10, c01, c20, c11, c02)`` in Pa.
    stretch : array_like
        Principal stretch ``λ > 0`` (dimensionless), any shape.
    mode : {"uniaxial", "equibiaxial", "planar"}

    Returns
    -------
    dw, ddw : ndarray, shape of ``stretch``
    """
    if mode not in INCOMPRESSIBLE_PATHS:
        raise ValueError(f"mode must be one of {sorted(INCOMPRESSIBLE_PATHS)}, got {mode!r}")
    lam = np.asarray(stretch, dtype=float)
    if not np.all(np.isfinite(lam)) or np.any(lam <= 0.0):
        raise ValueError(f"stretch must be finite and > 0, got min {np.min(lam)!r}")
    c = np.asarray(constants_pa, dtype=float)
    i1, di1, ddi1, i2, di2, ddi2 = INCOMPRESSIBLE_PATHS[mode](lam)
    w1, w2 = invariant_derivatives(c, i1, i2)
    dw = w1 * di1 + w2 * di2
    ddw = (w1 * ddi1 + w2 * ddi2 + 2.0 * c[2] * di1**2 + 2.0 * c[3] * di1 * di2
           + 2.0 * c[4] * di2**2)
    return dw, ddw


def path_stiffness(constants: ArrayLike, stretch: ArrayLike) -> NDArray:
    """``d²W/dλ²`` along every incompressible path, shape (n_paths, *stretch.shape), in the
    unit of ``constants`` (order of `INCOMPRESSIBLE_PATHS`)."""
    return np.array([path_derivatives(constants, stretch, mode)[1]
                     for mode in INCOMPRESSIBLE_PATHS])


def stability_grid(stable_range: tuple[float, float]) -> NDArray:
    """Stretches at which stability over ``stable_range`` is checked (41 points and 1.0)."""
    lo, hi = stable_range
    return np.union1d(np.linspace(lo, hi, _N_STABILITY_POINTS), [1.0])


def stable_interval(constants: ArrayLike) -> tuple[float, float] | None:
    """The stretch interval around 1 where ``d²W/dλ² > 0`` on all three paths (the Drucker
    stability range), found on 400 log-spaced stretches in `STABLE_SEARCH_RANGE` (an end at
    0.2 or 5.0 means "at least"); None if not even stable at 1. ``constants``: shape (5,),
    any unit."""
    grid = np.union1d(np.geomspace(*STABLE_SEARCH_RANGE, 400), [1.0])
    ok = (path_stiffness(constants, grid) > 0.0).all(axis=0)
    i = int(np.flatnonzero(grid == 1.0)[0])
    if not ok[i]:
        return None
    lo, hi = i, i
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    while hi < grid.size - 1 and ok[hi + 1]:
        hi += 1
    return float(grid[lo]), float(grid[hi])


def _is_finite_number(value: object) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and math.isfinite(value)


def _dyad(a: NDArray, b: NDArray) -> NDArray:
    return a[..., :, :, None, None] * b[..., None, None, :, :]


def _sym_product(a: NDArray) -> NDArray:
    """``(A_ik A_jl + A_il A_jk) / 2`` (..., 3, 3, 3, 3) for a symmetric ``A``."""
    return 0.5 * (np.einsum("...ik,...jl->...ijkl", a, a) + np.einsum("...il,...jk->...ijkl", a, a))


def to_voigt_stress(s: ArrayLike) -> NDArray:
    """(..., 3, 3) symmetric tensor -> (..., 6) in sfepy's order 11, 22, 33, 12, 13, 23."""
    row, col = np.array(VOIGT_INDEX).T
    return np.asarray(s)[..., row, col]


def to_voigt_tangent(d: ArrayLike) -> NDArray:
    """(..., 3, 3, 3, 3) tangent -> (..., 6, 6) tensor components in sfepy's Voigt order."""
    d = np.asarray(d)
    row, col = np.array(VOIGT_INDEX).T
    return d[..., row[:, None], col[:, None], row[None, :], col[None, :]]


@dataclass(frozen=True)
class MooneyRivlin:
    """Nearly incompressible 5-parameter Mooney-Rivlin solid, constants in Pa (see module doc).

    Parameters
    ----------
    c10_pa, c01_pa, c20_pa, c11_pa, c02_pa : float
        Constants of the isochoric energy in Pa.
    bulk_modulus_pa : float, optional
        Bulk modulus ``K`` (Pa) of ``U(J) = K/2 (J-1)^2``. Default ``100 * shear_modulus_pa``.
    stable_range : (float, float) or None
        Stretches over which the material must be Drucker-stable (not stored: not part of the
        material's identity or hash). None: no check.

    Raises
    ------
    MaterialError
        A ``ValueError``: a constant is not finite, the initial shear modulus ``2 (c10 + c01)``
        is not > 0, the bulk modulus is not > 0, or the material is unstable in
        ``stable_range`` (the message says on which path, at which stretch, and the stable
        interval).
    """

    c10_pa: float
    c01_pa: float
    c20_pa: float = 0.0
    c11_pa: float = 0.0
    c02_pa: float = 0.0
    bulk_modulus_pa: float | None = None
    stable_range: InitVar[tuple[float, float] | None] = STABLE_STRETCH_RANGE

    def __post_init__(self, stable_range: tuple[float, float] | None) -> None:
        for name in _CONSTANT_NAMES:
            value = getattr(self, name)
            if not _is_finite_number(value):
                raise MaterialError(f"{name} must be a finite number in Pa, got {value!r}")
            object.__setattr__(self, name, float(value))
        mu0 = 2.0 * (self.c10_pa + self.c01_pa)
        if not mu0 > 0.0:
            raise MaterialError(
                "initial shear modulus 2*(c10_pa + c01_pa) must be > 0 for a stable material, "
                f"got {mu0!r} Pa (c10_pa={self.c10_pa!r}, c01_pa={self.c01_pa!r})"
            )
        bulk = self.bulk_modulus_pa
        if bulk is None:
            bulk = DEFAULT_BULK_TO_SHEAR * mu0
        if not (_is_finite_number(bulk) and bulk > 0.0):
            raise MaterialError(f"bulk_modulus_pa must be finite and > 0 Pa, got {bulk!r}")
        object.__setattr__(self, "bulk_modulus_pa", float(bulk))
        if stable_range is not None:
            self._check_stable(tuple(stable_range))

    def _check_stable(self, stable_range: tuple[float, float]) -> None:
        """Raise MaterialError if d²W/dλ² <= 0 on a path somewhere in ``stable_range``."""
        grid = stability_grid(stable_range)
        stiff = path_stiffness(self.constants_pa, grid) * 1e-6  # MPa
        if (stiff > 0.0).all():
            return
        mode_i, lam_i = np.unravel_index(np.argmin(stiff), stiff.shape)
        constants = ", ".join(f"{n.removesuffix('_pa')}={getattr(self, n) * 1e-6:g}"
                              for n in _CONSTANT_NAMES)
        interval = stable_interval(self.constants_pa)
        stable = ("not even at stretch 1" if interval is None else
                  "only for stretches in [{:.3g}, {:.3g}]".format(*interval))
        raise MaterialError(
            f"Mooney-Rivlin constants {constants} MPa are Drucker-unstable: d2W/dlambda2 = "
            f"{stiff[mode_i, lam_i]:.4g} MPa < 0 on the {list(INCOMPRESSIBLE_PATHS)[mode_i]} "
            f"path at stretch {grid[lam_i]:.3g}; they are stable {stable}, and must be for "
            f"[{stable_range[0]:g}, {stable_range[1]:g}] (the range the actuator walls reach); "
            "fit constants with `spatwin fit-material` (it enforces this) or use a preset of "
            "fea.presets")

    @classmethod
    def from_mpa(
        cls,
        c10: float,
        c01: float,
        c20: float = 0.0,
        c11: float = 0.0,
        c02: float = 0.0,
        bulk_modulus: float | None = None,
        stable_range: tuple[float, float] | None = STABLE_STRETCH_RANGE,
    ) -> MooneyRivlin:
        """Build from constants in MPa (bulk modulus too; ``None`` -> 100 x shear modulus);
        ``stable_range`` as in the class."""
        mpa = 1.0e6
        return cls(c10 * mpa, c01 * mpa, c20 * mpa, c11 * mpa, c02 * mpa,
                   None if bulk_modulus is None else bulk_modulus * mpa, stable_range)

    # ------------------------------------------------------------------ scalars, identity
    @property
    def constants_pa(self) -> NDArray:
        """``(c10, c01, c20, c11, c02)`` in Pa, shape (5,)."""
        return np.array([getattr(self, n) for n in _CONSTANT_NAMES])

    @property
    def shear_modulus_pa(self) -> float:
        """Initial (small-strain) shear modulus ``2 (c10 + c01)`` in Pa."""
        return 2.0 * (self.c10_pa + self.c01_pa)

    @property
    def poisson_ratio(self) -> float:
        """Small-strain Poisson ratio ``(3K - 2mu) / (6K + 2mu)``."""
        k, mu = self.bulk_modulus_pa, self.shear_modulus_pa
        return (3.0 * k - 2.0 * mu) / (6.0 * k + 2.0 * mu)

    def to_dict(self) -> dict[str, float]:
        """Plain dict of the six constants in Pa (JSON-ready)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, float]) -> MooneyRivlin:
        """Inverse of :meth:`to_dict`."""
        return cls(**data)

    def content_hash(self) -> str:
        """Stable SHA-256 hex digest of the constants (``repr`` of the floats, sorted keys)."""
        payload = json.dumps({k: repr(v) for k, v in self.to_dict().items()}, sort_keys=True)
        return hashlib.sha256(f"MooneyRivlin:{payload}".encode()).hexdigest()

    # ------------------------------------------------------------------ invariants
    def W_derivatives(self, i1: ArrayLike, i2: ArrayLike) -> tuple[NDArray, NDArray]:
        """``(dW/dĪ1, dW/dĪ2)`` in Pa at (isochoric) invariants; see `invariant_derivatives`."""
        return invariant_derivatives(self.constants_pa, i1, i2)

    @staticmethod
    def _kinematics(c_tensor: ArrayLike) -> tuple[NDArray, ...]:
        c = np.asarray(c_tensor, dtype=float)
        if c.shape[-2:] != (3, 3):
            raise ValueError(f"C must have shape (..., 3, 3), got {c.shape}")
        det = np.linalg.det(c)
        if not np.all(det > 0.0):
            raise ValueError(f"det C must be > 0 (no inverted material), got min {det.min()!r}")
        j = np.sqrt(det)
        c_inv = np.linalg.inv(c)
        i1 = np.trace(c, axis1=-2, axis2=-1)
        i2 = 0.5 * (i1**2 - np.einsum("...ij,...ji->...", c, c))
        return c, j, c_inv, i1, i2, j ** (-2.0 / 3.0) * i1, j ** (-4.0 / 3.0) * i2

    def strain_energy(self, c_tensor: ArrayLike) -> NDArray:
        """Strain energy density ``W`` (Pa = J/m^3), shape ``C.shape[:-2]``."""
        _, j, _, _, _, i1b, i2b = self._kinematics(c_tensor)
        c10, c01, c20, c11, c02 = self.constants_pa
        a, b = i1b - 3.0, i2b - 3.0
        iso = c10 * a + c01 * b + c20 * a**2 + c11 * a * b + c02 * b**2
        return iso + 0.5 * self.bulk_modulus_pa * (j - 1.0) ** 2

    def _stress_parts(self, c_tensor: ArrayLike) -> tuple[NDArray, ...]:
        c, j, c_inv, i1, i2, i1b, i2b = self._kinematics(c_tensor)
        eye = np.eye(3)
        j23, j43 = j[..., None, None] ** (-2.0 / 3.0), j[..., None, None] ** (-4.0 / 3.0)
        b1 = j23 * eye - i1b[..., None, None] / 3.0 * c_inv  # dĪ1/dC
        b2 = j43 * (i1[..., None, None] * eye - c) - 2.0 / 3.0 * i2b[..., None, None] * c_inv
        w1, w2 = self.W_derivatives(i1b, i2b)
        return c, j, c_inv, i1, i1b, i2b, b1, b2, w1[..., None, None], w2[..., None, None]

    def pk2_stress(self, c_tensor: ArrayLike) -> NDArray:
        """Second Piola-Kirchhoff stress ``S = 2 dW/dC`` (Pa), shape (..., 3, 3)."""
        _, j, c_inv, _, _, _, b1, b2, w1, w2 = self._stress_parts(c_tensor)
        jj = j[..., None, None]
        return 2.0 * (w1 * b1 + w2 * b2) + self.bulk_modulus_pa * (jj - 1.0) * jj * c_inv

    def material_tangent(self, c_tensor: ArrayLike) -> NDArray:
        """Material tangent ``D = dS/dE = 2 dS/dC`` (Pa), shape (..., 3, 3, 3, 3).

        Has the minor and major symmetries; ``to_voigt_tangent`` gives sfepy's 6 x 6 form.
        """
        c, j, c_inv, i1, i1b, i2b, b1, b2, w1, w2 = self._stress_parts(c_tensor)
        _, _, c20, c11, c02 = self.constants_pa
        eye = np.eye(3)
        eye4 = 0.5 * (np.einsum("ik,jl->ijkl", eye, eye) + np.einsum("il,jk->ijkl", eye, eye))
        ident_cinv = _sym_product(c_inv)  # -dC^-1/dC
        e4 = (...,) + (None,) * 4
        jj, k = j[e4], self.bulk_modulus_pa
        j23, j43 = jj ** (-2.0 / 3.0), jj ** (-4.0 / 3.0)
        db1 = (-j23 / 3.0 * _dyad(np.broadcast_to(eye, c.shape), c_inv)
               - _dyad(c_inv, b1) / 3.0 + i1b[e4] / 3.0 * ident_cinv)
        db2 = (-2.0 / 3.0 * j43 * _dyad(i1[..., None, None] * eye - c, c_inv)
               + j43 * (np.einsum("ij,kl->ijkl", eye, eye) - eye4)
               - 2.0 / 3.0 * _dyad(c_inv, b2) + 2.0 / 3.0 * i2b[e4] * ident_cinv)
        iso = 4.0 * (w1[..., None, None] * db1 + w2[..., None, None] * db2
                     + 2.0 * c20 * _dyad(b1, b1) + c11 * (_dyad(b1, b2) + _dyad(b2, b1))
                     + 2.0 * c02 * _dyad(b2, b2))
        vol = k * (2.0 * jj**2 - jj) * _dyad(c_inv, c_inv) - 2.0 * k * (jj**2 - jj) * ident_cinv
        return iso + vol

    # ------------------------------------------------------------------ closed forms
    def uniaxial_nominal_stress_pa(self, stretch: ArrayLike) -> NDArray:
        """Incompressible uniaxial nominal stress ``P = 2(λ-λ^-2)(W1 + W2/λ)`` (Pa)."""
        return path_derivatives(self.constants_pa, stretch, "uniaxial")[0]

    def uniaxial_true_stress_pa(self, stretch: ArrayLike) -> NDArray:
        """Incompressible uniaxial true (Cauchy) stress ``σ = λ P`` (Pa)."""
        return np.asarray(stretch, dtype=float) * self.uniaxial_nominal_stress_pa(stretch)
