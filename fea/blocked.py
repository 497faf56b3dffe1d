"""Blocked tip force: what the actuator pushes with when its tip face is held.

The clamped face is held in place and the tip face is held in the components ``hold`` (default
``"xyz"``: every displacement component zero; ``"z"``: against a frictionless plate normal to
z, free to slide and turn, as a gripper finger presses) while the cavity pressure ramps from
rest. The blocked force is the force the tip face exerts on its holder (what a load cell there
reads): minus the holder's reaction on the tip face, summed over its nodes (N, per axis; a
component the holder does not hold is zero up to the solver's tolerance). Held in full, the
tip pushes mostly along x (default design at theta = 90: 110.8 N at 0.6 MPa, 64 % of the
pressure times the chambers' inner section) and carries the bending as a moment; the z push of
a bending actuator is the ``hold="z"`` force (3.99 N there; benchmarks/RESULTS.md). With
``hold_at_mm`` the holder first moves the held components by that much (a plate at a given
height: the tip pressed onto an object before the pressure rises), then holds them there.
The equilibrium of the whole body closes it::

    R_tip + R_clamp + P + W = 0

with the two reactions from the solver's residual, ``P`` the resultant of the pressure on the
deformed cavity walls integrated apart from the solver's pressure term
(`fea.problem.TLModel.pressure_resultant`) and ``W`` the weight (zero without a body force).
The inlet is an opening of the cavity in the clamped face, so ``P`` is not zero: about the
pressure times the inlet's area, along +x.

>>> import numpy as np
>>> from fea.blocked import BlockedForce
>>> f = BlockedForce(90.0, [0.0, 0.3, 0.6], np.array([[0, 0, 0], [0, 0, 1.0], [0, 0, 2.0]]),
...                  np.zeros((3, 3)), np.zeros((3, 3)))
>>> [round(float(v), 3) for v in f.force_at([0.45])[0]]
[0.0, 0.0, 1.5]
"""

from __future__ import annotations

import hashlib
import json
import logging
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import ArrayLike, NDArray

from fea.curve import CURVE_STEP_MPA, curve_key, curve_pressures_mpa, pchip_in_range
from fea.material import MooneyRivlin
from fea.meshdata import mesh_data
from fea.settings import SolverSettings
from geometry.store import atomic_write

__all__ = ["BLOCKED_FORMAT_VERSION", "FULL_HOLD", "BlockedForce", "blocked_curve",
           "blocked_force", "blocked_key"]

log = logging.getLogger(__name__)

#: Bumped whenever what a cached blocked-force curve holds changes.
BLOCKED_FORMAT_VERSION = "1"
#: Components in which the tip face is held by default: all.
FULL_HOLD = "xyz"
_META_KEY = b"spa_twin.blocked_force"
_COLUMNS = ("pressure_mpa", "fx_n", "fy_n", "fz_n", "force_n", "clamp_fx_n", "clamp_fy_n",
            "clamp_fz_n", "cavity_fx_n", "cavity_fy_n", "cavity_fz_n", "equilibrium_error_n")


@dataclass(frozen=True, eq=False)
class BlockedForce:
    """Blocked tip force of one design along a pressure ramp from 0.

    Attributes
    ----------
    theta_deg : float
    pressures_mpa : ndarray, shape (n,)
        Strictly increasing, starting at 0.
    force_n : ndarray, shape (n, 3)
        Force of the tip face on its holder (N), design frame.
    clamp_reaction_n : ndarray, shape (n, 3)
        Force of the clamp on the body (N).
    cavity_force_n : ndarray, shape (n, 3)
        Resultant of the pressure on the deformed cavity walls (N).
    weight_n : ndarray, shape (3,)
        Weight of the body (N); zeros without gravity.
    meta : dict
        Design, material, mesh and solver settings, gravity, solver statistics.
    """

    theta_deg: float
    pressures_mpa: NDArray
    force_n: NDArray
    clamp_reaction_n: NDArray
    cavity_force_n: NDArray
    weight_n: NDArray = field(default_factory=lambda: np.zeros(3))
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        p = np.asarray(self.pressures_mpa, dtype=float)
        if p.ndim != 1 or len(p) < 2 or p[0] != 0.0 or np.any(np.diff(p) <= 0):
            raise ValueError(f"pressures_mpa must start at 0 and increase strictly, got {p!r}")
        object.__setattr__(self, "pressures_mpa", p)
        for name in ("force_n", "clamp_reaction_n", "cavity_force_n"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != (len(p), 3):
                raise ValueError(f"{name} must have shape ({len(p)}, 3), got {arr.shape}")
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "weight_n", np.asarray(self.weight_n, dtype=float).reshape(3))

    @property
    def p_max_mpa(self) -> float:
        """Highest pressure (MPa)."""
        return float(self.pressures_mpa[-1])

    @property
    def magnitude_n(self) -> NDArray:
        """``|force_n|`` per level (n,), N."""
        return np.linalg.norm(self.force_n, axis=1)

    @property
    def equilibrium_error_n(self) -> NDArray:
        """``|R_tip + R_clamp + P + W|`` per level (n,), N (``R_tip = -force_n``)."""
        total = -self.force_n + self.clamp_reaction_n + self.cavity_force_n + self.weight_n
        return np.linalg.norm(total, axis=1)

    def force_at(self, pressure_mpa: ArrayLike) -> NDArray:
        """Blocked force (k, 3) N at pressures (k,) MPa, by monotone PCHIP per axis.

        Raises
        ------
        ValueError
            If a pressure is outside ``[0, p_max_mpa]`` (no extrapolation).
        """
        return pchip_in_range(self.pressures_mpa, self.force_n, pressure_mpa)

    def _columns(self) -> dict[str, NDArray]:
        values = [self.pressures_mpa, *self.force_n.T, self.magnitude_n,
                  *self.clamp_reaction_n.T, *self.cavity_force_n.T, self.equilibrium_error_n]
        return dict(zip(_COLUMNS, values, strict=True))

    def to_frame(self):
        """pandas DataFrame: pressure_mpa, fx_n, fy_n, fz_n, force_n (magnitude), the clamp
        reaction and cavity resultant per axis, and the equilibrium error (N)."""
        import pandas as pd

        return pd.DataFrame(self._columns())

    def save(self, path: str | Path) -> Path:
        """Write Parquet (columns as `to_frame`, theta, weight and meta as JSON), atomically."""
        path = Path(path)
        table = pa.table({c: np.asarray(v, dtype=float) for c, v in self._columns().items()})
        meta = {"theta_deg": self.theta_deg, "weight_n": self.weight_n.tolist(),
                "meta": self.meta}
        table = table.replace_schema_metadata({_META_KEY: json.dumps(meta, default=str)})
        atomic_write(path, lambda tmp: pq.write_table(table, tmp))
        return path

    @classmethod
    def load(cls, path: str | Path) -> BlockedForce:
        """Read a curve written by `save`.

        Raises
        ------
        ValueError
            If the file is not a blocked-force curve.
        """
        table = pq.read_table(path)
        raw = (table.schema.metadata or {}).get(_META_KEY)
        if raw is None:
            raise ValueError(f"{path}: not a blocked-force curve (no {_META_KEY.decode()} "
                             "metadata; `spatwin fea --blocked` writes them)")
        meta = json.loads(raw)
        col = {c: table.column(c).to_numpy() for c in _COLUMNS}

        def triple(prefix: str) -> NDArray:
            return np.stack([col[f"{prefix}{a}_n"] for a in "xyz"], axis=1)

        return cls(float(meta["theta_deg"]), col["pressure_mpa"], triple("f"),
                   triple("clamp_f"), triple("cavity_f"), np.asarray(meta["weight_n"]),
                   meta["meta"])


def blocked_force(spa, material: MooneyRivlin, pressures_pa: ArrayLike,
                  settings: SolverSettings | None = None, *, hold: str = FULL_HOLD,
                  hold_at_mm: float = 0.0, body_force_n_m3: ArrayLike | None = None
                  ) -> BlockedForce:
    """Solve the actuator with its tip face held and return the blocked force per level.

    Parameters
    ----------
    spa : geometry.SPAMesh
        Meshed actuator with facet groups ``clamp``, ``tip`` and ``cavity``.
    material : MooneyRivlin
    pressures_pa : array_like, shape (n,)
        Increasing cavity pressures (Pa); the rest level 0 is added if absent.
    settings : SolverSettings, optional
    hold : str
        Displacement components of the tip face held (distinct letters of "xyz").
    hold_at_mm : float
        Displacement (mm) of each held component, applied at rest before the pressure (0:
        held where it is).
    body_force_n_m3 : array_like, shape (3,), optional
        Body force per unit volume (`fea.gravity.body_force_n_m3`); the holders then carry
        the weight too.

    Returns
    -------
    BlockedForce

    Raises
    ------
    ValueError
        If ``hold`` is not a set of letters from "xyz".
    RuntimeError
        If the solver cannot reach the last pressure (the message gives where and why).
    """
    from fea.solver import solve

    settings = settings or SolverSettings()
    p = np.atleast_1d(np.asarray(pressures_pa, dtype=float))
    if p.size and p[0] != 0.0:
        p = np.concatenate([[0.0], p])
    if not np.isfinite(hold_at_mm):
        raise ValueError(f"hold_at_mm must be finite, got {hold_at_mm!r}")
    fixed, prescribed = {"clamp": "xyz", "tip": hold}, None
    if hold_at_mm:
        fixed, prescribed = {"clamp": "xyz"}, {"tip": (hold, hold_at_mm * 1e-3)}
    result = solve(spa, material, p, pressure_on="cavity", fixed=fixed, prescribed=prescribed,
                   settings=settings, reactions=("tip", "clamp"),
                   body_force_n_m3=body_force_n_m3)
    design = getattr(spa, "design", None)
    theta = float(design.theta_deg) if design is not None else float("nan")
    if not result.converged:
        raise RuntimeError(f"blocked force for theta={theta:g} deg failed: {result.summary()}")
    weight = (np.zeros(3) if body_force_n_m3 is None
              else np.asarray(body_force_n_m3, dtype=float) * mesh_data(spa).volume_m3())
    mesh_settings = getattr(spa, "settings", None)
    meta = {
        "design": asdict(design) if design is not None else None,
        "material": material.to_dict(),
        "mesh": mesh_settings.to_dict() if mesh_settings is not None else None,
        "mesh_meta": {k: v for k, v in getattr(spa, "meta", {}).items() if k != "cache_hit"},
        "solver": settings.to_dict(),
        "hold": hold,
        "hold_at_mm": float(hold_at_mm),
        "body_force_n_m3": None if body_force_n_m3 is None else list(map(float,
                                                                         body_force_n_m3)),
        "stats": {"n_dofs": result.n_dofs, "newton_iterations": result.newton_iterations,
                  "wall_time_s": result.wall_time_s, "timings": result.timings},
    }
    out = BlockedForce(theta, p / 1e6, -result.reactions_n["tip"], result.reactions_n["clamp"],
                       result.pressure_resultant_n, weight, meta)
    log.info("blocked force theta=%g: %.4g N at %.4g MPa, equilibrium error %.2e N", theta,
             out.magnitude_n[-1], out.p_max_mpa, out.equilibrium_error_n.max())
    return out


def blocked_key(design, material: MooneyRivlin, mesh, solver: SolverSettings,
                pressures_mpa: NDArray, hold: str = FULL_HOLD, hold_at_mm: float = 0.0,
                body_force_n_m3: ArrayLike | None = None) -> str:
    """Content hash of everything a blocked-force curve depends on (as `fea.curve.curve_key`
    for the response curves, plus the holding and the body force)."""
    body = "none" if body_force_n_m3 is None else ",".join(
        repr(float(v)) for v in np.asarray(body_force_n_m3, dtype=float))
    text = ":".join(["blocked", BLOCKED_FORMAT_VERSION, hold, repr(float(hold_at_mm)), body,
                     curve_key(design, material, mesh, solver, pressures_mpa)])
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def blocked_curve(design, material: MooneyRivlin | None = None, p_max_mpa: float = 0.6,
                  mesh=None, solver: SolverSettings | None = None,
                  cache_dir: str | Path | None = None, step_mpa: float = CURVE_STEP_MPA,
                  hold: str = FULL_HOLD, hold_at_mm: float = 0.0,
                  body_force_n_m3: ArrayLike | None = None) -> BlockedForce:
    """The blocked-force curve of ``design`` along 0 -> ``p_max_mpa`` (or the cached one).

    Cached as ``<cache_dir>/blocked-<key>.parquet`` (key: `blocked_key`), meshes under
    ``<cache_dir>/meshes``, like `fea.curve.response_curve`. None: no caching.
    """
    from fea.presets import TPU_95A
    from geometry import MeshSettings, mesh_design

    material = material or TPU_95A
    mesh = mesh or MeshSettings()
    solver = solver or SolverSettings()
    pressures = curve_pressures_mpa(p_max_mpa, step_mpa)
    key = blocked_key(design, material, mesh, solver, pressures, hold, hold_at_mm,
                      body_force_n_m3)
    path = None if cache_dir is None else Path(cache_dir) / f"blocked-{key}.parquet"
    if path is not None and path.exists():
        log.debug("blocked-force cache hit %s", path)
        return BlockedForce.load(path)
    spa = mesh_design(design, mesh, cache_dir=None if cache_dir is None
                      else Path(cache_dir) / "meshes")
    curve = blocked_force(spa, material, pressures * 1e6, solver, hold=hold,
                          hold_at_mm=hold_at_mm, body_force_n_m3=body_force_n_m3)
    curve.meta["key"] = key
    if path is not None:
        curve.save(path)
    return curve
