"""The response-table simulator: FEA tip response curves interpolated in pressure and angle.

The table holds tip positions ``tip_mm[j, i]`` at angles ``theta_deg[j]`` and pressures
``pressures_mpa[i]``. A query at (p, theta) first interpolates the node values across angles
(PCHIP per pressure node and axis: C1, and monotone between angles where the data is monotone,
so nothing overshoots), then interpolates that curve in pressure (PCHIP again, like
:meth:`fea.ResponseCurve.tip_at`). At a simulated angle the result is therefore exactly that
curve's interpolant. Angles whose mirror image (180 deg - theta: x and z equal, y opposite) is
missing are filled in from it, so a sweep over 35..90 deg covers 35..145 deg.

The coefficients of the curve at a given angle are computed once and cached, so a scalar query
(:meth:`ResponseTableSimulator.tip_scalar`) is one bisection and one Horner step.
"""

from __future__ import annotations

import json
import logging
import os
import tempfile
import zipfile
from bisect import bisect_right
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Self

import numpy as np

from twin.errors import TableFileError
from twin.pchip import evaluate_piecewise, hermite_coefficients, pchip_slopes
from twin.simulator import SimulatorReading

__all__ = ["ResponseTableSimulator"]

log = logging.getLogger(__name__)

_MIRROR_DEG = 180.0
_NODE_TOL = 1e-9  # nodes closer than this (MPa or deg) are one node
_CACHE_SIZE = 64
_ARRAYS = ("theta_deg", "pressures_mpa", "tip_mm", "meta")

# One pressure interval at a fixed angle: power-basis coefficients (c0, c1, c2, c3) per axis.
_Cubics = tuple[tuple[float, float, float, float], ...]


def _mirror(theta_deg: np.ndarray, tip_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Add the mirror image of every angle whose mirror is not in the table."""
    mirrored = _MIRROR_DEG - theta_deg
    missing = np.array(
        [np.min(np.abs(theta_deg - t)) > _NODE_TOL for t in mirrored], dtype=bool
    )
    if not missing.any():
        return theta_deg, tip_mm
    extra = tip_mm[missing].copy()
    extra[..., 1] *= -1.0
    return np.concatenate([theta_deg, mirrored[missing]]), np.concatenate([tip_mm, extra])


class ResponseTableSimulator:
    """FEA response curves at several angles, interpolated in pressure and angle.

    Parameters
    ----------
    theta_deg : array_like, shape (m,)
        Distinct simulated angles in degrees (any order).
    pressures_mpa : array_like, shape (n,)
        Strictly increasing pressure nodes in MPa, n >= 2.
    tip_mm : array_like, shape (m, n, 3)
        Tip positions (x, y, z) in mm at each angle and pressure node.
    mirror : bool
        Fill in missing mirror angles (180 - theta) from the symmetry; at least two angles must
        result.
    meta : dict, optional
        Provenance (material, mesh, solver) kept with the table and saved with it.
    """

    def __init__(
        self,
        theta_deg: Sequence[float] | np.ndarray,
        pressures_mpa: Sequence[float] | np.ndarray,
        tip_mm: np.ndarray,
        *,
        mirror: bool = True,
        meta: dict[str, Any] | None = None,
    ) -> None:
        theta = np.asarray(theta_deg, dtype=float).ravel()
        p = np.asarray(pressures_mpa, dtype=float).ravel()
        tip = np.asarray(tip_mm, dtype=float)
        if tip.shape != (theta.size, p.size, 3):
            raise ValueError(
                f"tip_mm must have shape (n_theta, n_pressure, 3) = ({theta.size}, {p.size}, 3), "
                f"got {tip.shape}"
            )
        if p.size < 2 or np.any(np.diff(p) <= 0.0):
            raise ValueError(
                f"pressures_mpa must hold at least 2 strictly increasing values, got {p.tolist()}"
            )
        if not np.all(np.isfinite(tip)) or not np.all(np.isfinite(theta)):
            raise ValueError("theta_deg and tip_mm must be finite (no NaN/inf)")
        if mirror:
            theta, tip = _mirror(theta, tip)
        order = np.argsort(theta)
        theta, tip = theta[order], tip[order]
        if theta.size < 2 or np.any(np.diff(theta) <= _NODE_TOL):
            raise ValueError(
                f"theta_deg must hold at least 2 distinct angles (after mirroring), "
                f"got {theta.tolist()}"
            )
        self.theta_deg = theta
        self.pressures_mpa = p
        self.tip_table_mm = tip
        self.mirror = mirror
        self.meta = dict(meta or {})
        self._theta_coeffs = hermite_coefficients(theta, tip, pchip_slopes(theta, tip))
        self._cache: dict[float, tuple[list[float], list[_Cubics]]] = {}
        self._p_lo, self._p_hi = float(p[0]), float(p[-1])

    @classmethod
    def from_curves(cls, curves: Sequence[Any], *, mirror: bool = True) -> Self:
        """Build the table from :class:`fea.ResponseCurve` objects (one per angle).

        The pressure nodes are the union of all curves' nodes up to the smallest maximum
        pressure; each curve is resampled there with its own ``tip_at``, so every curve's own
        node values are kept exactly.
        """
        if len(curves) == 0:
            raise ValueError("curves must hold at least one ResponseCurve, got none")
        p_max = min(float(np.max(c.pressures_mpa)) for c in curves)
        nodes = np.unique(np.concatenate([np.asarray(c.pressures_mpa, float) for c in curves]))
        nodes = nodes[nodes <= p_max + _NODE_TOL]
        nodes = nodes[np.concatenate([[True], np.diff(nodes) > _NODE_TOL])]
        tip = np.stack([np.asarray(c.tip_at(nodes), float) for c in curves])
        theta = np.array([float(c.theta_deg) for c in curves])
        meta = {"curves": [getattr(c, "meta", {}) for c in curves]}
        log.debug("response table from %d curves, %d pressure nodes", len(curves), nodes.size)
        return cls(theta, nodes, tip, mirror=mirror, meta=meta)

    @property
    def theta_range_deg(self) -> tuple[float, float]:
        """Smallest and largest angle covered, degrees."""
        return float(self.theta_deg[0]), float(self.theta_deg[-1])

    @property
    def pressure_range_mpa(self) -> tuple[float, float]:
        """Smallest and largest pressure covered, MPa."""
        return self._p_lo, self._p_hi

    def _check_theta(self, theta: np.ndarray) -> None:
        lo, hi = self.theta_range_deg
        if np.any((theta < lo - _NODE_TOL) | (theta > hi + _NODE_TOL)) or np.any(np.isnan(theta)):
            raise ValueError(f"theta_deg must be in [{lo:g}, {hi:g}] deg, got {theta.tolist()}")

    def _check_pressure(self, p: np.ndarray) -> None:
        bad = ~((p >= self._p_lo - _NODE_TOL) & (p <= self._p_hi + _NODE_TOL))
        if np.any(bad):
            raise ValueError(
                f"pressure_mpa must be in [{self._p_lo:g}, {self._p_hi:g}] MPa, got "
                f"{p[bad][:5].tolist()}"
            )

    def curve_at(self, theta_deg: float) -> np.ndarray:
        """Tip positions at the pressure nodes for one angle, shape (n, 3), mm."""
        theta = np.array([float(theta_deg)])
        self._check_theta(theta)
        return evaluate_piecewise(self.theta_deg, self._theta_coeffs, theta)[0]

    def tip_mm(
        self, pressure_mpa: float | np.ndarray, theta_deg: float | np.ndarray
    ) -> np.ndarray:
        """Tip positions for many (pressure, angle) pairs (broadcast together).

        Parameters
        ----------
        pressure_mpa, theta_deg : float or array_like, shape (k,)
            Pressures in MPa and angles in degrees inside the table's ranges.

        Returns
        -------
        ndarray, shape (k, 3)
            Tip positions (x, y, z) in mm.
        """
        p, theta = np.broadcast_arrays(
            np.atleast_1d(np.asarray(pressure_mpa, float)),
            np.atleast_1d(np.asarray(theta_deg, float)),
        )
        p, theta = p.ravel(), theta.ravel()
        self._check_theta(theta)
        self._check_pressure(p)
        nodes = evaluate_piecewise(self.theta_deg, self._theta_coeffs, theta)  # (k, n, 3)
        by_node = np.moveaxis(nodes, 0, 1)  # (n, k, 3)
        coeffs = hermite_coefficients(
            self.pressures_mpa, by_node, pchip_slopes(self.pressures_mpa, by_node)
        )  # (n - 1, 4, k, 3)
        return evaluate_piecewise(
            self.pressures_mpa, np.moveaxis(coeffs, 2, 0), p, per_query=True
        )

    def _fixed_theta(self, theta_deg: float) -> tuple[list[float], list[_Cubics]]:
        """Cached pressure interpolant at one angle: nodes and per-interval coefficients.

        Plain Python floats: for a 3-vector, float arithmetic is several times faster than
        numpy's per-call overhead.
        """
        entry = self._cache.get(theta_deg)
        if entry is None:
            values = self.curve_at(theta_deg)
            coeffs = hermite_coefficients(
                self.pressures_mpa, values, pchip_slopes(self.pressures_mpa, values)
            )
            if len(self._cache) >= _CACHE_SIZE:
                self._cache.clear()
            per_axis = np.transpose(coeffs, (0, 2, 1))  # (n - 1, 3, 4)
            entry = (self.pressures_mpa.tolist(), [tuple(map(tuple, c)) for c in per_axis.tolist()])
            self._cache[theta_deg] = entry
        return entry

    def tip_scalar(self, pressure_mpa: float, theta_deg: float) -> np.ndarray:
        """Tip position for one (pressure, angle), shape (3,), mm: the fast path.

        Equal to :meth:`tip_mm` to round-off; costs a bisection and a Horner step once the
        angle's curve is cached.
        """
        nodes, coeffs = self._fixed_theta(theta_deg)
        if not self._p_lo - _NODE_TOL <= pressure_mpa <= self._p_hi + _NODE_TOL:
            raise ValueError(
                f"pressure_mpa must be in [{self._p_lo:g}, {self._p_hi:g}] MPa, "
                f"got {pressure_mpa!r}"
            )
        i = min(max(bisect_right(nodes, pressure_mpa) - 1, 0), len(nodes) - 2)
        t = pressure_mpa - nodes[i]
        (x0, x1, x2, x3), (y0, y1, y2, y3), (z0, z1, z2, z3) = coeffs[i]
        return np.array(
            (
                x0 + t * (x1 + t * (x2 + t * x3)),
                y0 + t * (y1 + t * (y2 + t * y3)),
                z0 + t * (z1 + t * (z2 + t * z3)),
            )
        )

    def request(self, step: int, pressure_mpa: float, theta_deg: float) -> SimulatorReading:
        """Answer the command of ``step`` at once (lag 0); see :class:`twin.Simulator`."""
        return SimulatorReading(self.tip_scalar(pressure_mpa, theta_deg), step, 0, 0.0)

    def reset(self) -> None:
        """Nothing to forget: the table has no state between steps."""

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the table to ``path`` (.npz with a JSON ``meta`` entry), atomically."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez(
                    fh,
                    theta_deg=self.theta_deg,
                    pressures_mpa=self.pressures_mpa,
                    tip_mm=self.tip_table_mm,
                    meta=np.array(json.dumps(self.meta, default=str)),
                )
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Self:
        """Read a table written by :meth:`save` (mirrored angles are already in it).

        Raises
        ------
        FileNotFoundError
            No such file.
        TableFileError
            A ``ValueError`` naming the file and the array: not a readable .npz (truncated),
            a saved model instead of a table, a missing array, or arrays that are not a table
            (dtypes, shapes, NaN, pressures not increasing).
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no response table at {path}")
        rebuild = f"rebuild it with `spatwin twin --make-table --table {path}`"
        with open(path, "rb") as fh:
            if fh.read(4) != b"PK\x03\x04":
                raise TableFileError(f"{path}: not an .npz response table (not a zip archive: "
                                     f"a dataset, another format, or a truncated file?); {rebuild}")
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files}
        except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
            raise TableFileError(f"{path}: not a readable .npz response table (truncated or "
                                 f"corrupt: {exc}); {rebuild}") from None
        if "__meta__" in arrays:
            raise TableFileError(f"{path}: a saved model, not a response table (give it as "
                                 f"--model); {rebuild}")
        for key in _ARRAYS:
            if key not in arrays:
                raise TableFileError(f"{path}: array {key!r} missing, not a response table; "
                                     f"{rebuild}")
            kind = "U" if key == "meta" else "f"
            if arrays[key].dtype.kind != kind:
                raise TableFileError(f"{path}: array {key!r} has dtype {arrays[key].dtype}, "
                                     f"not a response table; {rebuild}")
        try:
            meta = json.loads(str(arrays["meta"]))
        except json.JSONDecodeError as exc:
            raise TableFileError(f"{path}: array 'meta' is not JSON ({exc}); {rebuild}"
                                 ) from None
        try:
            return cls(arrays["theta_deg"], arrays["pressures_mpa"], arrays["tip_mm"],
                       mirror=False, meta=meta if isinstance(meta, dict) else {})
        except ValueError as exc:
            raise TableFileError(f"{path}: {exc}; {rebuild}") from None
