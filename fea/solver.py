"""`solve`: quasi-static large-deformation response of a tetra mesh to a cavity pressure."""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

from fea.gravity import settle
from fea.material import MooneyRivlin
from fea.meshdata import _as_meshio, mesh_data
from fea.newton import Load, march
from fea.problem import TLModel
from fea.result import SolveResult
from fea.settings import SolverSettings

__all__ = ["solve"]

log = logging.getLogger(__name__)


def _prescribed_levels(prescribed: Mapping[str, tuple[str, ArrayLike]], n: int
                       ) -> tuple[dict[str, str], dict[str, np.ndarray]]:
    specs, values = {}, {}
    for name, item in prescribed.items():
        if not (isinstance(item, tuple) and len(item) == 2):
            raise ValueError(f"prescribed[{name!r}] must be (components, value_m), got {item!r}")
        comps, val = item
        arr = np.broadcast_to(np.asarray(val, dtype=float), (n,)).copy()
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"prescribed[{name!r}] values must be finite, got {val!r}")
        specs[name], values[name] = comps, arr
    return specs, values


def solve(mesh: object, material: MooneyRivlin, pressures_pa: Sequence[float] | ArrayLike,
          pressure_on: str | None = "cavity",
          fixed: Mapping[str, str] | None = None,
          settings: SolverSettings | None = None,
          prescribed: Mapping[str, tuple[str, ArrayLike]] | None = None,
          tip: str = "tip", reactions: Sequence[str] = (), callback=None,
          body_force_n_m3: ArrayLike | None = None) -> SolveResult:
    """Follow the load levels ``pressures_pa`` from rest and return the converged states.

    Total-Lagrangian quasi-static analysis with a follower pressure on the deformed
    ``pressure_on`` facets; see `fea.newton` for the load stepping and `fea.problem` for the
    weak form. Never raises for a load the structure cannot take: the result keeps the
    converged levels and reports the cause (``result.failure``).

    Parameters
    ----------
    mesh : meshio.Mesh or SPAMesh
        Tetra mesh (points in m) with named facet groups (``cell_sets`` on the triangle block).
    material : MooneyRivlin
    pressures_pa : array_like, shape (n,)
        Requested cavity pressures (Pa), in load order (need not be monotone).
    pressure_on : str or None
        Facet group carrying the pressure; ``None`` for no pressure load.
    fixed : dict of str to str, optional
        Facet group -> constrained displacement components, e.g. ``{"clamp": "xyz",
        "sym_x": "x"}`` (default ``{"clamp": "xyz"}``).
    settings : SolverSettings, optional
    prescribed : dict of str to (str, array_like), optional
        Facet group -> (components, displacement in m per level, shape (n,) or scalar), for
        displacement-controlled tests.
    tip : str
        Facet group whose deformed centroid is reported as the tip (skipped if absent).
    reactions : sequence of str
        Facet groups whose reaction forces (N) to report per level (``result.reactions_n``).
    callback : callable, optional
        ``callback(index, LevelStatus)`` after each level.
    body_force_n_m3 : array_like, shape (3,), optional
        Dead body force per unit reference volume (N/m^3), e.g. the self weight
        `fea.gravity.body_force_n_m3`. It acts in full at rest: the march starts from the sagged
        state (`fea.gravity.settle`), which is then the result's rest (reference tip and cavity
        volume); the displacements stay measured from the undeformed mesh.

    Returns
    -------
    SolveResult

    Raises
    ------
    ValueError
        For bad input (unknown group, bad component spec, non-finite pressure), before any
        solving.
    RuntimeError
        If the body cannot carry its own weight (`fea.gravity.settle`).
    """
    t0 = time.perf_counter()
    settings = settings or SolverSettings()
    fixed = dict(fixed) if fixed is not None else {"clamp": "xyz"}
    p = np.atleast_1d(np.asarray(pressures_pa, dtype=float))
    if p.ndim != 1 or len(p) == 0 or not np.all(np.isfinite(p)):
        raise ValueError(f"pressures_pa must be a non-empty 1-D array of finite Pa, got {p!r}")
    specs, values = _prescribed_levels(prescribed or {}, len(p))
    if pressure_on is None and np.any(p != 0.0):
        raise ValueError("pressures_pa must be zero when pressure_on is None")
    data = mesh_data(mesh)
    model = TLModel(data, material, pressure_on, fixed, specs, settings,
                    body_force_n_m3=body_force_n_m3)
    levels = [Load(float(pi), tuple((n, float(values[n][i])) for n in specs))
              for i, pi in enumerate(p)]
    log.info("solving %d levels, %d DOFs", len(levels), model.n_free)
    model.set_load(0.0, dict.fromkeys(specs, 0.0))
    x0 = settle(model, settings)
    statuses, states = march(model, levels, settings, callback=callback, x0=x0)

    to_input = model.edge_operator(data.input_edges)
    has_tip = tip in data.groups
    model.set_load(0.0, dict.fromkeys(specs, 0.0))
    rest = model.full(x0)
    ref_tip = model.tip_position(rest, tip) if has_tip else np.full(3, np.nan)
    ref_vol = model.cavity_volume(rest) if pressure_on else np.nan
    disp = np.array([to_input @ model.nodal_displacement(x) for x in states]).reshape(
        len(states), len(data.input_edges), 3)
    tips = np.array([model.tip_position(x, tip) if has_tip else np.full(3, np.nan)
                     for x in states]).reshape(len(states), 3)
    vols = np.array([model.cavity_volume(x) if pressure_on else np.nan for x in states])
    forces = {g: np.zeros((len(states), 3)) for g in reactions}
    resultants = np.zeros((len(states), 3))
    for i, full in enumerate(states):
        model.set_load(levels[i].pressure_pa)
        resultants[i] = model.pressure_resultant(full)
        for g in reactions:
            forces[g][i] = model.reaction_force(full, g)
    return SolveResult(p, statuses, disp, tips, vols, ref_tip, ref_vol, model.n_free,
                       time.perf_counter() - t0, _as_meshio(mesh), forces, dict(model.timings),
                       resultants, material=material,
                       rest_displacement_m=to_input @ model.nodal_displacement(rest))
