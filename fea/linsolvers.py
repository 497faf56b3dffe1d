"""Sparse direct solvers for the (non-symmetric) Newton systems.

The follower-pressure tangent is not symmetric and the u-p block system is indefinite, so only
general LU solvers apply: MKL PARDISO (through pypardiso's ctypes binding, matrix type 11) and
scipy's SuperLU. PARDISO keeps its fill-reducing ordering (symbolic phase) across factorisations
of matrices with the same sparsity pattern, which every Newton iteration has.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.linalg import splu

__all__ = ["PardisoSolver", "SuperLUSolver", "make_linear_solver"]


class PardisoSolver:
    """MKL PARDISO LU for real non-symmetric CSR matrices.

    Parameters
    ----------
    reuse_ordering : bool
        Redo only the numerical factorisation (phase 22) when the sparsity pattern is unchanged.
    """

    name = "pardiso"

    def __init__(self, reuse_ordering: bool = True) -> None:
        from pypardiso import PyPardisoSolver

        self._ps = PyPardisoSolver(mtype=11)
        self._reuse = reuse_ordering
        self._pattern: tuple[NDArray, NDArray] | None = None
        self._a: sp.csr_matrix | None = None

    def factorize(self, a: sp.spmatrix) -> None:
        """LU-factorise ``a`` (n, n)."""
        a = sp.csr_matrix(a)
        a.sort_indices()
        same = (self._reuse and self._pattern is not None
                and np.array_equal(self._pattern[0], a.indptr)
                and np.array_equal(self._pattern[1], a.indices))
        self._ps._check_A(a)
        self._ps.set_phase(22 if same else 12)
        self._ps._call_pardiso(a, np.zeros((a.shape[0], 1)))
        self._pattern = (a.indptr.copy(), a.indices.copy())
        self._a = a

    def solve(self, b: NDArray) -> NDArray:
        """Solve with the last factorised matrix; ``b`` (n,) -> (n,)."""
        if self._a is None:
            raise ValueError("PardisoSolver.solve called before factorize")
        self._ps.set_phase(33)
        x = self._ps._call_pardiso(self._a, np.asfortranarray(b, dtype=float))
        return np.asarray(x).ravel()

    def release(self) -> None:
        """Free PARDISO's internal memory."""
        if self._a is not None:
            self._ps.free_memory(everything=True)
        self._a = None
        self._pattern = None


class SuperLUSolver:
    """scipy SuperLU (COLAMD ordering)."""

    name = "superlu"

    def __init__(self) -> None:
        self._lu = None

    def factorize(self, a: sp.spmatrix) -> None:
        """LU-factorise ``a`` (n, n)."""
        self._lu = splu(sp.csc_matrix(a))

    def solve(self, b: NDArray) -> NDArray:
        """Solve with the last factorised matrix; ``b`` (n,) -> (n,)."""
        if self._lu is None:
            raise ValueError("SuperLUSolver.solve called before factorize")
        return self._lu.solve(np.asarray(b, dtype=float))

    def release(self) -> None:
        """Drop the factors."""
        self._lu = None


def make_linear_solver(name: str, reuse_ordering: bool = True) -> PardisoSolver | SuperLUSolver:
    """Linear solver by name: ``"pardiso"`` or ``"superlu"``."""
    if name == "pardiso":
        return PardisoSolver(reuse_ordering=reuse_ordering)
    if name == "superlu":
        return SuperLUSolver()
    raise ValueError(f"linear solver must be 'pardiso' or 'superlu', got {name!r}")
