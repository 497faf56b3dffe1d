"""Tangent assembly by precomputed scatter: sfepy's ``assemble`` hook, ours.

sfepy adds each term's element matrices into the CSR tangent entry by entry, searching every
row for every column (``assemble_matrix_b``: 0.26 s for the 11,485 x 30 x 30 displacement block
of the θ = 35° default mesh, 0.44 s for the whole tangent). The sparsity pattern never changes
between Newton iterations, so `CsrScatter` finds the position of every element-matrix entry in
the CSR data once per term and then adds a whole block with one ``np.bincount``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["CsrScatter"]


def _positions(mtx, rows: NDArray, cols: NDArray) -> NDArray:
    """Index into ``mtx.data`` of entry (rows[e, i], cols[e, j]) for all e, i, j, flattened
    in that order; ``mtx.nnz`` (a discard slot) where a row or column is constrained (< 0)."""
    n_r, n_c = rows.shape[1], cols.shape[1]
    r = np.broadcast_to(rows[:, :, None], (len(rows), n_r, n_c)).ravel().astype(np.int64)
    c = np.broadcast_to(cols[:, None, :], (len(cols), n_r, n_c)).ravel().astype(np.int64)
    active = (r >= 0) & (c >= 0)
    n_cols = mtx.shape[1]
    entry_rows = np.repeat(np.arange(mtx.shape[0], dtype=np.int64), np.diff(mtx.indptr))
    csr_keys = entry_rows * n_cols + mtx.indices  # increasing: indices are sorted per row
    keys = r[active] * n_cols + c[active]
    pos = np.searchsorted(csr_keys, keys)
    if np.any(pos >= len(csr_keys)) or np.any(csr_keys[np.minimum(pos, mtx.nnz - 1)] != keys):
        raise RuntimeError("an element-matrix entry is outside the tangent's sparsity pattern")
    out = np.full(r.shape, mtx.nnz, dtype=np.int64)
    out[active] = pos
    return out


class CsrScatter:
    """sfepy ``assemble`` hook (``Evaluator.assemble``) that scatters element matrices into the
    tangent by cached positions; vectors and anything else go to sfepy's ``assemble_to``.

    The positions of a term are keyed by (equation, term index, differentiation variable) and
    recomputed if the term's DOF connectivity arrays change (e.g. after ``time_update``).
    """

    def __init__(self) -> None:
        self._cache: dict[tuple, tuple[NDArray, NDArray, NDArray, NDArray]] = {}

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
            hit = (rdc, cdc, np.asarray(iels), _positions(asm_obj, rdc[iels], cdc[iels]))
            self._cache[key] = hit
        asm_obj.data += np.bincount(hit[3], weights=np.ravel(vals),
                                    minlength=asm_obj.nnz + 1)[:-1]
        return None
