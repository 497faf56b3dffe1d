"""Random reservoir weights: a sparse recurrent matrix at a target spectral radius, input and
feedback matrices.

All weights are drawn uniformly from [-1, 1] (as in the source studies' ESN code) and scaled.
One seed makes all of them: ``np.random.default_rng(seed).spawn(3)`` gives independent streams
for the recurrent, input and feedback weights, so changing the feedback does not change the
reservoir.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.csgraph
import scipy.sparse.linalg

__all__ = ["ReservoirWeights", "make_weights", "recurrent_matrix", "spectral_radius_of"]

log = logging.getLogger(__name__)

_DENSE_EIG_MAX_N = 300  # below this a dense eigenvalue solve is cheaper and always converges
_DENSE_FALLBACK_MAX_N = 3000  # a dense eigenvalue solve beyond this takes minutes
_NILPOTENT_TOL = 1e-12
# ARPACK settings. The largest-modulus eigenvalues of a random matrix crowd the edge of a disc
# and often come as a complex pair; asking for k=1 then sometimes converges to the wrong one
# (seen: 0.9926 for 1.0 at N=1000, and 4.5821 for 4.5868 at N=2065). Asking for the 4 largest
# with a 40-vector Krylov basis found the true maximum in every case checked against a dense
# solve, and the relative tolerance 1e-10 is far below the 1e-6 the tests hold it to.
_ARPACK_K = 4
_ARPACK_NCV = 40
_ARPACK_TOL = 1e-10


@dataclass(frozen=True)
class ReservoirWeights:
    """The fixed (untrained) weights of one reservoir.

    Attributes
    ----------
    W : scipy.sparse.csr_array, shape (N, N)
        Recurrent weights.
    W_in : ndarray, shape (N, n_in + bias)
        Input weights; with a bias input its last column multiplies the constant 1.
    W_fb : ndarray, shape (N, n_out) or None
        Output-feedback weights, ``None`` when the feedback scaling is 0.
    raw_spectral_radius : float
        Spectral radius of the random matrix before rescaling (0 for a nilpotent draw).
    """

    W: scipy.sparse.csr_array
    W_in: np.ndarray
    W_fb: np.ndarray | None
    raw_spectral_radius: float


def spectral_radius_of(W: scipy.sparse.sparray | np.ndarray, rng: np.random.Generator) -> float:
    """Largest eigenvalue modulus of a square matrix, exact for nilpotent and reducible ones.

    The eigenvalues of a matrix are the union of those of the diagonal blocks of its
    block-triangular form, whose blocks are its strongly connected components (SCCs). A
    single-node SCC contributes its diagonal entry (0 without a self-loop), so a matrix whose
    SCCs are all single nodes with zero diagonal is nilpotent (radius exactly 0). Each larger
    SCC is solved on its own: densely up to 300 nodes, by ARPACK (seeded start vector, dense
    fallback up to 3000 nodes) beyond. ARPACK on the whole of a sparse reservoir at sparsity
    0.999 returned 0.05-0.18 for nilpotent or near-defective draws, which rescaled W 3-20x.

    Parameters
    ----------
    W : sparse array or ndarray, shape (N, N)
    rng : numpy.random.Generator
        Stream for the ARPACK start vectors.

    Returns
    -------
    float
        The spectral radius, >= 0.
    """
    W = scipy.sparse.csr_array(W, dtype=np.float64)
    W.eliminate_zeros()
    n_comp, labels = scipy.sparse.csgraph.connected_components(
        W, directed=True, connection="strong")
    sizes = np.bincount(labels, minlength=n_comp)
    single = sizes[labels] == 1
    diag = W.diagonal()
    radius = float(np.abs(diag[single]).max()) if single.any() else 0.0
    order = np.argsort(labels, kind="stable")
    starts = np.r_[0, np.cumsum(sizes)]
    for c in np.flatnonzero(sizes > 1):
        idx = order[starts[c] : starts[c + 1]]
        radius = max(radius, _block_radius(W[idx][:, idx], rng))
    return radius


def _block_radius(B: scipy.sparse.csr_array, rng: np.random.Generator) -> float:
    """Spectral radius of one strongly connected block (dense solve or ARPACK)."""
    n = B.shape[0]
    if n > _DENSE_EIG_MAX_N:
        try:
            lam = scipy.sparse.linalg.eigs(
                B, k=_ARPACK_K, ncv=min(n - 1, _ARPACK_NCV), which="LM",
                v0=rng.uniform(-1.0, 1.0, n), tol=_ARPACK_TOL, return_eigenvectors=False,
            )
            return float(np.abs(lam).max())
        except scipy.sparse.linalg.ArpackNoConvergence as exc:
            if n > _DENSE_FALLBACK_MAX_N:
                raise RuntimeError(
                    f"ARPACK found no spectral radius for an N={n} block of the reservoir "
                    f"({exc}); try another seed"
                ) from exc
            log.debug("ARPACK did not converge for N=%d; using a dense eigenvalue solve", n)
    return float(np.abs(scipy.linalg.eigvals(B.toarray())).max())


def _random_positions(n_cells: int, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` distinct sorted indices in ``range(n_cells)``, uniformly at random.

    Draws with replacement and tops up until enough distinct indices exist, then keeps a random
    subset of the right size: memory O(count) even when ``n_cells`` is 1e8.
    """
    idx = np.empty(0, dtype=np.int64)
    while idx.size < count:
        extra = rng.integers(0, n_cells, size=int(1.1 * (count - idx.size)) + 16)
        idx = np.sort(np.concatenate([idx, extra]))  # sort + dedup: ~40x faster here than
        idx = idx[np.r_[True, idx[1:] != idx[:-1]]]  # np.unique's hash path at 3e6 entries
    return np.sort(rng.choice(idx, size=count, replace=False))


def recurrent_matrix(
    n: int, *, sparsity: float, spectral_radius_target: float, rng: np.random.Generator,
    dtype: np.dtype,
) -> tuple[scipy.sparse.csr_array, float]:
    """Sparse uniform(-1, 1) matrix with ``round((1 - sparsity) n^2)`` nonzeros, rescaled.

    Parameters
    ----------
    n : int
        Reservoir size N.
    sparsity : float
        Fraction of zero entries, in [0, 1).
    spectral_radius_target : float
        Spectral radius after rescaling.
    rng : numpy.random.Generator
        Stream for positions, values and the eigenvalue start vector.
    dtype : numpy.dtype
        float64 or float32.

    Returns
    -------
    W : csr_array, shape (N, N)
    raw_radius : float
        Spectral radius before rescaling. A nilpotent draw (common at very high sparsity: 13 of
        300 seeds at N = 1000, sparsity 0.999) has radius 0 and cannot be rescaled; it is kept
        as drawn and a warning is logged.
    """
    nnz = max(1, round((1.0 - sparsity) * n * n))
    pos = _random_positions(n * n, nnz, rng)
    values = rng.uniform(-1.0, 1.0, nnz)
    W = scipy.sparse.csr_array((values, (pos // n, pos % n)), shape=(n, n))
    raw = spectral_radius_of(W, rng)
    if raw > _NILPOTENT_TOL:
        W = W * (spectral_radius_target / raw)
    else:
        log.warning(
            "the random reservoir (N=%d, sparsity=%g) is nilpotent (spectral radius 0); it is "
            "kept unscaled, so spectral_radius=%g has no effect; try another seed or a lower "
            "sparsity", n, sparsity, spectral_radius_target,
        )
    W = W.astype(dtype)
    W.sort_indices()
    return W, raw


def make_weights(
    *, n_reservoir: int, n_inputs: int, n_outputs: int, spectral_radius: float,
    sparsity: float, input_scaling: float, feedback_scaling: float, bias: bool, seed: int,
    dtype: np.dtype,
) -> ReservoirWeights:
    """All fixed weights of a reservoir from one seed (see the module docstring)."""
    rng_w, rng_in, rng_fb = np.random.default_rng(seed).spawn(3)
    W, raw = recurrent_matrix(
        n_reservoir, sparsity=sparsity, spectral_radius_target=spectral_radius, rng=rng_w,
        dtype=dtype,
    )
    n_in = n_inputs + int(bias)
    W_in = (input_scaling * rng_in.uniform(-1.0, 1.0, (n_reservoir, n_in))).astype(dtype)
    W_fb = None
    if feedback_scaling != 0.0:
        W_fb = (feedback_scaling * rng_fb.uniform(-1.0, 1.0, (n_reservoir, n_outputs))).astype(
            dtype
        )
    return ReservoirWeights(W=W, W_in=W_in, W_fb=W_fb, raw_spectral_radius=raw)
