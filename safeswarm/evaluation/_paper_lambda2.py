"""lambda_2 as the run notebook computed it, and its minimum over a mission's hourly graphs.

:func:`distinct_lambda2` is the notebook's ``compute_fiedler_val`` (LAPACK's general eigenvalues,
the second smallest distinct one); :func:`fiedler_min` its minimum over many graphs, computing it
only for the graphs whose value can be the minimum (the same value). Both are re-exported by
:mod:`safeswarm.evaluation.paper_code`, whose docstring states the definitions.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["distinct_lambda2", "fiedler_min"]


def distinct_lambda2(adjacency: np.ndarray) -> float:
    """Second smallest distinct computed eigenvalue of L = diag(A 1) - A (real part).

    ``np.unique(np.linalg.eigvals(L))[1].real`` as the run notebook's
    ``compute_fiedler_val``: general (non-symmetric) eigenvalues, sorted and deduplicated
    by exact equality. A connected graph gives its Fiedler value; a disconnected one the
    next distinct value after 0 (its smallest positive eigenvalue when the zeros come out
    exactly equal, or a rounding-noise value when they do not). NaN when L has a single
    distinct eigenvalue (the notebook raised there).

    Parameters
    ----------
    adjacency : array (N, N)
        0/1 adjacency (row i: the edges of vertex i), need not be symmetric.
    """
    a = np.asarray(adjacency, float)
    laplacian = np.diag(a.sum(axis=1)) - a
    values = np.unique(np.linalg.eigvals(laplacian))
    return float(np.real(values[1])) if values.size > 1 else math.nan


#: A symmetric graph whose second smallest eigenvalue (``eigvalsh``) is at least this is
#: connected: :func:`fiedler_min` may skip its general eigenvalues (connected graphs of up to
#: 2000 vessels have lambda_2 >= 4 / N^2 >= 1e-6, Mohar's bound 4 / (N diam)).
_CONNECTED_FLOOR = 1e-6
#: The symmetric eigenvalues are taken for as many graphs at once as fit this many entries.
_BLOCK_ENTRIES = 1_000_000


def fiedler_min(graphs: list[np.ndarray]) -> float:
    """min_k :func:`distinct_lambda2` (graphs[k]); NaN if one of them is NaN.

    The same value as computing every graph's, with LAPACK's general eigenvalues only where
    they can be the minimum: identical graphs are computed once; a symmetric graph whose
    smallest-but-one symmetric eigenvalue mu (``numpy.linalg.eigvalsh``, a third of the cost,
    many graphs at once) is at least :data:`_CONNECTED_FLOOR` is connected, so its value is
    its Fiedler value, within delta = 1e-9 max(1, 2 max degree) of mu (both solvers are
    backward stable: their errors are about N eps ||L|| ~ 1e-13 here), and it is computed only
    when mu - delta does not exceed the least value found so far (graphs taken in increasing
    mu, after every asymmetric or possibly disconnected one, whose values are computed).

    Parameters
    ----------
    graphs : list of bool arrays (N, N)
        Adjacency matrices (row i: the edges of vertex i), diagonal False; at least one.
    """
    unique = list({g.tobytes(): g for g in graphs}.values())
    if not unique:
        raise ValueError("fiedler_min: no graphs")
    must: list[np.ndarray] = []
    screened: list[np.ndarray] = []
    for g in unique:
        (screened if np.array_equal(g, g.T) else must).append(g)
    n = unique[0].shape[0]
    if n < 2:  # one vessel: a single eigenvalue, NaN (distinct_lambda2)
        must, screened = must + screened, []
    mu = np.empty(len(screened))
    block = max(1, _BLOCK_ENTRIES // (n * n))  # graphs whose Laplacians go at once
    for k0 in range(0, len(screened), block):
        a = np.stack(screened[k0 : k0 + block]).astype(float)
        laplacians = -a
        idx = np.arange(n)
        laplacians[:, idx, idx] = a.sum(axis=2)
        mu[k0 : k0 + len(a)] = np.linalg.eigvalsh(laplacians)[:, 1]
    must += [g for g, m in zip(screened, mu, strict=True) if not m >= _CONNECTED_FLOOR]
    values = [distinct_lambda2(g) for g in must]
    if any(math.isnan(v) for v in values):
        return math.nan
    least = min(values, default=math.inf)
    for k in np.argsort(mu, kind="stable"):
        g = screened[k]
        if not mu[k] >= _CONNECTED_FLOOR:
            continue  # computed above
        delta = 1e-9 * max(1.0, 2.0 * float(g.sum(axis=1).max()))
        if mu[k] - delta > least:
            break  # this and every later graph's value exceeds the least
        least = min(least, distinct_lambda2(g))
    return least
