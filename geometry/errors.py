"""Errors of :mod:`geometry`: bad designs and meshes too large to make.

Every class is a ``ValueError`` (the CLI turns them into one line and exit 2). There is no
base shared with the other packages: ``geometry`` and ``esn`` are both roots of the
dependency graph (geometry <- fea <- twin <- studies, esn <- twin), so one common class would
need a package below both, and the top level is fixed. ``ValueError`` is the common base.
"""

from __future__ import annotations

__all__ = ["DesignError", "GeometryError", "MeshTooLargeError"]


class GeometryError(ValueError):
    """Root of the geometry errors."""


class DesignError(GeometryError):
    """An :class:`geometry.SPADesign` parameter is out of range or infeasible."""


class MeshTooLargeError(GeometryError):
    """The estimated element count of a mesh exceeds the allowed limit."""
