"""Errors of :mod:`twin` caused by its inputs. Every class is a ``ValueError``; see
:mod:`geometry.errors` for why the packages share no base class other than ``ValueError``.
"""

from __future__ import annotations

__all__ = ["ModelKindError", "TableFileError", "TwinError"]


class TwinError(ValueError):
    """Root of the twin input errors."""


class TableFileError(TwinError):
    """A response-table file that is unreadable, of another kind, or inconsistent; the
    message names the file and the field."""


class ModelKindError(TwinError):
    """A model that cannot drive the twin (no online ``step``, or inputs/outputs of the
    wrong width)."""
