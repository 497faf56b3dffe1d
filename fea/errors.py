"""Errors of :mod:`fea` caused by its inputs (not solver failures, which are reported in
:class:`fea.SolveResult`). Every class is a ``ValueError``; see :mod:`geometry.errors` for why
the packages share no base class other than ``ValueError``.
"""

from __future__ import annotations

__all__ = ["FEAError", "FitDataError", "LoadRangeError", "MaterialError", "MemoryBudgetError"]


class FEAError(ValueError):
    """Root of the fea input errors."""


class MaterialError(FEAError):
    """Mooney-Rivlin constants that are not finite, not positive where needed, or unstable."""


class FitDataError(FEAError):
    """Uniaxial test data that cannot be read or give an implausible fit."""


class LoadRangeError(FEAError):
    """A pressure outside the range the material model is valid for."""


class MemoryBudgetError(FEAError):
    """A tangent whose factors need more memory than the machine has available (a mesh too
    fine for it): refused before the factorisation, where the kernel would kill the process."""
