"""Accuracy of safeswarm.hjr against analytic time-to-reach, closed loops and grid refinement.

The anchors (reference/NOTES.md) are hj_reachability ``very_high`` on the same problems:
still water mean TTR error +0.94 h; uniform 0.2 m/s current median 0.45 h, p95 6.7 h.
"""

import numpy as np
import pytest
from scipy import ndimage

from safeswarm.hjr import Disk, Grid, HJSettings, solve
from safeswarm.hjr._stage import GHOST, fill_ghosts
from safeswarm.hjr.schemes import SCHEMES
from safeswarm.hjr.time_integration import advance
from safeswarm.ocean import DoubleGyre, UniformFlow

HOUR = 3600.0
WIDTH = 200_000.0
CENTRE = np.array([WIDTH / 2, WIDTH / 2])
RADIUS = 5_000.0
U_MAX = 0.1
HORIZON = 144 * HOUR
GRID = Grid.uniform(0.0, WIDTH, 0.0, WIDTH, 1000.0)  # 200 x 200 cells of 1 km
TARGET = Disk(tuple(CENTRE), RADIUS)


def ttr_uniform(xy: np.ndarray, c: np.ndarray, centre: np.ndarray, r: float, u: float):
    """Smallest tau >= 0 with |x + c tau - x_T| <= r + u tau (inf if none).

    f(tau) = |d + c tau|^2 - (r + u tau)^2 = a tau^2 + 2 b tau + k with d = x - x_T,
    a = |c|^2 - u^2, b = d . c - r u, k = |d|^2 - r^2; the answer is 0 where k <= 0, else the
    smallest non-negative root of f.
    """
    d = xy - centre
    a, b, k = c @ c - u * u, d @ c - r * u, (d * d).sum(axis=1) - r * r
    disc = b * b - a * k
    root = np.sqrt(np.maximum(disc, 0.0))
    roots = np.stack([(-b - root) / a, (-b + root) / a], axis=1)
    roots[disc < 0] = np.inf
    roots[roots < 0] = np.inf
    return np.where(k <= 0, 0.0, roots.min(axis=1))


def test_analytic_uniform_ttr_helper():
    c = np.array([0.2, 0.0])
    xy = np.array([[CENTRE[0] - 3e4, CENTRE[1]], [CENTRE[0] + 3e4, CENTRE[1]], CENTRE])
    ttr = ttr_uniform(xy, c, CENTRE, RADIUS, U_MAX)
    assert ttr[0] == pytest.approx((3e4 - RADIUS) / 0.3)  # drifting with the current
    assert ttr[1] == np.inf and ttr[2] == 0.0  # cannot fight 0.2 m/s with 0.1 m/s


@pytest.fixture(scope="module")
def still_water():
    return {s: solve(UniformFlow(), GRID, TARGET, 0.0, HORIZON, U_MAX,
                     HJSettings(scheme=s)) for s in SCHEMES}  # fmt: skip


def test_still_water_ttr_is_distance_over_speed(still_water):
    nodes = GRID.nodes()
    exact = np.maximum(np.hypot(*(nodes - CENTRE).T) - RADIUS, 0.0) / U_MAX
    scored = exact <= HORIZON - 8 * HOUR  # first order is hours late near the horizon
    errors = {}
    for scheme, tube in still_water.items():
        ttr = tube.time_to_reach(0.0, nodes)
        assert np.all(np.isfinite(ttr[scored])), scheme
        assert not np.any(np.isfinite(ttr[exact > HORIZON + HOUR])), scheme
        errors[scheme] = np.mean(np.abs(ttr[scored] - exact[scored])) / HOUR
    print("still water mean |TTR error| [h]:", errors)
    ttr = still_water["weno5"].time_to_reach(0.0, nodes)
    assert np.all(np.isfinite(ttr[exact <= HORIZON - HOUR / 2]))
    assert errors["weno5"] <= 0.3  # hj_reachability very_high: +0.94 h
    assert errors["weno5"] < errors["eno2"] < errors["upwind1"]
    # the shared-window evaluation is the same scheme up to float32 rounding
    assert errors["weno5-shared"] == pytest.approx(errors["weno5"], abs=0.005)


@pytest.mark.parametrize("scheme", ["weno5", "weno5-shared"])
def test_uniform_current_twice_the_vessel_speed(scheme):
    c = np.array([0.2, 0.0])
    tube = solve(UniformFlow(*c), GRID, TARGET, 0.0, HORIZON, U_MAX, HJSettings(scheme=scheme))
    nodes = GRID.nodes()
    exact = ttr_uniform(nodes, c, CENTRE, RADIUS, U_MAX)
    ttr = tube.time_to_reach(0.0, nodes)
    reach_exact = exact <= HORIZON
    mismatch = np.count_nonzero(reach_exact != np.isfinite(ttr))
    edge_cells = ndimage.distance_transform_edt(reach_exact.reshape(GRID.shape)).ravel()
    away = reach_exact & (edge_cells > 3) & (exact < HORIZON - 3 * HOUR)
    err = np.abs(ttr[away] - exact[away]) / HOUR
    median, p95 = np.median(err), np.percentile(err, 95)
    print(f"uniform 0.2 m/s: median {median:.3f} h, p95 {p95:.2f} h, mismatch {mismatch} of "
          f"{reach_exact.sum()} reachable cells ({away.sum()} scored)")  # fmt: skip
    assert median <= 0.5 and p95 <= 5.0  # hj_reachability very_high: 0.45 h / 6.7 h
    assert mismatch < 0.02 * reach_exact.sum()


@pytest.fixture(scope="module")
def gyre_tube():
    return solve(DoubleGyre(), GRID, TARGET, 0.0, HORIZON, U_MAX)


def closed_loop(tube, starts: np.ndarray, t_max: float, h: float = 300.0) -> np.ndarray:
    """Arrival times [s] in the target of q' = v(q, t) + u*(q, t) from ``starts`` at t = 0.

    Classical RK4 with the tube's control evaluated at every stage; inf if not arrived by
    ``t_max``.
    """
    gyre = DoubleGyre()

    def rhs(t, x):
        return gyre.velocity(t, x) + tube.control(t, x)

    q, t = starts.copy(), 0.0
    arrival = np.full(q.shape[0], np.inf)
    while t < t_max and np.any(np.isinf(arrival)):
        k1 = rhs(t, q)
        k2 = rhs(t + h / 2, q + h / 2 * k1)
        k3 = rhs(t + h / 2, q + h / 2 * k2)
        k4 = rhs(t + h, q + h * k3)
        q_next = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += h
        hit = TARGET.contains(q_next) & np.isinf(arrival)
        arrival[hit] = t
        q = np.where(np.isinf(arrival)[:, None], q_next, q)
    return arrival


def _reachable_starts(tube, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """n uniform random points outside the target predicted to arrive within 120 h."""
    cand = np.random.default_rng(seed).uniform(2e3, WIDTH - 2e3, (100 * n, 2))
    predicted = tube.time_to_reach(0.0, cand)
    pick = np.flatnonzero((predicted > 0) & (predicted <= 120 * HOUR))[:n]
    assert pick.size == n
    return cand[pick], predicted[pick]


def test_closed_loop_in_the_double_gyre_arrives_as_predicted(gyre_tube):
    starts, predicted = _reachable_starts(gyre_tube, 50, seed=3)
    arrival = closed_loop(gyre_tube, starts, t_max=130 * HOUR)
    late = (arrival - predicted) / HOUR
    print(f"closed loop: {np.isfinite(arrival).sum()}/50 arrived, lateness max {late.max():.2f} h, "
          f"mean {late.mean():.2f} h")  # fmt: skip
    assert np.all(np.isfinite(arrival))
    assert np.all(late <= 2.0)


@pytest.mark.slow
def test_closed_loop_failure_rate_on_many_starts(gyre_tube):
    """1000 starts: the rare misses are start points within a cell of the disk in the 1 m/s jet
    through the target (the TTR jumps there from ~0 to a loop of 60-90 h below grid scale)."""
    starts, predicted = _reachable_starts(gyre_tube, 1000, seed=123)
    arrival = closed_loop(gyre_tube, starts, t_max=130 * HOUR)
    on_time = arrival <= predicted + 2 * HOUR
    print(f"closed loop, 1000 starts: {on_time.sum()} on time, misses at "
          f"{starts[~on_time].tolist()}")  # fmt: skip
    assert on_time.mean() >= 0.995


# --- observed order of convergence on a smooth problem ----------------------------------------

NORMAL = np.array([np.cos(np.pi / 6), np.sin(np.pi / 6)])
DRIFT = np.array([0.3, -0.1])
SPEED = 0.5
NO_INT = np.zeros(0, dtype=np.int64)
NO_FLOAT = np.zeros(0)


def no_pins(ny: int, nx: int) -> tuple:
    """Pins of a grid without land, target or walls, all cells at the scheme's order."""
    return (NO_INT, NO_INT, 0.0, NO_INT, NO_INT, NO_FLOAT, NO_FLOAT, NO_FLOAT, 0.2, False,
            np.zeros((ny, nx), dtype=np.uint8))  # fmt: skip


def _profile(s):
    return s + 0.05 * np.sin(4 * np.pi * s)  # increasing: f' >= 1 - 0.2 pi > 0


def plane_wave_error(n: int, scheme: str, tau: float = 0.5) -> float:
    """Max error of dphi/dtau = p . c - u |p| on the unit square after tau.

    phi(x, 0) = f(n . x) with f increasing has the exact solution
    phi(x, tau) = f(n . x + (n . c - u) tau) (characteristics move at c - u n). The error is
    measured away from the boundary layers of the extrapolated ghost cells.
    """
    scheme_id, order = SCHEMES[scheme]
    x = (np.arange(n) + 0.5) / n
    gx, gy = np.meshgrid(x, x)
    s = NORMAL[0] * gx + NORMAL[1] * gy
    bufs = np.zeros((3, n + 2 * GHOST, n + 2 * GHOST), dtype=np.float32)
    bufs[0, GHOST:-GHOST, GHOST:-GHOST] = _profile(s)
    fill_ghosts(bufs[0])
    u = np.full((2, n, n), DRIFT[0] * n, np.float32)  # cells per unit time
    v = np.full((2, n, n), DRIFT[1] * n, np.float32)
    n_steps = int(np.ceil(tau * (np.abs(DRIFT).sum() + 2 * SPEED) * n / 0.75))
    slot = advance(bufs, 0, 0.0, tau / n_steps, n_steps, order, scheme_id, np.array([0.0, tau]),
                   u, v, SPEED * n, no_pins(n, n))  # fmt: skip
    exact = _profile(s + (NORMAL @ DRIFT - SPEED) * tau)
    band = (gx > 0.3) & (gx < 0.75) & (gy > 0.4) & (gy < 0.75)
    return float(np.max(np.abs(bufs[slot, GHOST:-GHOST, GHOST:-GHOST] - exact)[band]))


@pytest.mark.parametrize(
    ("scheme", "sizes", "lo", "hi"),
    [
        ("upwind1", (40, 80, 160), 0.7, 1.2),
        ("eno2", (20, 40, 80), 1.5, 2.5),
        ("weno5", (16, 32, 64), 1.5, 6.5),
    ],
)
def test_observed_order_of_convergence(scheme, sizes, lo, hi):
    errors = np.array([plane_wave_error(n, scheme) for n in sizes])
    orders = np.log2(errors[:-1] / errors[1:])
    print(f"{scheme}: errors {errors}, observed orders {orders}")
    assert lo <= orders[-1] <= hi, orders
