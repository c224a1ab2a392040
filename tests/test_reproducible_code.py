"""The code paths that round differently by CPU stay out of the library: no numba kernel is
compiled with fastmath, and the products that replaced BLAS calls add their terms in one fixed
order (README, "Reproducible results")."""

import importlib
import pkgutil

import numpy as np
import pytest
from numba.core.registry import CPUDispatcher

import safeswarm
from safeswarm.geo import times_matrix_t
from safeswarm.ocean.synthetic.kernels import _matmul_fixed_order


def _dispatchers():
    for info in pkgutil.walk_packages(safeswarm.__path__, "safeswarm."):
        if ".cli" in info.name:
            continue
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if isinstance(obj, CPUDispatcher) and obj.__module__ == info.name:
                yield f"{info.name}.{name}", obj


def test_no_numba_kernel_uses_fastmath():
    found = dict(_dispatchers())
    assert len(found) > 30  # the walk sees the kernels (HJ, ocean, filters, theory, ...)
    fast = [name for name, d in found.items() if d.targetoptions.get("fastmath")]
    assert fast == [], f"compiled with fastmath (results would depend on the CPU): {fast}"


def _fixed_order_reference(a, b):
    out = np.zeros((a.shape[0], b.shape[1]))
    for i in range(a.shape[0]):
        for j in range(b.shape[1]):
            s = 0.0
            for p in range(a.shape[1]):
                s = s + a[i, p] * b[p, j]
            out[i, j] = s
    return out


def test_the_fixed_order_product_is_the_sum_in_increasing_order():
    rng = np.random.default_rng(0)
    a = rng.standard_normal((13, 9)) * np.exp(3 * rng.standard_normal((13, 9)))
    a[a < -1.0] = 0.0  # skipped zero terms change nothing
    b = rng.standard_normal((9, 17))
    got = _matmul_fixed_order(a, b)
    assert np.array_equal(got, _fixed_order_reference(a, b))
    np.testing.assert_allclose(got, a @ b, rtol=1e-12, atol=1e-12 * np.abs(a).max())


def test_a_point_times_a_matrix_is_two_products_and_one_sum():
    rng = np.random.default_rng(1)
    pts = rng.standard_normal((7, 2)) * 1e4
    m = rng.standard_normal((5, 2))
    got = times_matrix_t(pts, m)
    expected = np.array([[p[0] * r[0] + p[1] * r[1] for r in m] for p in pts])
    assert np.array_equal(got, expected)
    np.testing.assert_allclose(got, pts @ m.T, rtol=1e-13, atol=1e-9)
    with pytest.raises(IndexError):
        times_matrix_t(pts, np.ones(2))  # a matrix, not a vector
