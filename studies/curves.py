"""Tip response curves seen by the studies, and their interpolation across angles.

The surface itself, :class:`AngleInterpolatedCurves` (and the :class:`CurveLike` contract),
lives in :mod:`fea.surface`; this module keeps the studies' names for it and builds one from
a mapping or a ``theta -> curve`` callable.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping

from fea.surface import AngleInterpolatedCurves, CurveLike

__all__ = ["CurveLike", "AngleInterpolatedCurves", "curves_for"]


def curves_for(
    thetas: Iterable[float], provider: Mapping[float, CurveLike] | Callable[[float], CurveLike]
) -> AngleInterpolatedCurves:
    """An :class:`AngleInterpolatedCurves` from a mapping of curves or a ``theta -> curve``
    callable (called once per angle in ``thetas``)."""
    if isinstance(provider, Mapping):
        return AngleInterpolatedCurves(provider)
    return AngleInterpolatedCurves({float(t): provider(float(t)) for t in thetas})
