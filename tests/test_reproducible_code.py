"""The code paths that round differently by CPU stay out of the library: no numba kernel is
compiled with fastmath, and the products that replaced BLAS calls add their terms in one fixed
order (README, "Reproducible results")."""

import ast
import importlib
import pkgutil
from pathlib import Path

import numpy as np
import pytest
from numba.core.registry import CPUDispatcher

import safeswarm
from safeswarm.geo import times_matrix_t
from safeswarm.ocean.synthetic._streams import _matmul_fixed_order


def _dispatchers():
    for info in pkgutil.walk_packages(safeswarm.__path__, "safeswarm."):
        if info.name == "safeswarm.__main__" or info.name.startswith("safeswarm.cli"):
            continue  # the command (running __main__ would parse pytest's arguments)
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


@pytest.mark.parametrize("shape", [(13, 9, 17), (64, 40, 130), (3, 5, 4)])
def test_the_fixed_order_product_is_the_sum_in_increasing_order(shape):
    """Rows four at a time and one at a time (a block with a zero), the remainder rows."""
    n, k, m = shape
    rng = np.random.default_rng(0)
    a = rng.standard_normal((n, k)) * np.exp(3 * rng.standard_normal((n, k)))
    a[a < -1.0] = 0.0  # skipped zero terms change nothing
    b = rng.standard_normal((k, m))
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


# --- elementwise maths -------------------------------------------------------------------

#: numpy functions whose float64 loops have AVX-512 versions with other last bits (measured
#: with NPY_DISABLE_CPU_FEATURES): the library uses safeswarm._libm instead.
CPU_DEPENDENT = {
    "exp", "log", "log1p", "expm1", "log2", "log10", "exp2", "arctan", "arctan2", "power",
    "float_power", "angle", "arcsin", "arccos", "cosh", "sinh", "tan",
}  # fmt: skip


def _is_compiled(fn) -> bool:
    return any("njit" in ast.unparse(d) or "vectorize" in ast.unparse(d) for d in fn.decorator_list)


def _numpy_maths_calls() -> list[str]:
    """``np.<f>(...)`` calls of a CPU-dependent f and ``x ** y`` with y other than 2 in the
    library, except in numba-compiled functions (numba calls the C library), complex
    exponentials ``np.exp(1j ...)`` (measured CPU-independent) and powers of literals."""
    found = []
    for path in sorted(Path(safeswarm.__file__).parent.rglob("*.py")):
        tree = ast.parse(path.read_text())
        compiled = {
            id(inner)
            for fn in ast.walk(tree)
            if isinstance(fn, ast.FunctionDef) and _is_compiled(fn)
            for inner in ast.walk(fn)
        }
        for node in ast.walk(tree):
            if id(node) in compiled:
                continue
            where = f"{path.name}:{getattr(node, 'lineno', '?')}"
            if (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and isinstance(node.func.value, ast.Name)
                and node.func.value.id == "np"
                and node.func.attr in CPU_DEPENDENT
            ):
                if node.func.attr == "exp" and "1j" in ast.unparse(node.args[0]):
                    continue
                found.append(f"{where} np.{node.func.attr}")
            if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
                exponent = node.right
                if isinstance(exponent, ast.Constant) and exponent.value in (2, 0.5, -1):
                    continue
                if isinstance(node.left, ast.Constant) and isinstance(exponent, ast.Constant):
                    continue  # a constant such as 2**19
                found.append(f"{where} {ast.unparse(node)}")
    return found


def test_the_library_calls_no_cpu_dependent_numpy_maths():
    assert _numpy_maths_calls() == []


def test_libm_matches_the_c_library_exactly_and_numpy_closely():
    import math

    from safeswarm import _libm as libm

    rng = np.random.default_rng(2)
    x = rng.uniform(-30.0, 30.0, 2000)
    y = rng.uniform(-30.0, 30.0, 2000)
    pos = np.abs(x) + 1e-3
    unit = np.clip(x / 30.0, -1.0, 1.0)
    cases = [
        (libm.exp(x), [math.exp(v) for v in x], np.exp(x)),
        (libm.log(pos), [math.log(v) for v in pos], np.log(pos)),
        (
            libm.arctan2(y, x),
            [math.atan2(a, b) for a, b in zip(y, x, strict=True)],
            np.arctan2(y, x),
        ),
        (libm.power(pos, 1.7), [math.pow(v, 1.7) for v in pos], np.power(pos, 1.7)),
        (libm.arcsin(unit), [math.asin(v) for v in unit], np.arcsin(unit)),
        (libm.cosh(x), [math.cosh(v) for v in x], np.cosh(x)),
    ]
    for ours, c_library, numpys in cases:
        assert np.array_equal(ours, np.array(c_library))
        np.testing.assert_allclose(ours, numpys, rtol=4e-16)
    assert libm.exp(np.zeros((2, 3))).shape == (2, 3)  # broadcasts like numpy
    assert np.isnan(libm.log(-1.0)) and libm.log(0.0) == -np.inf
    assert np.isnan(libm.power(-2.0, 0.5)) and libm.power(-2.0, 3.0) == -8.0
    assert np.isnan(libm.arcsin(1.5))
