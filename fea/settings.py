"""Solver settings: discretisation, Newton and load stepping (frozen dataclass)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass

__all__ = ["LINEAR_SOLVERS", "SolverSettings"]

#: Linear solvers `fea.linsolvers.make_linear_solver` knows.
LINEAR_SOLVERS = ("pardiso", "superlu")


@dataclass(frozen=True)
class SolverSettings:
    """How `fea.solve` discretises and marches. Pressures in Pa.

    Parameters
    ----------
    order : {1, 2}
        Polynomial order of the displacement field (2: quadratic tetrahedra).
    mixed : bool
        Mixed displacement-pressure (u-p) form with a linear pressure field (Taylor-Hood for
        ``order=2``), locking-free for the nearly incompressible material. ``False``: pure
        displacement with a bulk penalty term.
    quadrature_order : int
        Order of the volume quadrature (2 is exact enough for P2 here; see RESULTS.md).
    linear_solver : {"pardiso", "superlu"}
        Sparse direct solver for the Newton systems.
    first_step_pa : float
        First pressure increment from rest. The 1 mm walls are strongly nonlinear from rest
        (bending turns into membrane stretch), so a full Newton step from rest overshoots:
        at θ = 35° a first increment of 0.05 MPa took 10-22 Newton iterations and 35-39 s,
        two of 0.025 MPa 12 iterations and 13 s (Newton stalls above ~0.1 MPa).
    max_step_pa : float
        Largest pressure increment once under way.
    min_step_pa : float
        Cut-back floor: a level whose increment would fall below this fails.
    growth : float
        Factor by which the increment grows after a level converges in few iterations.
    rtol : float
        Newton converges when the (scaled) residual norm is below ``rtol`` times the norm of
        the whole pressure load at the increment's pressure (for displacement-driven increments:
        their out-of-balance force).
    max_newton : int
        Newton iterations per load increment before it is cut back.
    extrapolate : bool
        Start each increment from the extrapolation of the previous converged states (linear
        from two, quadratic from three).
    reuse_factorisation : bool
        Keep PARDISO's fill-reducing ordering (symbolic phase) across the factorisations of
        the tangent, whose sparsity never changes.
    """

    order: int = 2
    mixed: bool = True
    quadrature_order: int = 2
    linear_solver: str = "pardiso"
    first_step_pa: float = 0.025e6
    max_step_pa: float = 0.1e6
    min_step_pa: float = 0.002e6
    growth: float = 1.5
    rtol: float = 1e-5
    max_newton: int = 12
    extrapolate: bool = True
    reuse_factorisation: bool = True

    def __post_init__(self) -> None:
        if self.order not in (1, 2):
            raise ValueError(f"order must be 1 or 2, got {self.order!r}")
        if not 1 <= self.quadrature_order <= 6:
            raise ValueError(f"quadrature_order must be in [1, 6], got {self.quadrature_order!r}")
        if self.linear_solver not in LINEAR_SOLVERS:
            raise ValueError(
                f"linear_solver must be one of {LINEAR_SOLVERS}, got {self.linear_solver!r}")
        if not 0 < self.min_step_pa <= self.first_step_pa <= self.max_step_pa:
            raise ValueError(
                "need 0 < min_step_pa <= first_step_pa <= max_step_pa, got "
                f"{self.min_step_pa!r}, {self.first_step_pa!r}, {self.max_step_pa!r}")
        if not self.growth >= 1.0:
            raise ValueError(f"growth must be >= 1, got {self.growth!r}")
        if not 0 < self.rtol < 1:
            raise ValueError(f"rtol must be in (0, 1), got {self.rtol!r}")
        if self.max_newton < 1:
            raise ValueError(f"max_newton must be >= 1, got {self.max_newton!r}")

    def to_dict(self) -> dict:
        """Plain dict of the settings (JSON-ready)."""
        return asdict(self)

    def content_hash(self) -> str:
        """Stable SHA-256 hex digest of the settings."""
        payload = json.dumps({k: repr(v) for k, v in self.to_dict().items()}, sort_keys=True)
        return hashlib.sha256(f"SolverSettings:{payload}".encode()).hexdigest()
