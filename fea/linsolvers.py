"""Sparse direct solvers for the Newton systems.

The follower pressure and the u-p block system make the tangent ``K`` look non-symmetric and
indefinite, but it is symmetric up to row signs: the mixed form's pressure rows are minus the
transpose of its pressure columns (``K_pu = -K_up^T``), and the displacement block (material,
geometric and the stiffness of a pressure on a surface whose edges are held) is symmetric, so
``diag(s) K`` is symmetric with ``s = -1`` on the pressure rows (`fea.problem.TLModel.row_signs`).
`PardisoSolver` then factorises that with MKL PARDISO's symmetric indefinite LDL^T (matrix type
-2) from the upper triangle, and falls back to LU (type 11) for a matrix that is not symmetric.
At θ = 35° on the default mesh (66,899 DOFs, one thread) LDL^T refactorises in 1.04 s against
2.18 s for LU, and solves in 0.06 s; LU with PARDISO's default controls solved in 0.23 s, of
which three quarters were iterative refinement that did not improve the residual (6.6e-6 vs
8.9e-6 relative), so refinement is now left to PARDISO only when it perturbed pivots.

Before the first numerical factorisation of a pattern, PARDISO's analysis tells the memory
the factors will take (``iparm(16) + iparm(17)``); more than the machine has available
(``MemAvailable``) is refused with :class:`fea.errors.MemoryBudgetError`, one line naming
both, instead of a process the kernel kills without a word half an hour in (the
large-bending preset's 950k-DOF mesh peaked at 14 GB).

scipy's SuperLU is the fallback (general LU).
"""

from __future__ import annotations

import logging

import numpy as np
import psutil
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.linalg import splu

from fea.errors import MemoryBudgetError

__all__ = ["PardisoSolver", "SuperLUSolver", "make_linear_solver"]

log = logging.getLogger(__name__)

#: PARDISO controls, 1-based as in MKL's documentation, set explicitly (iparm(1) = 1):
#: METIS ordering, no iterative refinement unless pivots were perturbed (then two steps),
#: scaling and weighted matching (needed by the saddle-point u-p systems).
_IPARM = {1: 1, 2: 2, 8: 0, 11: 1, 13: 1}
#: Per matrix type: pivot perturbation 1e-13 for LU; 1e-8 and 1x1 pivots for LDL^T (with
#: matching, Bunch-Kaufman 2x2 pivoting measured 1.4x slower for the same residual).
_IPARM_TYPE = {11: {10: 13}, -2: {10: 8, 21: 0}}
#: Relative asymmetry above which a signed matrix is not treated as symmetric.
_SYMMETRY_TOL = 1e-10


def _available_kb() -> int | None:
    """Memory the machine has available for a new allocation, KB (psutil's ``available``:
    Linux's ``MemAvailable``); None where psutil cannot tell."""
    try:
        return psutil.virtual_memory().available // 1024
    except (OSError, RuntimeError):
        return None


def _is_symmetric(a: sp.csr_matrix, signs: NDArray) -> bool:
    """Randomised test of ``D diag(signs) a D`` for symmetry, ``D = |diag a|^-1/2``: two
    products with ``a`` itself (no signed copy), and an asymmetric part shows up with
    probability 1. The scaling balances the blocks: unscaled, the u-p coupling (m^2) is
    ~1e-12 of the stiffness (N/m) and would hide in the round-off."""
    d = np.abs(a.diagonal())
    d = 1.0 / np.sqrt(np.where(d > 0, d, 1.0))
    v, w = np.random.default_rng(0).standard_normal((2, a.shape[0]))
    sd = signs * d
    aw = sd * (a @ (d * w))
    gap = abs(v @ aw - w @ (sd * (a @ (d * v))))
    return gap <= _SYMMETRY_TOL * np.linalg.norm(v) * np.linalg.norm(aw)


class PardisoSolver:
    """MKL PARDISO: LDL^T of ``diag(row_signs) A`` when that is symmetric, else LU.

    Parameters
    ----------
    reuse_ordering : bool
        Redo only the numerical factorisation (phase 22) when the sparsity pattern is unchanged.

    Attributes
    ----------
    mtype : int or None
        PARDISO matrix type of the last factorisation (-2 symmetric indefinite, 11 LU).
    """

    name = "pardiso"

    def __init__(self, reuse_ordering: bool = True) -> None:
        self._reuse = reuse_ordering
        self._ps = None
        self._pattern: tuple[NDArray, NDArray] | None = None
        self._a: sp.csr_matrix | None = None
        self._upper: NDArray | None = None  # upper-triangle entries of the pattern (LDL^T)
        self._upper_signs: NDArray | None = None  # their rows' signs
        self._upper_indptr: NDArray | None = None
        self._signs_in: NDArray | None = None  # the row signs the pattern was set up with
        self._signs: NDArray | None = None
        self._lu_only = False
        self.mtype: int | None = None

    def _start(self, mtype: int) -> None:
        from pypardiso import PyPardisoSolver

        self.release()
        self._ps = PyPardisoSolver(mtype=mtype)
        for i, value in {**_IPARM, **_IPARM_TYPE[mtype]}.items():
            self._ps.set_iparm(i, value)
        self.mtype = mtype

    def factorize(self, a: sp.spmatrix, row_signs: NDArray | None = None) -> None:
        """Factorise ``a`` (n, n); ``row_signs`` (n,) of +-1 that should make
        ``diag(row_signs) a`` symmetric (None: try ``a`` itself)."""
        a = sp.csr_matrix(a)
        a.sort_indices()
        n = a.shape[0]
        signs = np.ones(n) if row_signs is None else np.asarray(row_signs, dtype=float)
        if not self._lu_only and not _is_symmetric(a, signs):
            log.info("tangent not symmetric up to row signs: PARDISO LU from now on")
            self._lu_only = True
        mtype = 11 if self._lu_only else -2
        same = (self._reuse and self.mtype == mtype and self._pattern is not None
                and np.array_equal(self._pattern[0], a.indptr)
                and np.array_equal(self._pattern[1], a.indices)
                and np.array_equal(self._signs_in, signs))
        if not same:
            self._start(mtype)
            self._pattern = (a.indptr.copy(), a.indices.copy())
            self._signs_in = signs.copy()
            if mtype == -2:
                rows = np.repeat(np.arange(n), np.diff(a.indptr))
                self._upper = np.flatnonzero(a.indices >= rows)
                self._upper_signs = signs[rows[self._upper]]
                self._upper_indptr = np.concatenate(
                    [[0], np.cumsum(np.bincount(rows[self._upper], minlength=n))])
        if mtype == -2:
            m = sp.csr_matrix((a.data[self._upper] * self._upper_signs, a.indices[self._upper],
                               self._upper_indptr), shape=a.shape)
            signs_used = signs
        else:
            m, signs_used = a, np.ones(n)
        self._ps._check_A(m)
        if not same:
            self._ps.set_phase(11)  # analysis: ordering, symbolic factorisation
            self._ps._call_pardiso(m, np.zeros((n, 1)))
            self._check_memory(n)
        self._ps.set_phase(22)
        self._ps._call_pardiso(m, np.zeros((n, 1)))
        self._a, self._signs = m, signs_used

    def _check_memory(self, n: int) -> None:
        """Refuse (MemoryBudgetError) factors larger than the available memory."""
        need_kb = int(self._ps.iparm[15]) + int(self._ps.iparm[16])
        available_kb = _available_kb()
        log.debug("PARDISO factors of %d unknowns: %.2f GB (available: %s GB)", n,
                  need_kb / 2**20, "?" if available_kb is None else f"{available_kb / 2**20:.1f}")
        if available_kb is not None and need_kb > available_kb:
            self._ps.free_memory(everything=True)
            self._pattern = None
            raise MemoryBudgetError(
                f"the tangent's factors need {need_kb / 2**20:.1f} GB ({n:,} unknowns, "
                f"PARDISO's estimate) and {available_kb / 2**20:.1f} GB of memory is available: "
                f"use a coarser mesh, or free memory")

    def solve(self, b: NDArray) -> NDArray:
        """Solve with the last factorised matrix; ``b`` (n,) -> (n,)."""
        if self._a is None:
            raise ValueError("PardisoSolver.solve called before factorize")
        self._ps.set_phase(33)
        rhs = np.asfortranarray(self._signs * np.asarray(b, dtype=float))
        return np.asarray(self._ps._call_pardiso(self._a, rhs)).ravel()

    def release(self) -> None:
        """Free PARDISO's internal memory."""
        if self._ps is not None and self._a is not None:
            self._ps.free_memory(everything=True)
        self._a = None
        self._pattern = None


class SuperLUSolver:
    """scipy SuperLU (COLAMD ordering)."""

    name = "superlu"

    def __init__(self) -> None:
        self._lu = None

    def factorize(self, a: sp.spmatrix, row_signs: NDArray | None = None) -> None:
        """LU-factorise ``a`` (n, n) (``row_signs`` is accepted and not needed)."""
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
