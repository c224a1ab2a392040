"""Fleet start placements for sampled missions: the original code's disk and a lattice.

- :func:`disk_fleet`: vessels placed one at a time around a centre, each within R_com of a
  placed one and more than a minimum spacing from all (the original research code's
  ``MissionGenerator.sample_connected_feasible_points``); :func:`degree_disk_axes` gives
  its disk drawn in degrees of longitude and latitude;
- :func:`lattice_fleet`: a near-square lattice with a random orientation and jitter
  (the placement of ``paper/lattice``).

:class:`~safeswarm.experiment.sampling.MissionSampler` chooses one by
``SamplingSettings.fleet`` and checks land, basin and time to reach.
"""

from __future__ import annotations

import typing
from collections.abc import Callable
from typing import Literal

import numpy as np

from safeswarm.geo import LocalFrame, times_matrix_t
from safeswarm.missions import lattice_offsets

__all__ = [
    "FLEETS",
    "ORIGINAL_M_PER_DEG",
    "Fleet",
    "degree_disk_axes",
    "disk_fleet",
    "lattice_fleet",
]

#: Metres per degree in the original code (``units.Distance``), for its degree disk.
ORIGINAL_M_PER_DEG = 111_120.0
#: A fleet placement (``SamplingSettings.fleet``, a sampled world's ``fleet``).
Fleet = Literal["disk", "lattice"]
#: The fleet placements, in the order of :data:`Fleet`.
FLEETS: tuple[Fleet, ...] = typing.get_args(Fleet)


def disk_fleet(
    rng: np.random.Generator,
    centre: np.ndarray,
    n: int,
    radius: float,
    r_com: float,
    min_spacing: float,
    accept: Callable[[np.ndarray], np.ndarray],
    max_draws: int,
    max_rejects: int | None = None,
    axes: np.ndarray | None = None,
) -> np.ndarray | None:
    """``n`` vessels placed one at a time around ``centre`` (the original code's sampler).

    Candidate k is q_k = c + r_k A (cos a_k, sin a_k) with a_k ~ U[0, 2 pi), r_k ~ U[0, R]
    (uniform in radius, so denser near the centre than a uniform disk) and A = ``axes``
    (default the identity: a disk of radius R [m]; :func:`degree_disk_axes` gives the
    original's disk in degrees). A candidate with ``accept`` False (land, time to reach...)
    is a rejection; otherwise the first one is placed unconditionally and a later one iff

        min_j |q_k - q_j| < R_com   and   min_j |q_k - q_j| > ``min_spacing``

    over the placed vessels j (linked to one of them, not too close to any), so the
    threshold graph of the result is connected by construction. Candidates are drawn in
    batches and ``accept`` is called once per batch with (m, 2) points, returning an (m,)
    bool mask; they are then used in order, as if drawn one at a time.

    Returns the (n, 2) positions in placement order, or None when the centre is given up:
    after more than ``max_rejects`` rejections (the original's ``5 n``; None: no such limit)
    or ``max_draws`` candidates in all (the original had no such bound, as a candidate
    failing the R_com / spacing rule was not counted).
    """
    centre = np.asarray(centre, dtype=float)
    axes = np.eye(2) if axes is None else np.asarray(axes, dtype=float)
    placed = np.empty((n, 2))
    count = rejects = draws = 0
    batch = max(2 * n, 16)
    while draws < max_draws:
        m = min(batch, max_draws - draws)
        draws += m
        a = rng.uniform(0.0, 2.0 * np.pi, m)
        r = rng.uniform(0.0, radius, m)
        points = centre + times_matrix_t(r[:, None] * np.column_stack([np.cos(a), np.sin(a)]), axes)
        ok = np.asarray(accept(points), dtype=bool)
        for q, good in zip(points, ok, strict=True):
            if not good:
                rejects += 1
                if max_rejects is not None and rejects > max_rejects:
                    return None
                continue
            if count:
                d = np.hypot(*(placed[:count] - q).T)
                if not (d.min() < r_com and d.min() > min_spacing):
                    continue
            placed[count] = q
            count += 1
            if count == n:
                return placed
    return None


def degree_disk_axes(frame: LocalFrame, centre: np.ndarray) -> np.ndarray:
    """The matrix A that maps an offset in the original's degree units to metres of ``frame``.

    An offset of r metres in those units, at ``centre``: A = J / 111 120 with J = d(x, y) / d(lon,
    lat) [m/deg].

    The original adds r_deg (cos a, sin a) to (lon, lat) with r_deg = r / 111.12 km, so its
    "disk" is an ellipse in metres: about r cos(lat) east-west, r north-south. J is taken by
    central differences of ``frame.to_xy`` over +-0.01 degree (the offsets are at most 0.4
    degree, so the linearisation errs by metres at most).
    """
    x, y = np.asarray(centre, dtype=float)
    lon, lat = (float(v) for v in frame.to_lonlat(x, y))
    h = 0.01
    xe, ye = frame.to_xy(np.array([lon + h, lon - h]), np.array([lat, lat]))
    xn, yn = frame.to_xy(np.array([lon, lon]), np.array([lat + h, lat - h]))
    jac = np.array([[xe[0] - xe[1], xn[0] - xn[1]], [ye[0] - ye[1], yn[0] - yn[1]]]) / (2 * h)
    return jac / ORIGINAL_M_PER_DEG


def lattice_fleet(rng: np.random.Generator, n: int, spacing: float, jitter: float) -> np.ndarray:
    """Offsets (n, 2) [m] of a jittered lattice.

    :func:`~safeswarm.missions.lattice_offsets` (ceil(sqrt n) columns, ``spacing`` apart, centred on
    0) rotated by an angle uniform in [0, 2 pi), plus independent offsets uniform in [-``jitter``,
    ``jitter``] per coordinate.
    """
    pts = lattice_offsets(n, spacing)
    a = rng.uniform(0, 2 * np.pi)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return times_matrix_t(pts, rot) + rng.uniform(-jitter, jitter, pts.shape)
