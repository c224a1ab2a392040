"""safeswarm._spectra: the k-th eigenvalue of a symmetric matrix in a fixed order, against the
closed forms of graph Laplacians and against scipy (LAPACK) on random matrices."""

import numpy as np
import pytest
import scipy.linalg as sl

from safeswarm._spectra import kth_eigenvalue
from safeswarm.graph import laplacian


def _path(n: int) -> np.ndarray:
    adj = np.zeros((n, n), dtype=bool)
    i = np.arange(n - 1)
    adj[i, i + 1] = adj[i + 1, i] = True
    return adj


@pytest.mark.parametrize("n", [2, 3, 7, 30, 128])
def test_laplacian_spectra_match_their_closed_forms(n):
    """Path: 2 (1 - cos(pi k / n)); cycle: 2 (1 - cos(2 pi k / n)) (each k twice);
    complete graph: 0 then n (n - 1 times)."""
    path = [kth_eigenvalue(laplacian(_path(n)), k) for k in range(n)]
    np.testing.assert_allclose(path, 2 * (1 - np.cos(np.pi * np.arange(n) / n)), atol=1e-13 * n)
    if n > 2:
        cycle = _path(n)
        cycle[0, n - 1] = cycle[n - 1, 0] = True
        expected = np.sort(2 * (1 - np.cos(2 * np.pi * np.arange(n) / n)))
        got = [kth_eigenvalue(laplacian(cycle), k) for k in range(n)]
        np.testing.assert_allclose(got, expected, atol=1e-13 * n)
    complete = laplacian(~np.eye(n, dtype=bool))
    assert abs(kth_eigenvalue(complete, 0)) < 1e-13 * n
    np.testing.assert_allclose(kth_eigenvalue(complete, n - 1), n, rtol=1e-14)


def test_every_eigenvalue_agrees_with_lapack_on_random_matrices():
    rng = np.random.default_rng(0)
    for n in (1, 2, 4, 30, 90):
        for scale in (1e-3, 1.0, 1e6):
            a = rng.standard_normal((n, n)) * scale
            a = a + a.T
            w = sl.eigvalsh(a)
            got = np.array([kth_eigenvalue(a, k) for k in range(n)])
            assert np.all(np.diff(got) >= 0)
            np.testing.assert_allclose(got, w, atol=1e-13 * np.abs(w).max() * max(n, 1))


def test_a_stack_gives_each_matrix_its_value_and_repeated_eigenvalues_are_found():
    rng = np.random.default_rng(1)
    q, _ = np.linalg.qr(rng.standard_normal((6, 6)))
    a = q @ np.diag([1.0, 1.0, 1.0, 2.0, 5.0, 5.0]) @ q.T  # eigenvalues with multiplicity
    stack = np.stack([a, 2 * a, laplacian(_path(6))])
    for k, expected in enumerate([1.0, 1.0, 1.0, 2.0, 5.0, 5.0]):
        got = kth_eigenvalue(stack, k)
        assert got.shape == (3,)
        np.testing.assert_allclose(got[:2], [expected, 2 * expected], rtol=1e-13)
    disconnected = laplacian(np.zeros((5, 5), dtype=bool))
    assert kth_eigenvalue(disconnected, 1) == 0.0


def test_only_the_lower_triangle_is_read_and_bad_input_is_refused():
    a = np.array([[2.0, 99.0], [1.0, 2.0]])  # the upper 99 is ignored: [[2, 1], [1, 2]]
    assert kth_eigenvalue(a, 0) == pytest.approx(1.0, abs=1e-15)
    assert kth_eigenvalue(a, 1) == pytest.approx(3.0, abs=1e-15)
    with pytest.raises(ValueError, match="square"):
        kth_eigenvalue(np.ones((2, 3)), 0)
    with pytest.raises(ValueError, match="k: must lie in"):
        kth_eigenvalue(np.eye(3), 3)
    with pytest.raises(ValueError, match="finite"):
        kth_eigenvalue(np.full((2, 2), np.nan), 0)
