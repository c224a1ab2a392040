"""The paper's energy argument, step by step
=========================================

The paper's energy argument (Sec. V), checked step by step on a simulated LISIC mission.

With the tension energy H = sum_{i<j} psi(|q_ij|) and the LISIC blend
u_i = c1_i u_safe,i + c2_i u_perf,i, vessel i's share of dH/dt is non-positive whenever::

    |c2_i u_perf,i + v(q_i) - mean_{j != i} qdot_j| <= c1_i U_max,i        (Eq. 10).

``safeswarm.evaluation.theory.energy_check`` evaluates both sides and dH_i/dt at every recorded
vessel-step. How often the condition holds depends on the currents; the implication
"condition => dH_i/dt <= 0" is exact for LISIC, so it must hold in every vessel-step (up to
rounding). The script prints both fractions, saves the plot of H(t), and exits with status 1
if the implication fails anywhere.

Run it::

    python examples/theory_check.py [--out DIR] [--hours H] [--n-agents N]

Outputs go to ``--out`` (default: a new temporary directory, printed at the end).
"""

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

import safeswarm as ss
from safeswarm.viz import plot_energy, save_figure


def main() -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n", 1)[0])
    parser.add_argument("--out", help="output directory (default: a new temporary directory)")
    parser.add_argument("--hours", type=float, default=72.0, help="mission length (default 72)")
    parser.add_argument("--n-agents", type=int, default=16, help="fleet size (default 16)")
    args = parser.parse_args()
    out = Path(args.out or tempfile.mkdtemp(prefix="safeswarm-theory-"))

    params = ss.SwarmParams()
    field = ss.ocean.DoubleGyre()
    cols = int(np.ceil(np.sqrt(args.n_agents)))
    lattice = 4000.0 * np.array([(i % cols, i // cols) for i in range(args.n_agents)], float)
    starts = np.array([95e3, 120e3]) + lattice - lattice.mean(axis=0)
    mission = ss.Mission(t0=0.0, starts=starts, target=(150e3, 60e3), target_radius=10e3,
                         duration=args.hours * 3600.0)  # fmt: skip
    planner = ss.hjr.HJPlanner(field, u_max=params.u_max, settings=ss.hjr.HJSettings(dx=4000.0))
    traj = ss.simulate(mission, field, planner, ss.filters.LISIC(params), params)

    rep = ss.theory.energy_check(traj, params)
    steps = rep["holds"].size
    holds = float(rep.attrs["fraction_holds"])
    implication = float(rep.attrs["fraction_implication_ok"])
    failures = int(steps - np.count_nonzero(rep["implication_ok"].values))
    print(f"LISIC, {mission.n_agents} vessels, {args.hours:g} h in the double gyre: "
          f"{steps} vessel-steps")  # fmt: skip
    print(f"  Eq. 10 condition holds:           {holds:8.2%} of vessel-steps")
    print(f"  condition => dH_i/dt <= 0 holds:  {implication:8.2%} ({failures} failures)")
    print(f"  edges added (H jumps):            {rep.attrs['n_edges_added']}")
    print(f"  H from {float(rep['H'][0]):.4g} to {float(rep['H'][-1]):.4g}")
    png = save_figure(plot_energy(rep), out / "theory_energy.png")
    print(f"wrote {png}")
    if failures:
        print("FAIL: the implication of Eq. 10 does not hold for LISIC", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    status = main()
    if status:  # exit only on failure: the documentation's gallery runs this file in-process
        sys.exit(status)
