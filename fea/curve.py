"""Tip response curves of an SPA design, cached; trajectories for any pressure sequence.

The material is hyperelastic and the analysis quasi-static, so the tip position depends on the
current pressure only: one solve along 0 -> p_max gives ``tip(p)``, and a trajectory for any
pressure sequence is read off it by monotone (PCHIP) interpolation.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from dataclasses import asdict, dataclass, field
from importlib.metadata import version
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import PchipInterpolator

from fea.material import MooneyRivlin
from fea.settings import SolverSettings

__all__ = [
    "ANGLE_COLUMNS",
    "CURVE_FORMAT_VERSION",
    "ResponseCurve",
    "curve_from_result",
    "curve_key",
    "curve_pressures_mpa",
    "pchip_in_range",
    "response_curve",
    "simulate",
]

log = logging.getLogger(__name__)

#: Bumped whenever the solver changes what a cached curve would hold (2: convergence judged
#: against the whole pressure load). Not bumped for the optional angle columns: a cached or
#: shipped curve without them stays valid (and keeps the shipped curves' keys).
CURVE_FORMAT_VERSION = "2"
#: Default spacing of a response curve's recorded levels, MPa.
CURVE_STEP_MPA = 0.05
_META_KEY = b"spa_twin.response_curve"
_COLUMNS = ("pressure_mpa", "x_mm", "y_mm", "z_mm", "cavity_volume_mm3")
#: Optional columns: the tip face's orientation (`fea.tip_orientation`), deg.
ANGLE_COLUMNS = ("bend_deg", "twist_deg")


def pchip_in_range(pressures_mpa: NDArray, values: NDArray, pressure_mpa: ArrayLike) -> NDArray:
    """Monotone (PCHIP) interpolation of ``values`` (n, ...) given at ``pressures_mpa`` (n,),
    increasing from 0, at ``pressure_mpa`` (k,) -> (k, ...).

    Raises
    ------
    ValueError
        If a pressure is outside ``[0, pressures_mpa[-1]]`` (no extrapolation).
    """
    top = float(pressures_mpa[-1])
    p = np.atleast_1d(np.asarray(pressure_mpa, dtype=float))
    if not np.all(np.isfinite(p)) or p.min() < 0.0 or p.max() > top * (1 + 1e-12):
        raise ValueError(f"pressure_mpa must be in [0, {top}] MPa, got range "
                         f"[{np.nanmin(p)!r}, {np.nanmax(p)!r}]")
    return PchipInterpolator(pressures_mpa, values, axis=0)(p)


@dataclass(frozen=True)
class ResponseCurve:
    """Tip positions of one design along a pressure ramp from 0.

    Attributes
    ----------
    theta_deg : float
    pressures_mpa : ndarray, shape (n,)
        Strictly increasing, starting at 0.
    tip_mm : ndarray, shape (n, 3)
        Tip POSITIONS (mm) in the design frame.
    cavity_volume_mm3 : ndarray, shape (n,)
    meta : dict
        Design, material, mesh and solver settings, solver statistics, versions.
    bend_deg, twist_deg : ndarray, shape (n,), or None
        Bending angle and twist of the tip face (`fea.tip_orientation`); None when not
        recorded (curves written before they existed).
    """

    theta_deg: float
    pressures_mpa: NDArray
    tip_mm: NDArray
    cavity_volume_mm3: NDArray
    meta: dict[str, Any] = field(default_factory=dict, compare=False)
    bend_deg: NDArray | None = None
    twist_deg: NDArray | None = None

    def __post_init__(self) -> None:
        p = np.asarray(self.pressures_mpa, dtype=float)
        if p.ndim != 1 or len(p) < 2 or p[0] != 0.0 or np.any(np.diff(p) <= 0):
            raise ValueError(f"pressures_mpa must start at 0 and increase strictly, got {p!r}")
        tip = np.asarray(self.tip_mm, dtype=float)
        if tip.shape != (len(p), 3):
            raise ValueError(f"tip_mm must have shape ({len(p)}, 3), got {tip.shape}")
        object.__setattr__(self, "pressures_mpa", p)
        object.__setattr__(self, "tip_mm", tip)
        object.__setattr__(self, "cavity_volume_mm3",
                           np.asarray(self.cavity_volume_mm3, dtype=float))
        for name in ANGLE_COLUMNS:
            value = getattr(self, name)
            if value is not None:
                value = np.asarray(value, dtype=float)
                if value.shape != p.shape:
                    raise ValueError(f"{name} must have shape {p.shape}, got {value.shape}")
                object.__setattr__(self, name, value)

    @property
    def p_max_mpa(self) -> float:
        """Highest pressure of the curve (MPa)."""
        return float(self.pressures_mpa[-1])

    def tip_at(self, pressure_mpa: ArrayLike) -> NDArray:
        """Tip positions (k, 3) mm at pressures (k,) MPa, by monotone PCHIP per axis.

        Raises
        ------
        ValueError
            If a pressure is outside ``[0, p_max_mpa]`` (no extrapolation).
        """
        return pchip_in_range(self.pressures_mpa, self.tip_mm, pressure_mpa)

    def cavity_volume_at(self, pressure_mpa: ArrayLike) -> NDArray:
        """Cavity volume (k,) mm^3 at pressures (k,) MPa (PCHIP)."""
        return pchip_in_range(self.pressures_mpa, self.cavity_volume_mm3, pressure_mpa)

    def _columns(self) -> dict[str, NDArray]:
        cols = dict(zip(_COLUMNS, [self.pressures_mpa, *self.tip_mm.T, self.cavity_volume_mm3],
                        strict=True))
        cols.update({c: getattr(self, c) for c in ANGLE_COLUMNS if getattr(self, c) is not None})
        return cols

    def angles_at(self, pressure_mpa: ArrayLike) -> NDArray | None:
        """``bend_deg``, ``twist_deg`` (k, 2) at pressures (k,) MPa (PCHIP); None if the curve
        does not record them."""
        if self.bend_deg is None or self.twist_deg is None:
            return None
        angles = np.stack([self.bend_deg, self.twist_deg], axis=1)
        return pchip_in_range(self.pressures_mpa, angles, pressure_mpa)

    def to_frame(self):
        """pandas DataFrame with columns pressure_mpa, x_mm, y_mm, z_mm, cavity_volume_mm3 (and
        bend_deg, twist_deg when recorded)."""
        import pandas as pd

        return pd.DataFrame(self._columns())

    def save(self, path: str | Path) -> Path:
        """Write Parquet (columns as `to_frame`, metadata as JSON), atomically."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        table = pa.table({c: np.asarray(v, dtype=float) for c, v in self._columns().items()})
        meta = {"theta_deg": self.theta_deg, "meta": self.meta}
        table = table.replace_schema_metadata({_META_KEY: json.dumps(meta, default=str)})
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        pq.write_table(table, tmp)
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> ResponseCurve:
        """Read a curve written by `save` (files without the angle columns too)."""
        table = pq.read_table(path)
        raw = (table.schema.metadata or {}).get(_META_KEY)
        if raw is None:
            raise ValueError(f"{path}: not a response curve (no {_META_KEY.decode()} metadata)")
        meta = json.loads(raw)
        cols = {c: table.column(c).to_numpy() for c in (*_COLUMNS, *ANGLE_COLUMNS)
                if c in table.column_names}
        tip = np.stack([cols["x_mm"], cols["y_mm"], cols["z_mm"]], axis=1)
        return cls(float(meta["theta_deg"]), cols["pressure_mpa"], tip,
                   cols["cavity_volume_mm3"], meta["meta"], cols.get("bend_deg"),
                   cols.get("twist_deg"))


def _versions() -> dict[str, str]:
    return {name: version(name) for name in ("sfepy", "numpy", "scipy", "gmsh", "meshio")}


def curve_key(design, material: MooneyRivlin, mesh, solver: SolverSettings,
              pressures_mpa: NDArray) -> str:
    """Content hash of everything a response curve depends on."""
    text = ":".join([design.content_hash(), material.content_hash(), mesh.content_hash(),
                     solver.content_hash(), ",".join(repr(float(p)) for p in pressures_mpa),
                     CURVE_FORMAT_VERSION, version("sfepy")])
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def curve_pressures_mpa(p_max_mpa: float, step_mpa: float) -> NDArray:
    """Pressure levels 0, step, 2 step, ..., p_max (the last one exactly p_max)."""
    if not p_max_mpa > 0 or not step_mpa > 0:
        raise ValueError(f"p_max_mpa and step_mpa must be > 0, got {p_max_mpa!r}, {step_mpa!r}")
    n = max(1, int(np.ceil(p_max_mpa / step_mpa - 1e-9)))
    return np.linspace(0.0, p_max_mpa, n + 1)


def curve_from_result(design, result, material: MooneyRivlin, mesh, solver: SolverSettings,
                      mesh_meta: dict | None = None, key: str = "") -> ResponseCurve:
    """The `ResponseCurve` of a converged `fea.solve` ramp (rest state prepended)."""
    if not result.converged:
        raise RuntimeError(f"response curve for theta={design.theta_deg} deg failed: "
                           f"{result.summary()}")
    tip = np.vstack([result.reference_tip_m, result.tip_m]) * 1e3
    vol = np.concatenate([[result.reference_cavity_volume_m3], result.cavity_volume_m3]) * 1e9
    meta = {
        "key": key,
        "design": asdict(design),
        "material": material.to_dict(),
        "mesh": mesh.to_dict(),
        "mesh_meta": {k: v for k, v in (mesh_meta or {}).items() if k != "cache_hit"},
        "solver": solver.to_dict(),
        "stats": {"n_dofs": result.n_dofs, "newton_iterations": result.newton_iterations,
                  "wall_time_s": result.wall_time_s, "timings": result.timings,
                  "levels": [asdict(s) for s in result.status]},
        "versions": _versions(),
    }
    pressures = np.concatenate([[0.0], result.pressures_pa / 1e6])
    angles = result.tip_angles_deg(rest=True)
    return ResponseCurve(float(design.theta_deg), pressures, tip, vol, meta, *angles.T)


def response_curve(design, material: MooneyRivlin | None = None, p_max_mpa: float = 0.6,
                   mesh=None, solver: SolverSettings | None = None,
                   cache_dir: str | Path | None = None,
                   step_mpa: float = CURVE_STEP_MPA) -> ResponseCurve:
    """Solve the design along 0 -> ``p_max_mpa`` (or load the cached curve).

    The clamped face is fixed (``{"clamp": "xyz"}``) and the pressure acts on ``cavity``.

    Parameters
    ----------
    design : geometry.SPADesign or geometry.cad_import.CADBody
        The parametric design, or a body read from a CAD file (meshed by
        `geometry.cad_import.import_cad`, keyed by the file's content hash).
    material : MooneyRivlin, optional
        Default `fea.presets.TPU_95A`.
    p_max_mpa : float
    mesh : geometry.MeshSettings, optional
    solver : SolverSettings, optional
    cache_dir : path, optional
        Curves are stored as ``<cache_dir>/<key>.parquet`` (key: `curve_key`), meshes under
        ``<cache_dir>/meshes``. None: no caching.
    step_mpa : float
        Spacing of the recorded levels (the solver may take smaller increments).

    Returns
    -------
    ResponseCurve

    Raises
    ------
    RuntimeError
        If the solver cannot reach ``p_max_mpa``; the message gives the pressure reached and
        the cause (failed curves are not cached).
    """
    from fea.presets import TPU_95A
    from fea.solver import solve
    from geometry import MeshSettings, mesh_design
    from geometry.cad_import import CADBody, import_cad

    material = material or TPU_95A
    mesh = mesh or MeshSettings()
    solver = solver or SolverSettings()
    pressures = curve_pressures_mpa(p_max_mpa, step_mpa)
    key = curve_key(design, material, mesh, solver, pressures)
    path = None if cache_dir is None else Path(cache_dir) / f"{key}.parquet"
    if path is not None and path.exists():
        log.debug("response curve cache hit %s", path)
        return ResponseCurve.load(path)
    mesh_cache = None if cache_dir is None else Path(cache_dir) / "meshes"
    if isinstance(design, CADBody):
        spa = import_cad(design, mesh, cache_dir=mesh_cache)
    else:
        spa = mesh_design(design, mesh, cache_dir=mesh_cache)
    result = solve(spa, material, pressures[1:] * 1e6, pressure_on="cavity",
                   fixed={"clamp": "xyz"}, settings=solver)
    curve = curve_from_result(design, result, material, mesh, solver, spa.meta, key)
    if path is not None:
        curve.save(path)
    return curve


def simulate(design, material: MooneyRivlin | None = None,
             pressures_mpa: ArrayLike = (), mesh=None, solver: SolverSettings | None = None,
             cache_dir: str | Path | None = None, p_max_mpa: float | None = None) -> NDArray:
    """Tip positions (k, 3) mm of ``design`` for a pressure sequence (k,) MPa.

    Uses (and caches) the response curve up to ``p_max_mpa`` (default: the sequence's maximum
    rounded up to 0.1 MPa, at least 0.6 MPa so one cached curve serves the usual range).
    """
    p = np.atleast_1d(np.asarray(pressures_mpa, dtype=float))
    if p.size == 0:
        raise ValueError("pressures_mpa must not be empty")
    top = p_max_mpa if p_max_mpa is not None else max(0.6, np.ceil(p.max() * 10 - 1e-9) / 10)
    curve = response_curve(design, material, top, mesh, solver, cache_dir)
    return curve.tip_at(p)
