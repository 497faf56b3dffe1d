"""Spectral radius of sparse reservoirs at N >= 1000 (where the ARPACK path is taken).

At sparsity 0.999 a random N = 1000 matrix keeps 1000 nonzeros; some draws are nilpotent
(every strongly connected component a single node without a self-loop) and others have only a
small non-trivial component. ARPACK returned 0.05-0.18 for them instead of 0 or the true value.
"""

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse

from esn import ESN
from esn.reservoir import _random_positions, make_weights, spectral_radius_of

N = 1000
SPARSITY = 0.999
# Seeds of np.random.default_rng whose N=1000, sparsity-0.999 draw ARPACK got wrong (13, 54:
# nilpotent; 92, 149, 199, 252: a small non-trivial component) and two it got right.
NILPOTENT_SEEDS = (13, 54)
DEFECTIVE_SEEDS = (92, 149, 199, 252)
GOOD_SEEDS = (0, 1)


def _draw(seed: int, n: int = N, sparsity: float = SPARSITY) -> scipy.sparse.csr_array:
    """The recurrent matrix recurrent_matrix draws (before rescaling)."""
    rng = np.random.default_rng(seed)
    nnz = round((1.0 - sparsity) * n * n)
    pos = _random_positions(n * n, nnz, rng)
    return scipy.sparse.csr_array((rng.uniform(-1.0, 1.0, nnz), (pos // n, pos % n)),
                                  shape=(n, n))


def _dense_radius(W: scipy.sparse.csr_array) -> float:
    return float(np.abs(scipy.linalg.eigvals(W.toarray())).max())


@pytest.mark.parametrize("seed", NILPOTENT_SEEDS)
def test_nilpotent_draw_has_radius_zero(seed):
    W = _draw(seed)
    assert _dense_radius(W) == pytest.approx(0.0, abs=1e-12)
    assert spectral_radius_of(W, np.random.default_rng(0)) == 0.0


@pytest.mark.parametrize("seed", DEFECTIVE_SEEDS + GOOD_SEEDS)
def test_radius_matches_dense_solve(seed):
    W = _draw(seed)
    assert spectral_radius_of(W, np.random.default_rng(0)) == pytest.approx(
        _dense_radius(W), rel=1e-8, abs=1e-12)


def test_dense_input_and_large_component_match_dense_solve():
    """A low-sparsity draw is one big strongly connected component: the ARPACK path."""
    W = _draw(3, n=600, sparsity=0.98)  # N > 300: ARPACK on the one big component
    expected = _dense_radius(W)
    assert spectral_radius_of(W, np.random.default_rng(0)) == pytest.approx(expected, rel=1e-8)
    assert spectral_radius_of(W.toarray(), np.random.default_rng(0)) == pytest.approx(
        expected, rel=1e-8)


def test_self_loops_alone_give_the_largest_diagonal_entry():
    W = scipy.sparse.csr_array(scipy.sparse.diags(np.linspace(-0.7, 0.3, N)))
    W = W + scipy.sparse.csr_array(scipy.sparse.eye(N, k=1) * 5.0)  # upper triangular
    assert spectral_radius_of(W, np.random.default_rng(0)) == pytest.approx(0.7)


def test_esn_seed_14_is_nilpotent_and_left_unscaled(caplog):
    """The issue's case: ESN(seed=14) at N=1000, sparsity 0.999 was scaled up ~6x."""
    w = make_weights(n_reservoir=N, n_inputs=1, n_outputs=1, spectral_radius=0.5,
                     sparsity=SPARSITY, input_scaling=1.0, feedback_scaling=0.0, bias=False,
                     seed=14, dtype=np.float64)
    assert w.raw_spectral_radius == 0.0
    assert "nilpotent" in caplog.text


def test_rescaled_reservoir_has_the_target_radius():
    rng = np.random.default_rng(0)
    X = [rng.uniform(size=(20, 1))]
    model = ESN(n_reservoir=N, sparsity=SPARSITY, spectral_radius=0.5, seed=149).fit(X, X)
    assert _dense_radius(model.W_) == pytest.approx(0.5, rel=1e-8)


@pytest.mark.slow
def test_300_seeds_match_dense_solve():
    """The issue's count: 16 of these 300 draws were wrong before the fix."""
    wrong = []
    for seed in range(300):
        W = _draw(seed)
        expected = _dense_radius(W)
        got = spectral_radius_of(W, np.random.default_rng(0))
        if abs(got - expected) > 1e-8 * max(expected, 1e-3):
            wrong.append((seed, got, expected))
    assert wrong == []
