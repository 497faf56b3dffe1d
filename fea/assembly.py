"""Tangent assembly by precomputed scatter: sfepy's ``assemble`` hook, ours.

sfepy adds each term's element matrices into the CSR tangent entry by entry, searching every
row for every column (``assemble_matrix_b``: 0.26 s for the 11,485 x 30 x 30 displacement block
of the θ = 35° default mesh, 0.44 s for the whole tangent). The sparsity pattern never changes
between Newton iterations, so `CsrScatter` finds the position of every element-matrix entry in
the CSR data once per term and then adds a whole block with one ``np.bincount``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

__all__ = ["CsrScatter"]


def _position_lookup(mtx) -> sp.csr_matrix:
    """``mtx``'s pattern (its index arrays, shared) with each entry's index into ``mtx.data``
    plus one as its value: 0 where ``mtx`` has no entry."""
    dtype = np.int32 if mtx.nnz < np.iinfo(np.int32).max else np.int64
    return sp.csr_matrix((np.arange(1, mtx.nnz + 1, dtype=dtype), mtx.indices, mtx.indptr),
                         shape=mtx.shape)


def _positions(lookup: sp.csr_matrix, rows: NDArray, cols: NDArray) -> NDArray:
    """Index into the tangent's data of entry (rows[e, i], cols[e, j]) for all e, i, j,
    flattened in that order; ``nnz`` (a discard slot) where a row or column is constrained
    (< 0). ``lookup`` is :func:`_position_lookup` of the tangent: scipy's compiled element
    lookup searches each entry's own row only (about 3x faster than one ``searchsorted`` over
    every entry's (row, column) key, which sat on the large-bending preset's first tangent
    at theta = 90 for 7.5 s of 9.7)."""
    n_r, n_c = rows.shape[1], cols.shape[1]
    r = np.repeat(rows, n_c, axis=1).ravel()
    c = np.tile(cols, (1, n_r)).ravel()
    active = (r >= 0) & (c >= 0)
    found = np.asarray(lookup[r[active], c[active]]).ravel().astype(np.int64)
    if np.any(found == 0):
        raise RuntimeError("an element-matrix entry is outside the tangent's sparsity pattern")
    out = np.full(r.shape, lookup.nnz, dtype=np.int64)
    out[active] = found - 1
    return out


class CsrScatter:
    """sfepy ``assemble`` hook (``Evaluator.assemble``) that scatters element matrices into the
    tangent by cached positions; vectors and anything else go to sfepy's ``assemble_to``.

    The positions of a term are keyed by (equation, term index, differentiation variable) and
    recomputed if the term's DOF connectivity arrays change (e.g. after ``time_update``).
    """

    def __init__(self) -> None:
        self._cache: dict[tuple, tuple[NDArray, NDArray, NDArray, NDArray]] = {}
        self._lookup: tuple[NDArray, NDArray, sp.csr_matrix] | None = None

    def _lookup_of(self, mtx) -> sp.csr_matrix:
        """:func:`_position_lookup` of ``mtx``, kept while its pattern arrays are the same."""
        if self._lookup is None or not (self._lookup[0] is mtx.indptr
                                        and self._lookup[1] is mtx.indices):
            self._lookup = (mtx.indptr, mtx.indices, _position_lookup(mtx))
        return self._lookup[2]

    def __call__(self, equation, it, term, asm_obj, vals, iels, mode="vector", diff_var=None):
        if mode != "matrix" or isinstance(vals, tuple) or term.arg_derivatives[diff_var.name]:
            return term.assemble_to(asm_obj, vals, iels, mode=mode, diff_var=diff_var)
        vvar = term.get_virtual_variable()
        rdc = vvar.get_dof_conn(term.region.name, term.get_dof_conn_type(vvar.name))
        cdc = diff_var.get_dof_conn(term.region.name, term.get_dof_conn_type(diff_var.name),
                                    term.arg_trace_regions[diff_var.name])
        key = (equation.name, it, diff_var.name)
        hit = self._cache.get(key)
        if hit is None or not all(a is b or np.array_equal(a, b) for a, b in
                                  zip(hit[:3], (rdc, cdc, iels), strict=True)):
            hit = (rdc, cdc, np.asarray(iels),
                   _positions(self._lookup_of(asm_obj), rdc[iels], cdc[iels]))
            self._cache[key] = hit
        asm_obj.data += np.bincount(hit[3], weights=np.ravel(vals),
                                    minlength=asm_obj.nnz + 1)[:-1]
        return None
