"""What `fea.solve` returns: per-level status and the fields of the converged levels."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import meshio
import numpy as np
from numpy.typing import NDArray

from fea.material import MooneyRivlin

__all__ = ["LevelStatus", "SolveResult"]


@dataclass(frozen=True)
class LevelStatus:
    """How one requested load level went.

    Attributes
    ----------
    pressure_pa : float
        Requested cavity pressure (Pa).
    converged : bool
    newton_iterations : int
        Newton iterations spent reaching the level (all increments, failed ones included).
    residual : float
        Final residual relative to the whole pressure load (or, for a displacement-driven
        increment, to its out-of-balance force).
    wall_time_s : float
    increments : int
        Converged load increments from the previous level.
    cause : str
        Why the level failed ("" when converged).
    """

    pressure_pa: float
    converged: bool
    newton_iterations: int
    residual: float
    wall_time_s: float
    increments: int
    cause: str = ""


@dataclass
class SolveResult:
    """Result of `fea.solve`: the converged levels, in order, and a status for every level.

    Attributes
    ----------
    pressures_pa : ndarray, shape (n,)
        Requested pressures.
    status : list of LevelStatus, length n
    displacement_m : ndarray, shape (k, n_points, 3)
        Displacement at every input mesh point for the ``k`` converged levels (the first k).
    tip_m : ndarray, shape (k, 3)
        Tip position (reference-area-weighted mean of the deformed ``tip`` facets); NaN if the
        mesh has no ``tip`` group.
    cavity_volume_m3 : ndarray, shape (k,)
        Volume enclosed by the deformed pressure group; NaN without one.
    reference_tip_m : ndarray, shape (3,)
    reference_cavity_volume_m3 : float
    n_dofs : int
        Unknowns of the Newton systems.
    wall_time_s : float
        Whole solve including the problem set-up.
    mesh : meshio.Mesh
        The input mesh (points in m), for export.
    timings : dict
        Wall times (s) and counts: problem build, residuals, tangents, factorisations, solves.
    material : MooneyRivlin or None
        The material solved with (stresses in the VTU series need it).
    rest_displacement_m : ndarray, shape (n_points, 3) or None
        Displacement of the rest state the levels start from (zero without a body force).
    reactions_n : dict of str to ndarray (k, 3)
        Reaction forces (N) on the requested facet groups (NaN for a component another group
        constrains on shared nodes).
    pressure_resultant_n : ndarray, shape (k, 3)
        Resultant force (N) of the pressure on the deformed pressure group, integrated apart
        from the solver's pressure term (`fea.problem.TLModel.pressure_resultant`); zeros
        without one. With the reactions (and the weight) it closes the body's equilibrium.
    """

    pressures_pa: NDArray
    status: list[LevelStatus]
    displacement_m: NDArray
    tip_m: NDArray
    cavity_volume_m3: NDArray
    reference_tip_m: NDArray
    reference_cavity_volume_m3: float
    n_dofs: int
    wall_time_s: float
    mesh: meshio.Mesh = field(repr=False)
    reactions_n: dict[str, NDArray] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    pressure_resultant_n: NDArray = field(default_factory=lambda: np.zeros((0, 3)))
    material: MooneyRivlin | None = field(default=None, repr=False)
    rest_displacement_m: NDArray | None = field(default=None, repr=False)

    @property
    def converged(self) -> bool:
        """True when every requested level converged."""
        return all(s.converged for s in self.status)

    @property
    def n_converged(self) -> int:
        """Number of levels reached (they are the first ones)."""
        return len(self.displacement_m)

    @property
    def failure(self) -> str:
        """Cause of the first failed level ("" if all converged)."""
        return next((s.cause for s in self.status if not s.converged), "")

    @property
    def newton_iterations(self) -> int:
        """Newton iterations over all levels."""
        return sum(s.newton_iterations for s in self.status)

    def summary(self) -> str:
        """One line: levels reached, iterations, time, failure cause."""
        reached = self.pressures_pa[self.n_converged - 1] / 1e6 if self.n_converged else 0.0
        text = (f"{self.n_converged}/{len(self.pressures_pa)} levels (up to {reached:.4g} MPa), "
                f"{self.newton_iterations} Newton iterations, {self.n_dofs} DOFs, "
                f"{self.wall_time_s:.1f} s")
        return text + (f"; FAILED: {self.failure}" if self.failure else "")

    def write_vtu_series(self, folder: str | Path) -> Path:
        """Write one VTU per converged level and a ParaView ``.pvd``: point data ``u`` (m)
        and, when the material is known, the stress and strain cell data of `fea.export`.

        Returns the path of the ``.pvd`` file. Writes are atomic per file.
        """
        from fea.export import write_vtu_series

        return write_vtu_series(self.mesh, self.displacement_m,
                                self.pressures_pa[: self.n_converged], folder,
                                material=self.material)

    def min_jacobian(self) -> NDArray:
        """Smallest ``J = det F`` (k,) over the elements and quadrature points of each
        converged level (`fea.fields`); > 0: no inverted element."""
        from fea.fields import deformation_gradients

        return np.array([np.linalg.det(deformation_gradients(self.mesh, u)).min()
                         for u in self.displacement_m])

    def tip_angles_deg(self, group: str = "tip", rest: bool = False) -> NDArray:
        """Bending angle and twist (k, 2) deg of the facet group ``group`` at each converged
        level (`fea.tip_orientation`); ``rest=True`` prepends the rest state's row."""
        from fea.meshdata import mesh_data
        from fea.tip_orientation import tip_angles_deg

        data = mesh_data(self.mesh)
        u = self.displacement_m
        if rest:
            u0 = (np.zeros_like(self.mesh.points[:, :3]) if self.rest_displacement_m is None
                  else self.rest_displacement_m)
            u = np.concatenate([u0[None], u])
        return tip_angles_deg(data.points_m, data.facet_group(group), u[:, data.input_vertex])

    def as_arrays(self) -> dict[str, NDArray]:
        """Per-level arrays (converged levels): pressure, tip, cavity volume, iterations."""
        k = self.n_converged
        return {
            "pressure_pa": np.asarray(self.pressures_pa[:k], dtype=float),
            "tip_m": self.tip_m,
            "cavity_volume_m3": self.cavity_volume_m3,
            "newton_iterations": np.array([s.newton_iterations for s in self.status[:k]]),
        }
