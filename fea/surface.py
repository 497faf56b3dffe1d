"""The tip response surface tip(theta, p): FEA response curves interpolated across angles.

A curve is anything with ``theta_deg`` and ``tip_at(pressure_mpa) -> (k, 3)`` tip positions in
mm (the :class:`fea.ResponseCurve` contract). :class:`AngleInterpolatedCurves` turns the curves
at a few angles into a response at ANY angle in their span: at each queried pressure the tip
positions of the known angles are interpolated in theta with a monotone cubic (PCHIP). At a
known angle it returns that curve exactly; with mirror-symmetric angles and curves it stays
mirror-symmetric.

It lives in ``fea`` (the lowest layer that owns response curves) so that the studies (bench,
plots) and the twin (the hybrid's FEA prior, :mod:`twin.hybrid`) share one surface.
:mod:`twin.table`'s response table is still its own interpolant (angle first at the pressure
nodes, with a scalar fast path); its values differ from this one's in the last digits.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import PchipInterpolator

__all__ = ["CurveLike", "AngleInterpolatedCurves"]


@runtime_checkable
class CurveLike(Protocol):
    """The part of :class:`fea.ResponseCurve` the studies use."""

    theta_deg: float

    def tip_at(self, pressure_mpa: ArrayLike) -> NDArray:
        """Tip positions (k, 3) in mm at pressures (k,) in MPa."""
        ...


class AngleInterpolatedCurves:
    """Tip positions at any angle between the known ones.

    Parameters
    ----------
    curves
        Curves keyed by their angle in degrees (at least one).

    Examples
    --------
    >>> class Line:
    ...     def __init__(self, theta_deg): self.theta_deg = theta_deg
    ...     def tip_at(self, p): return np.outer(p, [1.0, self.theta_deg, 0.0])
    >>> interp = AngleInterpolatedCurves({30.0: Line(30.0), 90.0: Line(90.0)})
    >>> interp.tip_at(60.0, [1.0]).round(6).tolist()
    [[1.0, 60.0, 0.0]]
    """

    def __init__(self, curves: Mapping[float, CurveLike]) -> None:
        if not curves:
            raise ValueError("curves must hold at least one angle, got none")
        self._curves = {float(t): c for t, c in sorted(curves.items())}
        self.thetas = np.array(list(self._curves))

    @property
    def curves(self) -> dict[float, CurveLike]:
        """The known curves keyed by angle, degrees (increasing; a new dict)."""
        return dict(self._curves)

    def __contains__(self, theta_deg: float) -> bool:
        return float(theta_deg) in self._curves

    def tip_at(self, theta_deg: float, pressure_mpa: ArrayLike) -> NDArray:
        """Tip positions (k, 3) in mm at angle ``theta_deg`` and pressures (k,) in MPa."""
        theta = float(theta_deg)
        p = np.atleast_1d(np.asarray(pressure_mpa, dtype=float))
        if theta in self._curves:
            return np.asarray(self._curves[theta].tip_at(p), dtype=float)
        lo, hi = self.thetas[0], self.thetas[-1]
        if not lo <= theta <= hi:
            raise ValueError(
                f"theta_deg must be within the known angles [{lo}, {hi}], got {theta!r}"
            )
        stack = np.stack([np.asarray(c.tip_at(p), dtype=float) for c in self._curves.values()])
        return PchipInterpolator(self.thetas, stack, axis=0)(theta)
