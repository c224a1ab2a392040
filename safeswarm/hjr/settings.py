"""How a value function is solved: one frozen value, stored with every tube.

:class:`HJSettings` holds everything about a solve that is not the problem itself (the field,
the box, the target, the times and the speed): grid spacing, spatial scheme, Runge–Kutta
order, CFL number, the field's sampling interval, the approach-speed floor of the target
profile, how the target's interior is pinned, what lies beyond the grid's edge and the
differences next to obstacles.
:func:`~safeswarm.hjr.solve` records them in the tube's attributes and
:attr:`ValueTube.settings <safeswarm.hjr.tube.ValueTube.settings>` reads them back, so "was
this tube solved the way I would solve it" is ``tube.settings == settings``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any, Literal, get_args

from safeswarm._checks import finite_positive as check_positive
from safeswarm.hjr.schemes import SCHEMES

__all__ = [
    "BOUNDARIES",
    "NEAR_OBSTACLES",
    "TARGET_INTERIORS",
    "Boundary",
    "HJSettings",
    "NearObstacles",
    "Scheme",
    "TargetInterior",
    "check_positive",
]

#: The spatial schemes (:data:`safeswarm.hjr.schemes.SCHEMES`, :attr:`HJSettings.scheme`).
Scheme = Literal["weno5", "weno5-shared", "eno2", "upwind1"]
#: How the values inside the target are pinned (:attr:`HJSettings.target_interior`).
TargetInterior = Literal["profile", "flat"]
TARGET_INTERIORS: tuple[str, ...] = get_args(TargetInterior)
#: What lies beyond the grid's edge (:attr:`HJSettings.boundary`).
Boundary = Literal["obstacle", "extrapolate"]
BOUNDARIES: tuple[str, ...] = get_args(Boundary)
#: The differences next to land and walls (:attr:`HJSettings.near_obstacles`).
NearObstacles = Literal["upwind1", "scheme"]
NEAR_OBSTACLES: tuple[str, ...] = get_args(NearObstacles)


@dataclass(frozen=True)
class HJSettings:
    """Numerical settings of a multi-time HJ solve.

    Parameters
    ----------
    dx : float or None
        Grid spacing [m]. None only for a planner, which then takes the longer side of its
        box / 200; a solved tube always records its spacing.
    scheme : {"weno5", "weno5-shared", "eno2", "upwind1"}
        Spatial scheme (see :mod:`safeswarm.hjr.schemes`; "weno5-shared" is the faster
        evaluation of WENO5, equal to "weno5" up to float32 rounding).
    rk_order : {1, 2, 3} or None
        TVD Runge–Kutta order; None: the scheme's own (3 for both WENO5 schemes, 2 for ENO2, 1
        for first order), resolved here so that equal solves compare equal.
    cfl : float
        CFL number C in (0, 1].
    sample_interval : float
        Spacing [s] of the field samples, interpolated linearly in time.
    approach_floor : float
        Floor f in (0, 1] of the approach speed max(u_max - v . n, f u_max) of the target
        profile.
    target_interior : {"profile", "flat"}
        Values pinned inside the target. "profile": V = sd / max(u_max - v . n, f u_max)
        - (T - t), which decreases toward the centre, so the optimal control keeps pulling a
        vessel inside the target toward its centre. "flat": V = -(T - t) on the whole disk
        (the original research code's multi-time reachability resets every interior value
        to the target level), so grad V = 0 and the control is 0 deep inside the target
        (a vessel that arrived drifts until it nears the boundary again).
    boundary : {"obstacle", "extrapolate"}
        The grid's edge: "obstacle" makes it a wall (the outside holds the obstacle value,
        as land), so optimal paths stay inside the grid; "extrapolate" extrapolates the
        values linearly into the ghost cells (as in ``paper/lattice``), which lets low
        values flow in where the current enters the box and makes times to reach too short
        on boxes that cut the optimal paths (on the first ten vessels of a sampled Gulf
        mission a box 100 km wider than fleet and target gave 60-87 h where a box 300 km
        wider gave 140-143 h).
    near_obstacles : {"upwind1", "scheme"}
        The differences at water cells whose stencil touches land or a wall: first-order
        upwind ("upwind1"; ENO2 and WENO5 reconstructions across the jump to the obstacle
        value are not monotone and blew up in coastal pockets), or the scheme's own
        ("scheme", as in ``paper/lattice``).
    """

    dx: float | None = None
    scheme: Scheme = "weno5"
    rk_order: int | None = None
    cfl: float = 0.75
    sample_interval: float = 3600.0
    approach_floor: float = 0.2
    target_interior: TargetInterior = "profile"
    boundary: Boundary = "obstacle"
    near_obstacles: NearObstacles = "upwind1"

    def __post_init__(self) -> None:
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme: expected one of {sorted(SCHEMES)}, got {self.scheme!r}")
        if self.rk_order is None:
            object.__setattr__(self, "rk_order", SCHEMES[self.scheme][1])
        if self.rk_order not in (1, 2, 3):
            raise ValueError(f"rk_order: expected 1, 2 or 3, got {self.rk_order!r}")
        if self.dx is not None:
            object.__setattr__(self, "dx", check_positive(self.dx, "dx"))
        interval = check_positive(self.sample_interval, "sample_interval")
        object.__setattr__(self, "sample_interval", interval)
        if not (0.0 < self.cfl <= 1.0):
            raise ValueError(f"cfl: must lie in (0, 1], got {self.cfl!r}")
        if not (0.0 < self.approach_floor <= 1.0):
            raise ValueError(f"approach_floor: must lie in (0, 1], got {self.approach_floor!r}")
        if self.near_obstacles not in NEAR_OBSTACLES:
            raise ValueError(
                f"near_obstacles: expected one of {NEAR_OBSTACLES}, got {self.near_obstacles!r}"
            )
        if self.boundary not in BOUNDARIES:
            raise ValueError(f"boundary: expected one of {BOUNDARIES}, got {self.boundary!r}")
        if self.target_interior not in TARGET_INTERIORS:
            raise ValueError(
                f"target_interior: expected one of {TARGET_INTERIORS}, got {self.target_interior!r}"
            )

    def to_attrs(self) -> dict[str, Any]:
        """NetCDF-safe attributes (``dx`` must be set)."""
        if self.dx is None:
            raise ValueError("HJSettings.to_attrs: a solved tube has a grid spacing (dx)")
        return asdict(self)

    @classmethod
    def from_attrs(cls, attrs: Mapping[str, Any]) -> HJSettings:
        """The settings recorded by :meth:`to_attrs` in a tube's attributes."""
        # the options are checked by the constructor, which refuses values outside their set
        options: dict[str, Any] = {
            "scheme": str(attrs["scheme"]),
            # tubes written before the option existed have the profile interior
            "target_interior": str(attrs.get("target_interior", "profile")),
            "boundary": str(attrs.get("boundary", "extrapolate")),
            "near_obstacles": str(attrs.get("near_obstacles", "scheme")),
        }
        return cls(
            dx=float(attrs["dx"]),
            rk_order=int(attrs["rk_order"]),
            cfl=float(attrs["cfl"]),
            sample_interval=float(attrs["sample_interval"]),
            approach_floor=float(attrs["approach_floor"]),
            **options,
        )
