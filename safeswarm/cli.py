"""The ``safeswarm`` command.

``safeswarm demo [--out DIR] [--filter NAME]``: 30 vessels in a time-varying double gyre,
each steering straight at the target behind a safety layer (default: none); prints the
paper's metrics and writes the trajectory (NetCDF) and a figure (PNG).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from safeswarm.config import SimSettings, SwarmParams
from safeswarm.filters import (
    CBFQP,
    LISIC,
    MPCFilter,
    Passthrough,
    ReactiveConnectivity,
    SafetyFilter,
)
from safeswarm.metrics import UNITS, evaluate
from safeswarm.missions import Mission
from safeswarm.ocean import DoubleGyre
from safeswarm.policies import StraightToTarget
from safeswarm.sim import simulate

__all__ = ["FILTERS", "demo_mission", "main"]

#: Safety layers by command-line name.
FILTERS: dict[str, type[SafetyFilter]] = {
    "passthrough": Passthrough,
    "reactive": ReactiveConnectivity,
    "lisic": LISIC,
    "cbf": CBFQP,
    "mpc": MPCFilter,
}


def demo_mission(n_agents: int = 30, hours: float = 144.0, spacing: float = 4000.0) -> Mission:
    """The demo's mission: a connected lattice of vessels in the west gyre of the double gyre.

    Vessels start on a near-square lattice with ``spacing`` [m] (< R_com, so the network is
    connected) centred at (95 km, 120 km), astride the separatrix between the two gyres of
    the default 200 km :class:`DoubleGyre`; the target disk (radius 10 km) is at
    (150 km, 60 km), in the east gyre.
    """
    cols = int(np.ceil(np.sqrt(n_agents)))
    idx = np.arange(n_agents)
    lattice = np.column_stack([idx % cols, idx // cols]).astype(float)
    lattice -= lattice.mean(axis=0)
    starts = np.array([95e3, 120e3]) + spacing * lattice
    return Mission(
        t0=0.0,
        starts=starts,
        target=(150e3, 60e3),
        target_radius=10e3,
        duration=hours * 3600.0,
        name="demo-double-gyre",
    )


def _format_metrics(metrics: dict) -> str:
    width = max(len(k) for k in metrics)
    lines = []
    for key, value in metrics.items():
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        lines.append(f"  {key:<{width}}  {text} {UNITS.get(key, '')}".rstrip())
    return "\n".join(lines)


def _cmd_demo(args: argparse.Namespace) -> int:
    from safeswarm.plotting import plot_trajectories, save_figure

    if args.n_agents < 2:
        raise SystemExit("demo: --n-agents must be at least 2")
    if args.hours <= 0:
        raise SystemExit("demo: --hours must be positive")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    params = SwarmParams()
    field = DoubleGyre()
    mission = demo_mission(args.n_agents, args.hours)
    start = time.perf_counter()
    safety = Passthrough() if args.filter == "passthrough" else FILTERS[args.filter](params)
    # predictive filters (cbf, mpc) see the analytic field itself as their forecast
    traj = simulate(
        mission,
        field,
        StraightToTarget(params.u_max),
        safety,
        params,
        SimSettings(),
        forecast=field,
    )
    elapsed = time.perf_counter() - start
    metrics = evaluate(traj, params)
    print(
        f"safeswarm demo: {mission.n_agents} vessels, {args.hours:g} h in a double gyre "
        f"(|v| up to {2 * field.u0 * (1 + 2 * field.epsilon):.2f} m/s), straight-to-target, "
        f"safety filter {safety.name}; simulated in {elapsed:.2f} s"
    )
    print(_format_metrics(metrics))
    nc = out / "demo_trajectory.nc"
    traj.to_netcdf(nc)
    png = save_figure(plot_trajectories(traj, field), out / "demo_trajectories.png")
    print(f"wrote {nc}\nwrote {png}")
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="safeswarm", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="30 vessels in a double gyre: metrics, NetCDF and PNG")
    demo.add_argument("--out", default="demo_out", help="output directory (default: demo_out)")
    demo.add_argument("--n-agents", type=int, default=30, help="fleet size (default 30)")
    demo.add_argument("--hours", type=float, default=144.0, help="mission length (default 144)")
    demo.add_argument(
        "--filter",
        choices=sorted(FILTERS),
        default="passthrough",
        help="safety layer (default: passthrough, i.e. none)",
    )
    demo.set_defaults(func=_cmd_demo)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``safeswarm`` console script."""
    args = _parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
